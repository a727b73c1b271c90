r"""The emergency landing: a descending setpoint for the same regulator, and the touchdown, compiled.

The paper's aim is a vehicle stable enough after a failure "so that pilots can
perform an emergency landing" (Section 1). A landing run keeps the paper's
controller and gain; only its setpoint moves. From ``Runs.land_step`` on,
the setpoint's altitude descends at ``Runs.descent`` [m/s]:

.. math:: z_{sp}(t) = z_{hover} + v_d (t - t_{land}) \quad \text{(NED, down positive)}

and goes on descending below the floor, so the vehicle is pressed onto it
after touchdown. The LQR has no integral action, so a ramp is tracked with a
constant lag (the vehicle is above its setpoint while descending; measured in
docs/method.md). The first floor contact of a landing run is its *touchdown*
(:func:`hexfail_mj.core.touchdown.landing_end` records the state then, ``Runs.td``); the flight goes on
for :data:`HOLD_S` on the ground and ends then (reason ground contact), or
earlier when the vehicle tips over (attitude lost). A run without a landing
ends at its first floor contact, as before.
"""

from __future__ import annotations

from .jit import kernel

__all__ = ["HOLD_S", "TD_SIZE", "TD_T", "TD_VZ", "TD_TILT", "TD_R", "TD_DRIFT", "TD_VH", "setpoint_now"]

#: Time a landing flight goes on after its touchdown [s].
HOLD_S = 1.0
#: Touchdown record slots: time [s], vertical speed (down) [m/s], tilt [deg], yaw rate [rad/s],
#: horizontal distance from the point below the hover [m], horizontal speed [m/s].
TD_T, TD_VZ, TD_TILT, TD_R, TD_DRIFT, TD_VH = 0, 1, 2, 3, 4, 5
TD_SIZE = 6


@kernel
def setpoint_now(k, dt, hover, sp, land_step, descent):
    """sp (4,) = the hover setpoint (4,), its altitude descending once a run's landing started at
    ``land_step`` at ``descent`` [m/s] (a run's ``Runs.sp[i]``, ``land_step[i]``, ``descent[i]``: a kernel
    given the whole Runs compiles three times slower, numba passing each of its arrays)."""
    for a in range(4):
        sp[a] = hover[a]
    if k >= land_step:
        sp[2] = hover[2] + descent * ((k - land_step) * dt)
