"""Load input/output records for identification from CSV files and experiment logs (MCAP).

A CSV file has a header row; one column is time in s (uniformly sampled), the named input and
output columns hold the samples. Units are whatever the file holds (the manipulator logs PWM
counts for inputs and rad / mm for outputs, see :mod:`softarm.manipulator.model`).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from softarm.sysid.subspace import IORecord


def load_csv(path, inputs: list[str], outputs: list[str], time: str = "t_s",
             rtol: float = 1e-3) -> IORecord:
    """Read an :class:`IORecord` from ``path``.

    Raises ValueError naming missing columns, non-numeric cells, fewer than 2 rows, or a time
    column that is not uniformly spaced within ``rtol``.
    """
    path = Path(path)
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        missing = [c for c in [time, *inputs, *outputs] if c not in header]
        if missing:
            raise ValueError(f"{path}: missing columns {missing}; have {header}")
        rows = list(reader)
    if len(rows) < 2:
        raise ValueError(f"{path}: need at least 2 data rows, got {len(rows)}")

    def column(name):
        try:
            return np.array([float(r[name]) for r in rows])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: column {name!r} has a non-numeric cell") from exc

    t = column(time)
    dt = np.diff(t)
    if np.any(dt <= 0) or np.max(np.abs(dt - dt.mean())) > rtol * dt.mean():
        raise ValueError(f"{path}: column {time!r} is not uniformly increasing (needed for "
                         "discrete-time identification); resample first")
    u = np.column_stack([column(c) for c in inputs])
    y = np.column_stack([column(c) for c in outputs])
    return IORecord(u, y, float(dt.mean()), name=path.stem)


def save_csv(path, record: IORecord, inputs: list[str], outputs: list[str],
             time: str = "t_s") -> None:
    """Write ``record`` to ``path`` with the given column names (inverse of :func:`load_csv`)."""
    if len(inputs) != record.u.shape[1] or len(outputs) != record.y.shape[1]:
        raise ValueError("column names must match the record's input and output counts")
    t = np.arange(record.n_samples) * record.dt_s
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([time, *inputs, *outputs])
        for k in range(record.n_samples):
            w.writerow([repr(float(t[k]))] + [repr(float(v)) for v in record.u[k]]
                       + [repr(float(v)) for v in record.y[k]])


def _field(data: dict, path: str):
    v = data
    for part in path.split("."):
        if not isinstance(v, dict) or part not in v:
            raise KeyError(path)
        v = v[part]
    return v


def _series(messages, fields: list[str], topic: str) -> tuple[np.ndarray, np.ndarray]:
    t, vals = [], []
    for msg in messages:
        try:
            row = [float(_field(msg.data, f)) for f in fields]
        except KeyError as exc:
            raise ValueError(f"topic {topic!r}: message without field {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"topic {topic!r}: non-numeric value in {fields}") from exc
        t.append(msg.log_time_ns)
        vals.append(row)
    if len(t) < 2:
        raise ValueError(f"topic {topic!r}: need at least 2 messages, got {len(t)}")
    return np.asarray(t, dtype=np.int64), np.asarray(vals)


def load_log(path, input_topic: str, input_fields: list[str], output_topic: str,
             output_fields: list[str], dt_s: float) -> IORecord:
    """An :class:`IORecord` from a project experiment log (MCAP, :mod:`softarm.hardware.runtime.log`).

    Fields are dotted paths inside the JSON messages (e.g. ``"duty.0"`` for nested dicts). The
    record is resampled on a uniform grid of step ``dt_s`` (s) over the time both topics cover:
    inputs with a zero-order hold (the last command sent, as the board applies it), outputs by
    linear interpolation between measurements.
    """
    from softarm.hardware.runtime.log import read_log

    if not dt_s > 0:
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    log = read_log(path)
    tu_ns, u = _series(log.topic(input_topic), input_fields, input_topic)
    ty_ns, y = _series(log.topic(output_topic), output_fields, output_topic)
    ref = min(tu_ns[0], ty_ns[0])             # relative times keep full float precision
    tu, ty = (tu_ns - ref) * 1e-9, (ty_ns - ref) * 1e-9
    t0, t1 = max(tu[0], ty[0]), min(tu[-1], ty[-1])
    if t1 - t0 < 2 * dt_s:
        raise ValueError(f"{path}: the input and output topics overlap for only {t1 - t0:.3g} s")
    grid = np.arange(t0, t1, dt_s)
    idx = np.searchsorted(tu, grid + 1e-6 * dt_s, side="right") - 1
    ug = u[np.clip(idx, 0, len(tu) - 1)]
    yg = np.column_stack([np.interp(grid, ty, y[:, i]) for i in range(y.shape[1])])
    return IORecord(ug, yg, dt_s, name=Path(path).stem)
