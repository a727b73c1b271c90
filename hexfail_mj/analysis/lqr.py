r"""The LQR gain of Section 5.1, designed once on the healthy vehicle.

:math:`K = R^{-1}(B^T P + N^T)` with P solving the continuous algebraic
Riccati equation for the pair (A, B_FM) of Appendix A, Q and R of Section
5.1 and N = 0. The gain is *not* redesigned after failures (Section 3).

The Riccati equation is solved with :func:`scipy.linalg.solve_continuous_are`,
the solver python-control's :func:`control.lqr` itself calls (without
slycot); importing python-control costs about a second, which every flight
would pay at start-up. ``tests/test_linear_controllability.py`` holds the gain
equal to :func:`control.lqr`'s. Neither refuses an uncontrollable pair: they
may return a "gain" that does not stabilise anything, so :func:`design_lqr`
checks stabilisability first and the closed loop after.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import solve_continuous_are

from .airframe import PAPER, Airframe
from .controllability import is_stabilizable
from .kept import kept
from .linear_model import input_matrix, state_matrix

__all__ = ["PAPER_Q", "PAPER_R", "LQRDesign", "design_lqr", "NotStabilizableError"]

#: Section 5.1: Q = diag(5,5,5,10,10,1,1,1,1,10,10,1).
PAPER_Q = np.diag([5.0, 5, 5, 10, 10, 1, 1, 1, 1, 10, 10, 1])
#: Section 5.1: R = diag(1,1,1,1).
PAPER_R = np.eye(4)


class NotStabilizableError(ValueError):
    """The pair (A, B) has an uncontrollable mode that is not stable; LQR does not exist."""


@dataclasses.dataclass(frozen=True)
class LQRDesign:
    """Gain K (4 x 12), Riccati solution P, closed-loop eigenvalues."""

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray


def design_lqr(
    A: np.ndarray | None = None,
    B: np.ndarray | None = None,
    Q: np.ndarray = PAPER_Q,
    R: np.ndarray = PAPER_R,
    p: Airframe = PAPER,
) -> LQRDesign:
    """LQR gain; by default on the healthy hover model of ``p``.

    Raises
    ------
    NotStabilizableError
        (A, B) not stabilisable, or the returned gain does not stabilise.

    Notes
    -----
    The design is a function of (A, B, Q, R) alone, and every flight asks for it again: the last
    :data:`LQR_CACHE_SIZE` are kept (:func:`~hexfail_mj.analysis.kept.kept`), with read-only arrays, so
    that no caller changes another's gain.
    """
    if A is None or B is None:
        if p is None:
            raise ValueError("give A and B, or the parameters p")
        A, B = state_matrix(p), input_matrix(p)
    return _design(*(np.asarray(M, dtype=float) for M in (A, B, Q, R)))


#: How many designs :func:`design_lqr` keeps: every flight designs its gain again, for a few airframes.
LQR_CACHE_SIZE = 256


@kept(LQR_CACHE_SIZE, errors=(NotStabilizableError,))
def _design(A, B, Q, R) -> LQRDesign:
    """:func:`design_lqr` computed."""
    if not is_stabilizable(A, B):
        raise NotStabilizableError("(A, B) is not stabilisable: no LQR gain exists")
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)  # K = R^-1 B^T P (N = 0)
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(np.real(poles) < 0):
        raise NotStabilizableError("the Riccati solution gives a gain that does not stabilise (A, B)")
    return LQRDesign(K=K, P=P, poles=poles)
