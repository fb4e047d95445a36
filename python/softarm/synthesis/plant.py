"""Generalized plant in the regulator form (2.8), sparsity masks (2.9), closed-loop helpers.

State feedback ``u = K x`` (``C2 = I`` in (2.8)), so the closed loop from the disturbance w to
the regulated output z is ``(A + B2 K, B1, C1 + D12 K, D11)`` as in the BMI (2.10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softarm.synthesis.hinf_norm import NormResult, hinf_norm


@dataclass(frozen=True)
class RegulatorPlant:
    """Plant (2.8) for state feedback. Shapes: ``A`` (n, n), ``B1`` (n, nw), ``B2`` (n, nu),
    ``C1`` (nz, n), ``D11`` (nz, nw), ``D12`` (nz, nu). ``name`` is for reports only."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    name: str = "plant"

    def __post_init__(self) -> None:
        n = self.A.shape[0]
        checks = {
            "A": (self.A.shape, (n, n)),
            "B1": (self.B1.shape[0], n), "B2": (self.B2.shape[0], n), "C1": (self.C1.shape[1], n),
            "D11": (self.D11.shape, (self.C1.shape[0], self.B1.shape[1])),
            "D12": (self.D12.shape, (self.C1.shape[0], self.B2.shape[1])),
        }
        for name, (got, want) in checks.items():
            if got != want:
                raise ValueError(f"RegulatorPlant.{name}: shape {got} does not match {want}")
        for name in ("A", "B1", "B2", "C1", "D11", "D12"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"RegulatorPlant.{name} contains NaN or inf")

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        """Number of control inputs (rows of K)."""
        return self.B2.shape[1]

    def reduced(self) -> RegulatorPlant:
        """Same closed-loop norm with identically zero disturbance channels removed.

        (2.8) pads B1 and D11 with 3N zero columns; dropping them shrinks the LMI (2.10) from
        9N to 6N rows without changing any closed-loop transfer function.
        """
        keep = np.any(self.B1 != 0, axis=0) | np.any(self.D11 != 0, axis=0)
        if not np.any(keep):
            keep[0] = True
        return RegulatorPlant(self.A, self.B1[:, keep], self.B2, self.C1, self.D11[:, keep],
                              self.D12, self.name)

    def shifted(self, alpha: float) -> RegulatorPlant:
        """Plant with ``A + alpha I``: a bound certified for it also certifies that every
        closed-loop pole lies left of ``-alpha`` (decay-rate constraint) and, by the maximum
        modulus principle, bounds the true closed-loop norm from above. alpha in 1/s."""
        if alpha < 0 or not np.isfinite(alpha):
            raise ValueError(f"decay rate alpha must be finite and >= 0 (1/s), got {alpha}")
        return RegulatorPlant(self.A + alpha * np.eye(self.n), self.B1, self.B2, self.C1,
                              self.D11, self.D12, self.name)

    def closed_loop(self, K: np.ndarray):
        """Closed loop (A + B2 K, B1, C1 + D12 K, D11) of (2.10); K shape (nu, n)."""
        K = np.asarray(K, dtype=float)
        if K.shape != (self.nu, self.n):
            raise ValueError(f"K must have shape {(self.nu, self.n)}, got {K.shape}")
        return self.A + self.B2 @ K, self.B1, self.C1 + self.D12 @ K, self.D11

    def check_stabilizable(self, alpha: float = 0.0) -> None:
        """Raise ValueError if some mode with Re >= -alpha is uncontrollable from B2 (PBH)."""
        ev = np.linalg.eigvals(self.A)
        scale = max(1.0, float(np.linalg.norm(self.A, 2)))
        for lam in ev:
            if lam.real >= -alpha - 1e-12 * scale:
                M = np.hstack([self.A - lam * np.eye(self.n), self.B2])
                s = np.linalg.svd(M, compute_uv=False)
                if s[-1] <= 1e-9 * scale:
                    raise ValueError(
                        f"plant {self.name!r} is not stabilizable: the mode lambda = {lam:.6g} "
                        f"(Re >= {-alpha:g}) is uncontrollable from B2 (PBH rank test)")


def closed_loop_norm(plant: RegulatorPlant, K: np.ndarray, rtol: float = 1e-6) -> NormResult:
    """Certified H-infinity norm of the closed loop of (2.10) for gain K (nu, n)."""
    return hinf_norm(*plant.closed_loop(K), rtol=rtol)


# --------------------------------------------------------------------------- masks (2.9)

def tridiagonal_mask(N: int, blocks: int = 2) -> np.ndarray:
    """Mask of S = {[K1 K2] : K1, K2 in T} from (2.9): ``blocks`` tridiagonal N x N blocks side
    by side. Boolean, shape (N, blocks * N)."""
    return banded_mask(N, 1, blocks)


def banded_mask(N: int, bandwidth: int, blocks: int = 2) -> np.ndarray:
    """Blocks with ``|i - j| <= bandwidth`` (0 = diagonal, 1 = tridiagonal); shape
    (N, blocks * N)."""
    if N < 1 or bandwidth < 0 or blocks < 1:
        raise ValueError(f"need N >= 1, bandwidth >= 0, blocks >= 1; got {N}, {bandwidth}, "
                         f"{blocks}")
    i, j = np.indices((N, N))
    band = np.abs(i - j) <= bandwidth
    return np.hstack([band] * blocks)


def diagonal_mask(N: int, blocks: int = 2) -> np.ndarray:
    """Each segment feeds back only its own states; shape (N, blocks * N)."""
    return banded_mask(N, 0, blocks)


def full_mask(nu: int, n: int) -> np.ndarray:
    """No structure: every entry free; shape (nu, n)."""
    return np.ones((nu, n), dtype=bool)


def check_mask(plant: RegulatorPlant, mask: np.ndarray, alpha: float = 0.0,
               seed: int = 0) -> np.ndarray:
    """Validate a mask and its structural ability to stabilize.

    Returns the mask as bool (nu, n). Raises ValueError on a wrong shape, and when a mode with
    Re >= -alpha is a fixed mode of the structure (an eigenvalue of A + B2 K for every K with
    this sparsity, found as a common eigenvalue of three random structured gains): no gain with
    this mask can move it, so the mask cannot stabilize the plant.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (plant.nu, plant.n):
        raise ValueError(f"mask must have shape {(plant.nu, plant.n)} (nu, n), got {mask.shape}")
    ev0 = np.linalg.eigvals(plant.A)
    scale = max(1.0, float(np.linalg.norm(plant.A, 2)))
    # marginal modes (rounded to Re ~ -1e-13) count: a fixed mode on the axis is not stabilized
    bad = ev0[ev0.real >= -alpha - 1e-9 * scale]
    if bad.size == 0:
        return mask
    rng = np.random.default_rng(seed)
    fixed = bad
    for _ in range(3):
        K = np.where(mask, rng.standard_normal(mask.shape), 0.0) * scale
        ev = np.linalg.eigvals(plant.A + plant.B2 @ K)
        fixed = np.array([lam for lam in fixed
                          if np.min(np.abs(ev - lam)) <= 1e-7 * scale * max(1.0, abs(lam))])
        if fixed.size == 0:
            return mask
    raise ValueError(f"mask cannot stabilize plant {plant.name!r}: mode(s) {fixed} with "
                     f"Re >= {-alpha:g} are fixed modes of this sparsity pattern (no K with the "
                     f"mask moves them)")
