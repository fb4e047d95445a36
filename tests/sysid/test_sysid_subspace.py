"""Identification tests on simulated records of the dissertation's printed 25 mm model.

The answers are the printed model (Section 2.2.5): its poles, and its noise-free output.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.signal import dlsim
from softarm import metrics
from softarm.manipulator.model import printed_model_25mm
from softarm.sysid import subspace as S
from softarm.sysid.io import load_csv, load_log, save_csv

DT = 0.02          # s, 50 Hz camera rate
N_EST = 30000      # 600 s: three time constants of the slowest pole (194 s)
N_VAL = 10000


def _discretize(model, dt):
    n, m = model.B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = model.A * dt
    big[:n, n:] = model.B * dt
    E = sla.expm(big)
    return E[:n, :n], E[:n, n:]


@pytest.fixture(scope="module")
def records():
    model = printed_model_25mm()
    Ad, Bd = _discretize(model, DT)
    rng = np.random.default_rng(2024)
    # random binary PWM excitation, +-1500 counts about mid-scale, switching every sample
    u = rng.choice([-1500.0, 1500.0], size=(N_EST, 2))
    uv = rng.choice([-1500.0, 1500.0], size=(N_VAL, 2))
    y = dlsim((Ad, Bd, model.C, model.D, DT), u)[1]
    yv = dlsim((Ad, Bd, model.C, model.D, DT), uv)[1]
    return model, u, y, uv, yv, rng


def _noisy(y, snr_db, rng):
    sd = np.sqrt(np.mean(y ** 2, axis=0)) / 10 ** (snr_db / 20)
    return y + rng.normal(size=y.shape) * sd


def _pole_errors(identified, true):
    return np.array([np.min(np.abs(identified - p)) / abs(p) for p in true])


def test_noise_free_record_recovers_printed_poles(records):
    model, u, y, _, _, _ = records
    mdl = S.moesp(S.IORecord(u[:6000], y[:6000], DT), horizon=10)
    assert mdl.order == 4
    err = _pole_errors(mdl.poles_continuous(), np.linalg.eigvals(model.A))
    assert np.all(err < 1e-3), err


@pytest.mark.parametrize("snr_db", [20.0, 10.0])
def test_noisy_records_poles_fit_and_noise_floor(records, snr_db):
    model, u, y, uv, yv, rng = records
    yn = _noisy(y, snr_db, rng)
    yvn = _noisy(yv, snr_db, rng)
    est = S.IORecord(u, yn, DT)
    sub = S.moesp(est, horizon=15)                 # order from the singular-value gap
    assert sub.order == 4
    mdl = S.refine_pem(sub, est)
    err = _pole_errors(mdl.poles_continuous(), np.linalg.eigvals(model.A))
    assert np.all(err < 0.05), err
    val = S.IORecord(uv, yvn, DT)
    rep = S.fit_report(mdl, val)
    floor = metrics.fit_percent(yv, yvn)           # fit of the true noise-free output
    assert rep["fit_percent"] >= floor - 1.0, (rep["fit_percent"], floor)
    clean_fit = metrics.fit_percent(rep["y_sim"], yv)
    if snr_db == 20.0:
        assert clean_fit >= 98.0, clean_fit
    assert rep["nmae_percent"] > 0 and rep["nrmse_percent"] >= rep["nmae_percent"]


def test_identify_selects_order_on_held_out_data(records):
    _, u, y, _, _, _ = records
    out = S.identify(S.IORecord(u[:9000], y[:9000], DT), horizon=10, orders=range(1, 7))
    assert out["order"] == 4
    assert out["validation"]["fit_percent"] > 99.0
    assert out["order_fits"][4] > out["order_fits"][2]


def test_too_short_record_is_rejected(records):
    _, u, y, _, _, _ = records
    with pytest.raises(ValueError, match="too short"):
        S.moesp(S.IORecord(u[:50], y[:50], DT), horizon=15)


def test_constant_input_is_rejected(records):
    _, _, y, _, _, _ = records
    u = np.ones((3000, 2)) * 100.0
    with pytest.raises(ValueError, match="persistently exciting"):
        S.moesp(S.IORecord(u, y[:3000], DT), horizon=10)


def test_identical_input_channels_are_rank_deficient(records):
    _, u, y, _, _, _ = records
    same = np.column_stack([u[:3000, 0], u[:3000, 0]])
    with pytest.raises(ValueError, match="rank"):
        S.moesp(S.IORecord(same, y[:3000], DT), horizon=10)


def test_csv_round_trip(tmp_path, records):
    _, u, y, _, _, _ = records
    rec = S.IORecord(u[:200], y[:200], DT)
    path = tmp_path / "run.csv"
    save_csv(path, rec, ["V1", "V2"], ["theta_rad", "rho_mm"])
    back = load_csv(path, ["V1", "V2"], ["theta_rad", "rho_mm"])
    assert back.dt_s == pytest.approx(DT, rel=1e-9)
    np.testing.assert_array_equal(back.u, rec.u)
    np.testing.assert_array_equal(back.y, rec.y)
    with pytest.raises(ValueError, match="missing columns"):
        load_csv(path, ["V3"], ["rho_mm"])


def test_continuous_conversion_matches_printed_model(records):
    model = records[0]
    Ad, Bd = _discretize(model, DT)
    dm = S.DiscreteModel(Ad, Bd, model.C, model.D, np.zeros(4), DT)
    Ac, Bc, _, _ = dm.to_continuous()
    np.testing.assert_allclose(Ac, model.A, atol=1e-8 * np.abs(model.A).max())
    np.testing.assert_allclose(Bc, model.B, atol=1e-10)


def test_experiment_log_loads_and_resamples(tmp_path, records):
    pytest.importorskip("mcap")
    from softarm.hardware.runtime.log import McapLogger

    _, u, y, _, _, _ = records
    path = tmp_path / "run.mcap"
    t0 = 1_700_000_000_000_000_000
    with McapLogger(path) as log:
        for k in range(400):
            t = t0 + int(k * DT * 1e9)
            log.log("/board/command", {"duty": {"V1": float(u[k, 0]), "V2": float(u[k, 1])}}, t)
            log.log("/tip/polar", {"theta_rad": float(y[k, 0]), "rho_mm": float(y[k, 1])},
                    t + 1000)
    rec = load_log(path, "/board/command", ["duty.V1", "duty.V2"], "/tip/polar",
                   ["theta_rad", "rho_mm"], DT)
    assert rec.dt_s == DT and rec.n_samples >= 398
    np.testing.assert_allclose(rec.u[:300], u[:300])
    np.testing.assert_allclose(rec.y[1:300], y[1:300], rtol=1e-3, atol=1e-6 * np.abs(y).max())
    with pytest.raises(ValueError, match="without field"):
        load_log(path, "/board/command", ["duty.V3"], "/tip/polar", ["rho_mm"], DT)
