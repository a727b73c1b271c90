r"""The flight metrics as running reductions, compiled: one control sample at a time.

Every simulation folds its control samples from the *reference time* on (the
kill time, which a healthy flight has too) into one row of accumulators with
:func:`accumulate`: the single flight inside its loop
(:func:`hexfail_mj.core.loops.run_span`, at the full control rate whatever
rate it records at), whether a single flight or a run of a campaign. The metrics and the verdict
(:mod:`hexfail_mj.results.metrics`) are read off that row, so a flight and a
campaign run are judged by the same arithmetic.

The first sample is the reference: the state at the kill is kept, so that
the deviation the failure caused (the growth of the position error beyond
its value at the kill) is told apart from a start offset still decaying. The
heading is unwrapped sample to sample, so a spin of many turns counts as such.
The *tail* (from ``tail_start_s``) is where a recovered heading must have
settled; ``growth_ref_s`` is the time whose yaw rate the final one is compared
with, to tell a spin that still accelerates.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel
from .state import wrap_angle

__all__ = ["ACC_SIZE", "new_accumulators", "accumulate", "reduce_samples", "reference_time", "reduction_windows"]

# Accumulator slots (one row per run)
N_SAMPLES = 0
MAX_ERR2 = 1  # max |p - setpoint|^2 [m^2]
MIN_COS_TILT = 2  # min cos(tilt) = R_33
PEAK_OMEGA = 3  # peak produced rotor speed [rad/s]
SAT_SAMPLES = 4  # control samples with a clipped command
PSI_UNWRAPPED = 5  # heading, unwrapped from the reference [rad]
PSI_LAST = 6  # last heading, wrapped [rad]
TAIL_N = 7  # samples in the tail
TAIL_MAX_HEADING_ERR = 8  # max |psi - psi_setpoint| in the tail [rad]
TAIL_PSI0 = 9  # unwrapped heading at the tail's start [rad]
R_GROWTH_REF = 10  # yaw rate at growth_ref_s [rad/s]
MAX_ABS_R = 11  # max |r| [rad/s]
REF_X = 12  # 12 slots: the state at the reference time (the kill)
LAST_X = 24  # 12 slots: the last sample's state
LAST_T = 36  # time of the last sample [s]
GROWTH_N = 37  # samples after growth_ref_s
ACC_SIZE = 38


def new_accumulators(N: int) -> np.ndarray:
    """N rows of accumulators before any sample."""
    acc = np.zeros((N, ACC_SIZE))
    acc[:, MIN_COS_TILT] = 1.0
    return acc


@kernel(inline=True)
def accumulate(acc, t, x, cos_tilt, omega, saturated, setpoint, tail_start_s, growth_ref_s):
    """Fold one control sample into acc (ACC_SIZE,).

    t : sample time [s]; x : paper state; cos_tilt : R_33 = cos(phi) cos(theta);
    omega : produced rotor speeds [rad/s]; saturated : the command was clipped.
    """
    if acc[N_SAMPLES] == 0.0:
        for j in range(12):
            acc[REF_X + j] = x[j]
        acc[PSI_UNWRAPPED] = x[5]
    else:
        acc[PSI_UNWRAPPED] += wrap_angle(x[5] - acc[PSI_LAST])
    acc[PSI_LAST] = x[5]
    acc[N_SAMPLES] += 1.0
    e0, e1, e2 = x[0] - setpoint[0], x[1] - setpoint[1], x[2] - setpoint[2]
    err2 = e0 * e0 + e1 * e1 + e2 * e2
    if err2 > acc[MAX_ERR2]:
        acc[MAX_ERR2] = err2
    if cos_tilt < acc[MIN_COS_TILT]:
        acc[MIN_COS_TILT] = cos_tilt
    for j in range(omega.shape[0]):
        if omega[j] > acc[PEAK_OMEGA]:
            acc[PEAK_OMEGA] = omega[j]
    if saturated:
        acc[SAT_SAMPLES] += 1.0
    r = abs(x[11])
    if r > acc[MAX_ABS_R]:
        acc[MAX_ABS_R] = r
    if t >= tail_start_s:
        if acc[TAIL_N] == 0.0:
            acc[TAIL_PSI0] = acc[PSI_UNWRAPPED]
        acc[TAIL_N] += 1.0
        h = abs(wrap_angle(x[5] - setpoint[3]))
        if h > acc[TAIL_MAX_HEADING_ERR]:
            acc[TAIL_MAX_HEADING_ERR] = h
    if t <= growth_ref_s:
        acc[R_GROWTH_REF] = x[11]
    else:
        acc[GROWTH_N] += 1.0
    for j in range(12):
        acc[LAST_X + j] = x[j]
    acc[LAST_T] = t


@kernel
def reduce_samples(T, X, Omega, Sat, setpoint, tail_start_s, growth_ref_s, acc):
    """accumulate() over the rows of a recorded flight (T (S,), X (S, 12), Omega (S, n), Sat (S,))."""
    for s in range(X.shape[0]):
        accumulate(acc, T[s], X[s], math.cos(X[s, 3]) * math.cos(X[s, 4]), Omega[s], Sat[s], setpoint,
                   tail_start_s, growth_ref_s)  # fmt: skip


def reference_time(at_s: float, end_s: float, period_s: float) -> float:
    """Where a flight's metrics start [s]: its kill time ``at_s``, if that leaves at least two
    control periods before the end; otherwise the start (a healthy flight shorter than its default
    kill time)."""
    return at_s if at_s <= end_s - 2.0 * period_s else 0.0


def reduction_windows(reference_s: float, end_s: float) -> tuple[float, float]:
    """(tail_start_s, growth_ref_s) of a flight measured from ``reference_s`` to ``end_s``.

    The tail is the last quarter of the measured window (where a recovered
    heading must have settled); the growth reference is 1 s before the end,
    or a quarter of the window if that is shorter.
    """
    span = max(0.0, end_s - reference_s)
    return reference_s + 0.75 * span, end_s - min(1.0, 0.25 * span)
