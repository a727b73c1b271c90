r"""The LQR gain of Section 5.1, designed once on the healthy vehicle.

:math:`K = R^{-1}(B^T P + N^T)` with P solving the continuous algebraic
Riccati equation for the pair (A, B_FM) of Appendix A, Q and R of Section
5.1 and N = 0. The gain is *not* redesigned after failures (Section 3).

python-control's :func:`control.lqr` does not refuse an uncontrollable pair:
it may return a "gain" that does not stabilise anything. :func:`design_lqr`
checks stabilisability first and the closed loop after.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np

from .controllability import is_stabilizable
from .linear_model import input_matrix, state_matrix
from .params import HexParams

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
    p: HexParams | None = None,
) -> LQRDesign:
    """LQR gain; by default on the healthy hover model of ``p``.

    Raises
    ------
    NotStabilizableError
        (A, B) not stabilisable, or the returned gain does not stabilise.
    """
    if A is None or B is None:
        if p is None:
            raise ValueError("give A and B, or the parameters p")
        A, B = state_matrix(p), input_matrix(p)
    if not is_stabilizable(A, B):
        raise NotStabilizableError("(A, B) is not stabilisable: no LQR gain exists")
    K, P, poles = control.lqr(A, B, Q, R)
    K, P, poles = np.asarray(K), np.asarray(P), np.asarray(poles)
    if not np.all(np.real(np.linalg.eigvals(A - B @ K)) < 0):
        raise NotStabilizableError("python-control returned a gain that does not stabilise (A, B)")
    return LQRDesign(K=K, P=P, poles=poles)
