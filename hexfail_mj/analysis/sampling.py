r"""The sampled loop: is the paper's controller stable at a given control rate?

The paper designs K in continuous time (Section 5.1); a flight computer runs
it every T seconds and holds the command in between (zero-order hold). The
sampled closed loop of the healthy hover model (Appendix A) is

.. math:: \Delta x_{k+1} = (\Phi - \Gamma K) \Delta x_k, \qquad
          \Phi = e^{AT}, \quad \Gamma = \int_0^T e^{A s} ds \, B,

stable when the spectral radius of :math:`\Phi - \Gamma K` is below one. For
Table 1 and Section 5.1's Q and R that holds above 310.5 Hz: the fastest
closed-loop modes of the continuous design sit near ``|s|`` = 617 rad/s, close to
the Nyquist limit of slower loops.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from .airframe import Airframe
from .linear_model import input_matrix, state_matrix

__all__ = ["sampled_spectral_radius", "slowest_stable_rate"]


def sampled_spectral_radius(K: np.ndarray, p: Airframe, rate_hz: float) -> float:
    """Spectral radius of the zero-order-hold closed loop Phi - Gamma K at ``rate_hz``; ``inf`` where
    the loop is so slow that Phi overflows (its growth over one period exceeds a float's range)."""
    A, B = state_matrix(p), input_matrix(p)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    with np.errstate(over="ignore", invalid="ignore"):
        E = expm(M / float(rate_hz))
        F = E[:n, :n] - E[:n, n:] @ K
    if not np.isfinite(F).all():
        return math.inf
    return float(np.abs(np.linalg.eigvals(F)).max())


def slowest_stable_rate(K: np.ndarray, p: Airframe, physics_hz: float = 1000.0) -> float:
    """The slowest control rate physics_hz / k (k = 1, 2, ...) whose sampled loop is stable [Hz]."""
    best = None
    for k in range(1, 1001):
        rate = physics_hz / k
        if sampled_spectral_radius(K, p, rate) >= 1.0:
            break
        best = rate
    if best is None:
        raise ValueError(f"the sampled loop is unstable even at the physics rate {physics_hz:g} Hz")
    return best
