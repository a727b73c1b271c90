"""A landing run's touchdown and end, after each physics step (see :mod:`hexfail_mj.core.landing`)."""

from __future__ import annotations

import math

from .jit import kernel
from .landing import HOLD_S, TD_DRIFT, TD_R, TD_T, TD_TILT, TD_VH, TD_VZ
from .step import ATTITUDE_LOST, GROUND_CONTACT, NEVER

__all__ = ["landing_end"]


@kernel
def landing_end(i, k, reason, dt, hover, land_step, td_step, td_all, qpos, qvel):
    """The end reason of run i after physics step k, given the floor and attitude checks' ``reason``.

    Without a landing: ``reason`` itself. With one: the first floor contact is
    the touchdown (recorded in td_all[i], the flight goes on), the flight
    ends HOLD_S later on the ground, or when the attitude is lost. land_step,
    td_step, td_all: ``Runs``' arrays of that name (``td``), not the whole Runs,
    which numba would pass array by array.
    """
    if land_step[i] == NEVER:
        return reason
    if td_step[i] == NEVER:
        if reason != GROUND_CONTACT:
            return reason
        td_step[i] = k
        td = td_all[i]
        qx, qy = qpos[4], qpos[5]
        td[TD_T] = k * dt
        td[TD_VZ] = -qvel[2]
        td[TD_TILT] = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))
        td[TD_R] = -qvel[5]
        dn, de = qpos[0] - hover[0], -qpos[1] - hover[1]
        td[TD_DRIFT] = math.sqrt(dn * dn + de * de)
        td[TD_VH] = math.sqrt(qvel[0] * qvel[0] + qvel[1] * qvel[1])
        return 0
    if reason == ATTITUDE_LOST:
        return reason
    if (k - td_step[i]) * dt >= HOLD_S - 0.5 * dt:
        return GROUND_CONTACT
    return 0
