r"""Controllability of the pair (A, B_c), B_c = B W_k M (Eq 33-35, 42-47).

* :func:`ctrb_rank`: rank of the controllability matrix U = [B, AB, ..., A^11 B]
  (python-control ``ctrb``), by SVD of the column-normalised U.
* :func:`uncontrollable_modes`: the PBH test of Eq 44,
  rank [lambda I - A | B] < n, for every eigenvalue lambda of A.
* :func:`controllable_subspace`: an orthonormal basis of R(U) (Eq 45, 47).
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg

__all__ = [
    "CTRB_RTOL",
    "ctrb_rank",
    "controllable_subspace",
    "uncontrollable_modes",
    "is_stabilizable",
    "in_subspace",
]

#: Relative SVD tolerance of the controllability decisions.
CTRB_RTOL = 1e-8


def _rank(M: np.ndarray, rtol: float) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    return 0 if s.size == 0 or s[0] == 0 else int(np.sum(s > rtol * s[0]))


def _ctrb_normalised(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    U = np.asarray(control.ctrb(A, B))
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


def uncontrollable_modes(A: np.ndarray, B: np.ndarray, rtol: float = CTRB_RTOL) -> np.ndarray:
    """Eigenvalues of A that fail the PBH test rank [lambda I - A | B] = n (Eq 44).

    Repeated eigenvalues are listed once per missing rank.
    """
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    out = []
    seen: list[complex] = []
    scale = max(np.abs(A).max(), np.abs(B).max(), 1.0)
    for lam in eig:
        if any(abs(lam - s) <= 1e-9 * scale for s in seen):
            continue
        seen.append(lam)
        deficit = n - _rank(np.hstack([lam * np.eye(n) - A, B]) / scale, rtol)
        out.extend([lam] * deficit)
    return np.array(out)


def is_stabilizable(A: np.ndarray, B: np.ndarray) -> bool:
    """Every uncontrollable mode strictly stable (PBH, Section 4.3.3)."""
    modes = uncontrollable_modes(A, B)
    return bool(np.all(np.real(modes) < 0))
