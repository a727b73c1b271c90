"""The simulation loops around the control step: one flight, and one step of a Batch.

:func:`fly_loop` runs a whole flight inside compiled code, calling
libmujoco's ``mj_step`` (or ``mj_step2``/``mj_step1``, so that the
kinematics and sensors read at the next control step describe the new
state); :func:`batch_control` runs the control step of every live run of a
``mujoco.batch.Batch`` between two ``Batch.step`` calls, without the GIL.
"""

from __future__ import annotations

from .jit import kernel
from .libmujoco import mj_forward, mj_step, mj_step1, mj_step2
from .reduce import accumulate
from .state import paper_state, rotation
from .step import control_step, end_reason, plant_step

__all__ = ["fly_loop", "batch_control"]


@kernel
def record(j, runs, qpos, qvel, rec_q, rec_v, rec_wr, rec_cmd, rec_omega, rec_sat):
    """Row j of a single flight's record: MuJoCo's pose and velocity, and run 0's sample."""
    for a in range(7):
        rec_q[j, a] = qpos[a]
    for a in range(6):
        rec_v[j, a] = qvel[a]
    for a in range(rec_wr.shape[1]):
        rec_wr[j, a] = runs.wr[0, a]
        rec_cmd[j, a] = runs.omega_cmd[0, a]
        rec_omega[j, a] = runs.omega[0, a]
    rec_sat[j] = runs.saturated[0]


@kernel
def fly_loop(m, d, split, n_steps, tab, pl, runs, qpos, qvel, ctrl, xfrc, ctrlrange, act, sensordata,
             contact_sensors, rec_q, rec_v, rec_wr, rec_cmd, rec_omega, rec_sat):  # fmt: skip
    """Fly run 0 for n_steps physics steps; record every control sample.

    m, d : addresses of the MjModel and MjData; qpos ... sensordata: numpy
    views of their arrays (xfrc: the body's row of xfrc_applied). Returns
    (samples recorded, end reason, steps taken); a flight that ends early
    records one last sample at its end.
    """
    mj_forward(m, d)
    j = 0
    for k in range(n_steps + 1):
        if control_step(0, k, tab, pl, runs, qpos, qvel, ctrlrange, act):
            record(j, runs, qpos, qvel, rec_q, rec_v, rec_wr, rec_cmd, rec_omega, rec_sat)
            j += 1
        if k == n_steps:
            break
        plant_step(0, pl, runs, qvel, ctrl, xfrc, act)
        if split:
            mj_step2(m, d)
            mj_step1(m, d)
        else:
            mj_step(m, d)
        reason = end_reason(qpos, sensordata, contact_sensors)
        if reason != 0:  # one last sample, at the end
            record(j, runs, qpos, qvel, rec_q, rec_v, rec_wr, rec_cmd, rec_omega, rec_sat)
            return j + 1, reason, k + 1
    return j, 0, n_steps


@kernel
def batch_control(k, n_steps, tab, pl, runs, qpos, qvel, ctrl, xfrc, ctrlrange, act, sensordata,
                  contact_sensors, done, reason, count_from, acc):  # fmt: skip
    """Step k of every live run of a Batch, before ``Batch.step``.

    First the end of the previous step (ground contact, attitude lost: the
    run is done and its final state counted), then the control step, the
    metrics of the sample (from step ``count_from[i]`` on) and the plant
    terms. Arrays are the Batch's bound fields (rows are runs). Returns how
    many runs ended at this step.
    """
    ended = 0
    for i in range(runs.x.shape[0]):
        if done[i]:
            continue
        if k > 0:
            r = end_reason(qpos[i], sensordata[i], contact_sensors)
            if r != 0:
                done[i] = True
                reason[i] = r
                ended += 1
                if k >= count_from[i]:
                    rotation(qpos[i], runs.R[i])
                    paper_state(qpos[i], qvel[i], runs.R[i], runs.x[i])
                    accumulate(acc[i], runs.x[i], runs.R[i, 2, 2], runs.omega[i], runs.saturated[i], tab.setpoint)
                continue
        if control_step(i, k, tab, pl, runs, qpos[i], qvel[i], ctrlrange[i], act) and k >= count_from[i]:
            accumulate(acc[i], runs.x[i], runs.R[i, 2, 2], runs.omega[i], runs.saturated[i], tab.setpoint)
        if k == n_steps:
            done[i] = True
            continue
        plant_step(i, pl, runs, qvel[i], ctrl[i], xfrc[i], act)
    return ended
