"""The simulation loop around the control step, for one flight and for each run of a campaign.

:func:`run_span` flies run i for a span of steps inside compiled code,
calling libmujoco's ``mj_step`` (or ``mj_step2``/``mj_step1``, so that the
kinematics and sensors read at the next control step describe the new
state), and folds every control sample from the reference time on into the
run's metrics (:func:`~hexfail_mj.core.reduce.accumulate`). :func:`fly_loop`
and :func:`fly_span` are a single flight's whole loop and pieces of it; a
campaign runs :func:`~hexfail_mj.core.batch_span.batch_span` on every run of
MuJoCo's batch, which is :func:`run_span` on the run's own ``mjData``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types

from .controllers import command_at
from .jit import kernel
from .landing import setpoint_now
from .libmujoco import forward as _forward
from .libmujoco import mj_step, mj_step1, mj_step2
from .paper_controller import add_residual, clipped_speeds
from .reduce import accumulate
from .sensors import imu_sample
from .state import paper_state, rotation
from .step import apply_events, control_step, detect_if, end_reason, plant_step, sense_if
from .touchdown import landing_end

__all__ = ["Measure", "Record", "fly_loop", "fly_span", "run_span", "span_start", "control_start", "NEEDS_PLAN"]

#: fly_span's reason when it stops for Python to plan a configuration (see control_step).
NEEDS_PLAN = -1


class Measure(NamedTuple):
    """What each run measures (rows are runs).

    count_from (N,): the step from which control samples count (the kill);
    tail_start_s, growth_ref_s (N,): see :func:`~hexfail_mj.core.reduce.reduction_windows`;
    acc (N, ACC_SIZE): the accumulators; setpoint (4,): the hover (NED, heading); the samples are
    measured from each run's current setpoint (``Runs.sp``: the hover, or a landing's descent).
    """

    count_from: np.ndarray
    tail_start_s: np.ndarray
    growth_ref_s: np.ndarray
    acc: np.ndarray
    setpoint: np.ndarray


class Record(NamedTuple):
    """A single flight's record, one row every ``every`` physics steps (a multiple of the control decimation).

    q (S, 7), v (S, 6): MuJoCo's free-joint pose and velocity; cmd, omega (S, n):
    commanded and produced rotor speeds; sat (S,): the command was clipped.
    """

    every: int
    q: np.ndarray
    v: np.ndarray
    cmd: np.ndarray
    omega: np.ndarray
    sat: np.ndarray


@kernel(inline=True)
def measure(i, k, dt, runs, me, cos_tilt):
    """Fold run i's sample at step k into its metrics, from its reference step on."""
    if k >= me.count_from[i]:
        accumulate(me.acc[i], k * dt, runs.x[i], cos_tilt, runs.omega[i], runs.saturated[i], runs.sp[i],
                   me.tail_start_s[i], me.growth_ref_s[i])  # fmt: skip


@kernel
def record(j, omega_cmd, omega, saturated, qpos, qvel, rec):
    """Row j of a flight's record, if it has that row: MuJoCo's pose and velocity, and a run's sample
    (its ``Runs.omega_cmd[i]``, ``omega[i]``, ``saturated[i]``)."""
    if j >= rec.q.shape[0]:  # a campaign's runs keep no record
        return
    for a in range(7):
        rec.q[j, a] = qpos[a]
    for a in range(6):
        rec.v[j, a] = qvel[a]
    for a in range(rec.cmd.shape[1]):
        rec.cmd[j, a] = omega_cmd[a]
        rec.omega[j, a] = omega[a]
    rec.sat[j] = saturated


def fly_loop(m, d, split, n_steps, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, ctrlrange, act, sensordata,
             contact_sensors):  # fmt: skip
    """Fly run 0 for n_steps physics steps, measuring every control sample, recording every ``rec.every`` steps.

    m, d : addresses of the MjModel and MjData; qpos ... sensordata: numpy
    views of their arrays (xfrc: the free joint's qfrc_applied). Returns (rows
    recorded, end reason, steps taken); a flight that ends early records and
    measures one last sample at its end. A run that needs a new plan returns
    (rows, NEEDS_PLAN, k): plan it, then continue with :func:`fly_span` from k.

    A Python function: MuJoCo's ``mj_forward``, then :func:`run_span` of run 0, so that one
    compiled entry point serves every flight (this, :func:`fly_span`) and a campaign's runs.
    """
    _forward(m, d)
    return run_span(0, m, d, split, 0, n_steps + 1, n_steps, 0, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc,
                    ctrlrange, act, sensordata, contact_sensors)  # fmt: skip


def fly_span(m, d, split, k0, k1, n_steps, j, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, ctrlrange, act,
             sensordata, contact_sensors):  # fmt: skip
    """Steps k0 .. k1 - 1 of :func:`fly_loop`'s flight, j rows recorded so far (:func:`run_span` of run 0,
    from Python).

    A flight flown in spans (one control period at a time, its command set
    from Python between them: a user's controller, the Gymnasium environment)
    is the same flight as one call. Returns (rows recorded, end reason, steps taken).
    """
    return run_span(0, m, d, split, k0, k1, n_steps, j, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, ctrlrange,
                    act, sensordata, contact_sensors)  # fmt: skip


def _field(ty, name: str):
    """The numba type of field ``name`` of NamedTuple type ``ty``."""
    return ty.types[ty.fields.index(name)]


def _row(ty):
    """The numba type of ``a[i]`` for an array ``a`` of type ``ty``."""
    return ty.copy(ndim=ty.ndim - 1, layout="C" if ty.layout == "C" else "A")


def _compiled_beside(args) -> list:
    """Kernels that :func:`run_span` calls, each with the argument types it calls it with, for run_span's
    argument types ``args``: what a second process compiles, in this order, while this one types the
    control step (:mod:`.beside`; ``tests/test_compile.py`` checks them against run_span's own calls)."""
    i, _, _, _, _, _, _, j, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, _, act, sensordata, contact = args
    k, f64, dt = types.int64, types.float64, _field(pl, "dt")
    x, sp, wr, omega, omega_cmd, ctl = (_row(_field(runs, f)) for f in ("x", "sp", "wr", "omega", "omega_cmd", "ctl"))
    config, saturated, cos_tilt = (_field(runs, f).dtype for f in ("config", "saturated", "R"))
    setpoint, residual, omega_r_max = (_field(tab, f) for f in ("setpoint", "residual", "omega_r_max"))
    land_step, td_step, td = (_field(runs, f) for f in ("land_step", "td_step", "td"))
    return [  # the control step's command first (this process reaches it some 2 s in), then from the loop's end
        (command_at, (_field(pl, "features"), tab, config, x, sp, f64, f64, wr, omega, ctl)),
        (add_residual, (wr, residual, omega_r_max)),
        (clipped_speeds, (wr, omega_r_max, omega_cmd)),
        (landing_end, (i, k, k, dt, setpoint, land_step, td_step, td, qpos, qvel)),
        (end_reason, (qpos, sensordata, contact)),
        (plant_step, (i, pl, runs, qvel, ctrl, xfrc, act)),
        (record, (j, omega_cmd, omega, saturated, qpos, qvel, rec)),
        (measure, (i, k, dt, runs, me, cos_tilt)),
    ]


@kernel(python=True, beside=_compiled_beside)
def run_span(i, m, d, split, k0, k1, n_steps, j, tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, ctrlrange, act,
             sensordata, contact_sensors):  # fmt: skip
    """Steps k0 .. k1 - 1 of run i, whose MuJoCo data is ``d`` (qpos ... sensordata: views of its arrays).

    Each step: the control step (events, controller; a run that needs a plan
    returns (j, NEEDS_PLAN, k) before it), the sample's metrics and record row,
    the plant terms, MuJoCo's step (``split``: ``mj_step2`` then ``mj_step1``,
    so that the sensors read at the next step describe the new state; ``d``
    must then hold the position and velocity stages of the current state), and
    the end of the flight (ground contact, attitude lost: one last sample
    there). Returns (rows recorded, end reason, steps taken); a run that flew
    its last step n_steps returns (j, 0, n_steps).
    """
    dt = pl.dt
    for k in range(k0, k1):
        is_control = control_step(i, k, tab, pl, runs, qpos, qvel, ctrlrange, act)
        if runs.plan_req[i]:
            return j, NEEDS_PLAN, k
        if is_control:
            measure(i, k, dt, runs, me, runs.R[i, 2, 2])
            if k % rec.every == 0:
                record(j, runs.omega_cmd[i], runs.omega[i], runs.saturated[i], qpos, qvel, rec)
                j += 1
        if k == n_steps:
            return j, 0, n_steps
        plant_step(i, pl, runs, qvel, ctrl, xfrc, act)
        if split:
            mj_step2(m, d)
            mj_step1(m, d)
        else:
            mj_step(m, d)
        reason = landing_end(i, k + 1, end_reason(qpos, sensordata, contact_sensors), dt, tab.setpoint,
                             runs.land_step, runs.td_step, runs.td, qpos, qvel)  # fmt: skip
        if reason != 0:  # one last sample, at the end
            rotation(qpos, runs.R[i])
            paper_state(qpos, qvel, runs.R[i], runs.x[i])
            measure(i, k + 1, dt, runs, me, runs.R[i, 2, 2])
            record(j, runs.omega_cmd[i], runs.omega[i], runs.saturated[i], qpos, qvel, rec)
            return j + 1, reason, k + 1
    return j, 0, k1


@kernel
def control_start(i, k, pl, runs, qpos, qvel, ctrlrange, act, hover):
    """The front half of run i's :func:`~.step.control_step` at control step k, for a command computed
    outside the compiled loop (kind EXTERNAL): what that command reads.

    Applies the events due at k; computes the paper state into ``runs.x[i]`` and the setpoint into
    ``runs.sp[i]`` (the hover ``hover``, or a landing's descent); samples the IMU into ``runs.imu[i]``
    (noisy, and the estimate into ``runs.xhat[i]``, with the sensor model on; the true rates and
    specific force otherwise) and runs the residual detector when it is on, once per step: the control
    step that follows at k takes neither sample again. Returns the configuration the controller is in,
    or :data:`NEEDS_PLAN` when run i waits for a plan (an oracle's detection event, the residual
    detector's finding): handle it, clear ``runs.plan_req[i]`` and call this again at the same k.
    qpos, qvel, ctrlrange: run i's MuJoCo arrays.
    """
    apply_events(i, k, pl.spin, runs, ctrlrange, act)
    if runs.plan_req[i]:
        return NEEDS_PLAN
    R, x, det = runs.R[i], runs.x[i], runs.det
    rotation(qpos, R)
    paper_state(qpos, qvel, R, x)
    setpoint_now(k, pl.dt, hover, runs.sp[i], runs.land_step[i], runs.descent[i])
    if det.k_last[i] != k:  # this step's sample is not taken yet
        if pl.sensors.on:
            sense_if(pl.features, i, k, pl.sensors, pl.every, pl.period, runs, qvel, R, x)
        else:
            imu_sample(i, k, pl.sensors, pl.period, runs, qvel, R)  # the true rates and specific force
        if det.on[i] and detect_if(pl.features, i, k, det, runs.imu[i], runs.omega_cmd[i], pl.period):
            runs.plan_req[i] = 1
        det.k_last[i] = k  # control_step at k: no second sample, no second detector update
        if runs.plan_req[i]:
            return NEEDS_PLAN
    return runs.config[i]


@kernel(python=True)
def span_start(k, pl, runs, qpos, qvel, ctrlrange, act, hover):
    """:func:`control_start` of run 0 (a single flight flown from Python, :class:`hexfail_mj.sim.external.Spans`)."""
    return control_start(0, k, pl, runs, qpos, qvel, ctrlrange, act, hover)
