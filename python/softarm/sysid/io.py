"""Load input/output records for identification from CSV files.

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
