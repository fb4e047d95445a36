"""Discrete-time state-space simulation, exact in state space and fast in NumPy.

``x[k+1] = A x[k] + B u[k],  y[k] = C x[k] + D u[k]``. The recursion is evaluated in lifted
(block) form: with a block of L samples, the outputs of a block are ``O x_j + T u_blk`` (O the
L-step observability matrix, T the block-Toeplitz matrix of Markov parameters) and the state
at the next block start is ``A^L x_j + R u_blk``. Only the N / L block-start states are computed
in a Python loop; everything else is one matrix product. This is the same arithmetic as the
sample-by-sample recursion (no transfer-function polynomials, whose coefficients lose all
accuracy for poles clustered near z = 1: ss2tf + lfilter of an order-8 model at dt = 2 ms was
wrong by a factor 1e42).
"""

from __future__ import annotations

import numpy as np

_BLOCK = 64


def _lift(A: np.ndarray, B: np.ndarray, C: np.ndarray, L: int):
    """O (L p, n), T (L p, L m) lower block-Toeplitz without D, R (n, L m), A^L (n, n)."""
    n = A.shape[0]
    p, m = C.shape[0], B.shape[1]
    O = np.empty((L * p, n))
    Ak = np.eye(n)
    AkB = []                                    # A^k B, k = 0..L-1
    for k in range(L):
        O[k * p:(k + 1) * p] = C @ Ak
        AkB.append(Ak @ B)
        Ak = A @ Ak
    # Markov parameters C A^k B (k = 0..L-2), with a zero block for the (strictly) upper part
    markov = np.zeros((L + 1, p, m))
    if L > 1:
        markov[1:L] = np.einsum("pn,knm->kpm", C, np.asarray(AkB[:L - 1]))
    i, j = np.indices((L, L))
    idx = np.where(i > j, i - j, 0)             # block (i, j) holds C A^(i-1-j) B
    T = markov[idx].transpose(0, 2, 1, 3).reshape(L * p, L * m)
    R = np.hstack([AkB[L - 1 - j] for j in range(L)])
    return O, T, R, Ak


def simulate(A, B, C, D, u, x0=None, block: int = _BLOCK) -> np.ndarray:
    """Output y (N, p) of the discrete system for input u (N, m) from state x0 (n,) or zero.

    Parameters
    ----------
    A, B, C, D : (n, n), (n, m), (p, n), (p, m) system matrices.
    u : (N, m) input (or (N,) for one input).
    x0 : (n,) initial state; ``None`` is zero. For several initial states at once use
        :func:`free_response`.
    block : samples per lifted block (accuracy does not depend on it).
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    N, m = u.shape
    n, p = A.shape[0], C.shape[0]
    if B.shape != (n, m) or C.shape[1] != n or D.shape != (p, m):
        raise ValueError(f"simulate: shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape} "
                         f"and u {u.shape} do not match")
    y = u @ D.T
    if n == 0 or N == 0:
        return y
    L = max(1, min(block, N))
    O, T, R, AL = _lift(A, B, C, L)
    nb = -(-N // L)
    U = np.zeros((nb * L, m))
    U[:N] = u
    Ub = U.reshape(nb, L * m)                     # one row per block
    X = np.empty((nb, n))
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
    for j in range(nb):                           # block-start states
        X[j] = x
        x = AL @ x + R @ Ub[j]
    Y = X @ O.T + Ub @ T.T                        # (nb, L p)
    return y + Y.reshape(nb * L, p)[:N]


def free_response(A, C, X0, N: int, block: int = _BLOCK) -> np.ndarray:
    """``C A^k X0`` for k = 0..N-1: shape (N, p) for X0 (n,), or (N, p, r) for X0 (n, r)."""
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    X0 = np.asarray(X0, dtype=float)
    vec = X0.ndim == 1
    X0 = X0[:, None] if vec else X0
    n, r = X0.shape
    p = C.shape[0]
    L = max(1, min(block, N))
    O, _, _, AL = _lift(A, np.zeros((n, 0)), C, L)
    nb = -(-N // L)
    out = np.empty((nb, L * p, r))
    X = X0.copy()
    for j in range(nb):
        out[j] = O @ X
        X = AL @ X
    out = out.reshape(nb * L, p, r)[:N]
    return out[:, :, 0] if vec else out


def simulate_channels(A, B, C, u, block: int = _BLOCK) -> np.ndarray:
    """Zero-state output of each input channel separately: shape (N, p, m), where
    ``[:, :, c]`` is the response of (A, B[:, c], C) to ``u[:, c]`` alone (their sum over c
    is :func:`simulate` with D = 0). One pass for all channels; used for the sensitivities of
    the output to the entries of A and B (prediction-error Jacobian)."""
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    u = np.asarray(u, dtype=float)
    N, m = u.shape
    n, p = A.shape[0], C.shape[0]
    L = max(1, min(block, N))
    O, T, R, AL = _lift(A, B, C, L)
    nb = -(-N // L)
    U = np.zeros((nb * L, m))
    U[:N] = u
    Ub = U.reshape(nb, L, m)
    Wb = np.einsum("nlc,blc->bnc", R.reshape(n, L, m), Ub)     # block input contributions
    Xs = np.empty((nb, n, m))
    X = np.zeros((n, m))
    for j in range(nb):
        Xs[j] = X
        X = AL @ X + Wb[j]
    Y = np.einsum("qn,bnc->bqc", O, Xs) + np.einsum("qlc,blc->bqc", T.reshape(L * p, L, m), Ub)
    return Y.reshape(nb * L, p, m)[:N]
