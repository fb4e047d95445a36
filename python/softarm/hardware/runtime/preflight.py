"""Pre-flight: everything a scenario will command is checked before any output is live.

* profiles against the limits: the loop's own command samples (every cycle of the run, from
  :func:`scenario.commands_at`) stay inside [0, max_duty] and [0, max_pressure_pa], and the
  pressure limit inside the regulators' full scale;
* the loop rate against the board: the firmware spends about ``I2C_US_PER_CHANNEL`` per changed
  heater channel before it answers (wire.board_frames.board_busy_us); a queue model of those
  busy times over the run must never leave the board a full period behind;
* channels against the board: its READY must report the scenario's regulator channels;
* bodies against Motive: every rigid body id the scenario tracks must be in the model
  definitions Motive sent.

Each check gives a flat record (check, ok, detail); :func:`raise_if_failed` turns the failures
into one PreflightError naming them all.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..wire.board_frames import N_PWM, PWM_MAX_COUNT, board_busy_us


class PreflightError(ValueError):
    """The scenario cannot run safely on these devices; the message lists every failed check."""


def _record(check: str, ok: bool, detail: str) -> dict:
    return {"check": check, "ok": bool(ok), "detail": detail}


def command_samples(s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The commands the loop will send: times (n,), duties (n, 16), pressures (n, n_chambers),
    one row per cycle of the run."""
    from .scenario import commands_at

    n = max(1, round(s.duration_s * s.rate_hz))
    t = np.arange(n) / s.rate_hz
    duty = np.zeros((n, N_PWM))
    p = np.zeros((n, s.n_chambers))
    for k, tk in enumerate(t):
        duty[k], p[k] = commands_at(s, float(tk))
    return t, duty, p


def check_profiles(s) -> list[dict]:
    """Every sampled command inside the scenario's limits."""
    t, duty, p = command_samples(s)
    out = []
    lo, hi = float(duty.min(initial=0.0)), float(duty.max(initial=0.0))
    ok = lo >= 0.0 and hi <= s.max_duty
    where = ""
    if not ok:
        k, ch = np.unravel_index(int(np.argmax((duty > s.max_duty) | (duty < 0))), duty.shape)
        where = f"; first at t = {t[k]:.4f} s on heater channel {ch}: {duty[k, ch]:.4g}"
    out.append(_record("heater_duty_within_limits", ok,
                       f"duty in [{lo:.4g}, {hi:.4g}], allowed [0, {s.max_duty}]{where}"))
    lo, hi = float(p.min(initial=0.0)), float(p.max(initial=0.0))
    ok = lo >= 0.0 and hi <= s.max_pressure_pa
    where = ""
    if not ok:
        k, ch = np.unravel_index(int(np.argmax((p > s.max_pressure_pa) | (p < 0))), p.shape)
        where = f"; first at t = {t[k]:.4f} s on chamber {ch}: {p[k, ch]:.6g} Pa"
    out.append(_record("pressure_within_limits", ok,
                       f"pressure in [{lo:.6g}, {hi:.6g}] Pa, allowed [0, {s.max_pressure_pa}] "
                       f"Pa{where}"))
    out.append(_record("pressure_limit_within_full_scale", s.max_pressure_pa <= s.full_scale_pa,
                       f"max_pressure_pa {s.max_pressure_pa} Pa, regulator full scale "
                       f"{s.full_scale_pa} Pa"))
    return out


def board_backlog_us(changed: np.ndarray, rate_hz: float, n_pressure: int) -> np.ndarray:
    """How far (us) the board is behind after each cycle, given the number of heater channels
    changed per cycle, shape (n,): ``b_k = max(0, b_{k-1} + busy(changed_k) - period)``."""
    period_us = 1e6 / rate_hz
    busy = np.array([board_busy_us(int(c), n_pressure) for c in range(N_PWM + 1)])
    backlog = np.zeros(len(changed))
    b = 0.0
    for k, c in enumerate(changed):
        b = max(0.0, b + busy[int(c)] - period_us)
        backlog[k] = b
    return backlog


def check_rate(s) -> list[dict]:
    """The board keeps up with the loop: its backlog never reaches one period."""
    _, duty, _ = command_samples(s)
    counts = np.rint(duty * PWM_MAX_COUNT).astype(np.int64)
    # the first command after the outputs were off writes every channel
    changed = np.concatenate([[N_PWM], (np.diff(counts, axis=0) != 0).sum(axis=1)])
    backlog = board_backlog_us(changed, s.rate_hz, s.n_chambers)
    period_us = 1e6 / s.rate_hz
    worst = int(np.argmax(backlog))
    ok = bool(backlog[worst] < period_us)
    sustained = int(np.percentile(changed[1:], 90)) if len(changed) > 1 else 0
    max_rate = 1e6 / board_busy_us(max(sustained, 0), s.n_chambers)
    return [_record("board_keeps_up_with_rate", ok,
                    f"board backlog up to {backlog[worst]:.0f} us (period {period_us:.0f} us) "
                    f"at {s.rate_hz:g} Hz; {sustained} heater channels change in 90 % of cycles, "
                    f"which the board keeps up with up to {max_rate:.0f} Hz")]


def check_board(s, ready) -> list[dict]:
    """The board's READY matches the scenario's channels."""
    return [
        _record("board_pressure_channels", ready.n_pressure == s.n_chambers,
                f"board has {ready.n_pressure} regulator channels, scenario uses "
                f"{s.n_chambers} ({s.n_segments} segments x 4)"),
        _record("board_heater_channels",
                all(c < ready.n_pwm for prof in s.heater for c in prof.channels),
                f"board has {ready.n_pwm} heater channels, scenario uses "
                f"{sorted({c for prof in s.heater for c in prof.channels})}"),
    ]


def check_bodies(body_ids: Iterable[int], models) -> list[dict]:
    """Every tracked rigid body is defined in Motive."""
    defined = {rb.id: rb.name for rb in models.rigid_bodies}
    missing = [b for b in body_ids if b not in defined]
    return [_record("mocap_bodies_defined", not missing,
                    f"scenario tracks {list(body_ids)}, Motive defines "
                    f"{dict(sorted(defined.items())) or 'no rigid bodies'}"
                    + (f"; missing {missing}" if missing else ""))]


def check_scenario(s) -> list[dict]:
    """The checks that need no device: profiles and rate."""
    return check_profiles(s) + check_rate(s)


def raise_if_failed(records: list[dict]) -> None:
    """PreflightError listing every failed record."""
    bad = [r for r in records if not r["ok"]]
    if bad:
        raise PreflightError("pre-flight failed, no output was switched on: "
                             + "; ".join(f"{r['check']}: {r['detail']}" for r in bad))
