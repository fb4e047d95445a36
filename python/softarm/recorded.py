"""Saving, loading and plotting recorded runs (``Trajectory``, ``TrackingResult``).

A recorded run is a set of named arrays over time, ``t`` (T,) first. It saves to ``.npz`` (NumPy)
or ``.h5`` (HDF5, needs h5py), loads back to the same class, and plots the tip position and any
(T, N+1, 3) field at the tip over time. ``RunResult`` (softarm.run_result) is the one-loop's own
record, with MCAP as well.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

__all__ = ["Recorded"]


class Recorded(ABC):
    """Mixin. Subclasses give ``_arrays() -> dict[str, ndarray | float]`` and
    ``_from_arrays(d) -> instance``."""

    @abstractmethod
    def _arrays(self) -> dict:
        """Every recorded array by name, ``t`` (T,) first."""

    @classmethod
    @abstractmethod
    def _from_arrays(cls, d: dict):
        """The instance whose ``_arrays()`` is ``d``."""

    def save(self, path: str | os.PathLike) -> Path:
        """Write every array to ``path`` (.npz or .h5); returns the path."""
        path = Path(path)
        arrays = {k: np.asarray(v) for k, v in self._arrays().items()}
        if path.suffix == ".npz":
            np.savez_compressed(path, __class__=np.array(type(self).__name__), **arrays)
        elif path.suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "w") as f:
                f.attrs["class"] = type(self).__name__
                for k, v in arrays.items():
                    f.create_dataset(k, data=v, compression="gzip" if v.size > 64 else None)
        else:
            raise ValueError(f"path must end in .npz or .h5, got {path.name!r}")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike):
        """Read a file written by :meth:`save` of the same class."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path) as z:
                saved_as = str(z["__class__"])
                d = {k: z[k] for k in z.files if k != "__class__"}
        elif path.suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "r") as f:
                saved_as = str(f.attrs.get("class", ""))
                d = {k: f[k][()] for k in f}
        else:
            raise ValueError(f"path must end in .npz or .h5, got {path.name!r}")
        if saved_as != cls.__name__:
            raise ValueError(f"{path.name} holds a {saved_as}, not a {cls.__name__}")
        return cls._from_arrays(d)

    def plot(self, path: str | os.PathLike | None = None, fields=None):
        """Tip position [mm] and the tip value of each (T, N+1, 3) field in ``fields`` (default:
        all of them, at most 6) over time; saved to ``path`` if given. Returns the figure."""
        import matplotlib.pyplot as plt

        d = self._arrays()
        t = np.asarray(d["t"])
        fields = fields or [k for k, v in d.items() if k not in ("t", "p")
                            and np.ndim(v) == 3 and np.shape(v)[-1] == 3][:6]
        panels = (["p"] if "p" in d else []) + list(fields)
        fig, axes = plt.subplots(len(panels), 1, figsize=(7, 1.9 * len(panels) + 0.6),
                                 sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], panels):
            y = np.asarray(d[name])[:, -1, :]
            scale, unit = (1e3, " [mm]") if name == "p" else (1.0, "")
            for c in range(3):
                ax.plot(t, scale * y[:, c], lw=1.0, label="xyz"[c])
            ax.set_ylabel(f"tip {name}{unit}", fontsize=8)
            ax.legend(fontsize=7, ncol=3, loc="upper right")
            ax.tick_params(labelsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig
