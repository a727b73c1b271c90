r"""Controllability of the pair (A, B_c), B_c = B W_k M (Eq 33-35, 42-47).

* :func:`controllability_matrix`: U = [B, AB, ..., A^11 B] (Eq 42), the same
  construction and the same numbers as python-control's ``ctrb`` (a test holds
  them equal for all 63 failure sets), without importing python-control: its
  import (matplotlib, scipy.signal) costs 0.9 s, more than classifying all 63
  sets does.
* :func:`ctrb_rank`: rank of U, by SVD of the column-normalised U.
* :func:`uncontrollable_modes`: the PBH test of Eq 44,
  rank [lambda I - A | B] < n, for every eigenvalue lambda of A.
* :func:`controllable_subspace`: an orthonormal basis of R(U) (Eq 45, 47).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = [
    "CTRB_RTOL",
    "controllability_matrix",
    "ctrb_rank",
    "controllable_subspace",
    "uncontrollable_modes",
    "uncontrollable_directions",
    "pbh_deficiency",
    "controllable_initial_condition",
    "is_stabilizable",
    "in_subspace",
]

#: Relative SVD tolerance of the controllability decisions.
CTRB_RTOL = 1e-8


def _rank(M: np.ndarray, rtol: float) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    return 0 if s.size == 0 or s[0] == 0 else int(np.sum(s > rtol * s[0]))


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    r"""U = [B, AB, ..., A^{n-1} B] (Eq 42), n x nm; equals ``control.ctrb(A, B)``.

    Parameters
    ----------
    A : ndarray (n, n)
    B : ndarray (n, m)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if A.shape != (n, n):
        raise ValueError(f"A must be {n} x {n} for B of {n} rows, got {A.shape}")
    U = np.zeros((n, n * m))
    U[:, :m] = B
    for k in range(1, n):
        U[:, k * m : (k + 1) * m] = A @ U[:, (k - 1) * m : k * m]
    return U


def _ctrb_normalised(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    U = controllability_matrix(A, B)
    norms = np.linalg.norm(U, axis=0)
    norms[norms == 0] = 1.0
    return U / norms


def ctrb_rank(A: np.ndarray, B: np.ndarray, rtol: float = CTRB_RTOL) -> int:
    """Rank of U = [B AB ... A^(n-1) B] (Section 4.2.2, 4.3.3)."""
    return _rank(_ctrb_normalised(A, B), rtol)


def controllable_subspace(A: np.ndarray, B: np.ndarray, rtol: float = CTRB_RTOL) -> np.ndarray:
    """Orthonormal basis (n x k) of R(U), the controllable subspace (Eq 45, 47)."""
    return scipy.linalg.orth(_ctrb_normalised(A, B), rcond=rtol)


def in_subspace(basis: np.ndarray, v: np.ndarray, atol: float = 1e-9) -> bool:
    """Whether v lies in the span of the orthonormal ``basis``."""
    v = np.asarray(v, dtype=float)
    resid = v - basis @ (basis.T @ v)
    return bool(np.linalg.norm(resid) <= atol * max(1.0, np.linalg.norm(v)))


def pbh_deficiency(A: np.ndarray, B: np.ndarray, lam: complex, rtol: float = 1e-10) -> int:
    """n - rank [lambda I - A | B] (Eq 44): > 0 iff the mode lambda is uncontrollable.

    Ill-conditioned near an uncontrollable Jordan chain: at distance delta from
    it the smallest singular value is ~delta^2, so Case 1's controllable
    eigenvalue -K_T/m = -1.3e-5 is indistinguishable from 0 here; use
    :func:`uncontrollable_modes` to list the modes.
    """
    n = A.shape[0]
    return n - _rank(np.hstack([lam * np.eye(n) - A, B]), rtol)


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, rtol: float = CTRB_RTOL) -> np.ndarray:
    """Eigenvalues of the uncontrollable part of A (Kalman decomposition).

    R(U) is A-invariant; with N an orthonormal basis of its orthogonal
    complement, the uncontrollable modes are the eigenvalues of N^T A N.
    This agrees with the PBH test (:func:`pbh_deficiency`) and, unlike a scan
    of eig(A), does not confuse a controllable eigenvalue that lies close to
    an uncontrollable one (Case 1: -K_T/m = -1.3e-5 next to 0).
    """
    basis = controllable_subspace(A, B, rtol)
    if basis.shape[1] == A.shape[0]:
        return np.array([])
    N = scipy.linalg.null_space(basis.T)
    return np.sort_complex(np.linalg.eigvals(N.T @ A @ N))


def uncontrollable_directions(A: np.ndarray, B: np.ndarray, rtol: float = CTRB_RTOL) -> np.ndarray:
    """Basis (k x n rows) of the orthogonal complement of R(U), in reduced form.

    Rows are scaled so that k pivot coordinates (chosen by pivoted QR) form
    the identity, which makes them comparable with the paper's vectors.
    """
    basis = controllable_subspace(A, B, rtol)
    N = scipy.linalg.null_space(basis.T)
    if N.shape[1] == 0:
        return np.zeros((0, A.shape[0]))
    _, _, piv = scipy.linalg.qr(N.T, pivoting=True)
    k = N.shape[1]
    R = (N @ np.linalg.inv(N[np.sort(piv[:k]), :])).T
    R[np.abs(R) < 1e-12] = 0.0
    return R


def is_stabilizable(A: np.ndarray, B: np.ndarray) -> bool:
    """Every uncontrollable mode strictly stable (PBH, Section 4.3.3)."""
    modes = uncontrollable_modes(A, B)
    return bool(np.all(np.real(modes) < 0))


def controllable_initial_condition(
    x0: np.ndarray, A: np.ndarray, B: np.ndarray, free: tuple[int, ...] = (5, 11)
) -> np.ndarray:
    """x0 with the ``free`` coordinates changed so that it lies in R(U).

    Sections 5.3.2 and 5.6.2: keep every coordinate but psi and r (indices 5
    and 11) and choose those from the controllable subspace (Eq 45, 47).
    """
    N = scipy.linalg.null_space(controllable_subspace(A, B).T)  # complement basis, n x k
    x = np.array(x0, dtype=float)
    if N.shape[1] == 0:
        return x
    free = list(free)
    fixed = [i for i in range(x.size) if i not in free]
    # N^T x = 0  ->  N_free^T x_free = -N_fixed^T x_fixed
    sol, *_ = np.linalg.lstsq(N[free].T, -N[fixed].T @ x[fixed], rcond=None)
    x[free] = sol
    if np.linalg.norm(N.T @ x) > 1e-9 * max(1.0, np.linalg.norm(x)):
        raise ValueError("the free coordinates cannot bring x0 into the controllable subspace")
    return x
