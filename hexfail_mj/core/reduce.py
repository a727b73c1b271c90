"""The flight metrics as running reductions, compiled: one sample at a time.

A single flight reduces its record after the flight
(:func:`hexfail_mj.results.metrics.flight_metrics`), a campaign reduces
every run while it flies (:func:`hexfail_mj.core.loops.batch_control`):
both through :func:`accumulate`, so their metrics are the same arithmetic.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

__all__ = ["ACC_FIELDS", "new_accumulators", "accumulate", "reduce_samples"]

#: Per run: max squared position error [m^2], min cos(tilt) (R_33), peak produced
#: rotor speed [rad/s], number of saturated control samples.
ACC_FIELDS = ("max_err2", "min_cos_tilt", "peak_omega", "saturated_samples")


def new_accumulators(N: int) -> np.ndarray:
    acc = np.zeros((N, len(ACC_FIELDS)))
    acc[:, 1] = 1.0
    return acc


@kernel
def accumulate(acc, x, cos_tilt, omega, saturated, setpoint):
    """Fold one sample into acc (4,): paper state x, cos(tilt) = R_33 = cos(phi) cos(theta),
    produced rotor speeds omega, saturation flag."""
    e0, e1, e2 = x[0] - setpoint[0], x[1] - setpoint[1], x[2] - setpoint[2]
    err2 = e0 * e0 + e1 * e1 + e2 * e2
    if err2 > acc[0]:
        acc[0] = err2
    c = cos_tilt
    if c < acc[1]:
        acc[1] = c
    for j in range(omega.shape[0]):
        if omega[j] > acc[2]:
            acc[2] = omega[j]
    if saturated:
        acc[3] += 1.0


@kernel
def reduce_samples(X, Omega, Sat, setpoint, acc):
    """accumulate() over the rows of a record (X (S, 12), Omega (S, n), Sat (S,))."""
    for s in range(X.shape[0]):
        accumulate(acc, X[s], np.cos(X[s, 3]) * np.cos(X[s, 4]), Omega[s], Sat[s], setpoint)
