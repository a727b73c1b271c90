r"""One control step of one run: failure events, the paper's controller, the plant terms.

This is what every simulation does per physics step (the single flight, each
run of a campaign Batch), split in two around the moment a sample is taken:

1. :func:`control_step`: apply the failure events due now (a motor dies,
   keeps a fraction of its thrust, or sticks at its speed; the controller
   switches configuration, or learns of failures and waits for a plan); the
   body rotation; on control steps (every ``Plant.every`` physics steps,
   zero-order hold in between) the paper state, the run's setpoint (the
   hover, or a landing's descent: :mod:`~hexfail_mj.core.landing`), the sensors and estimator
   when they are on (:mod:`.sensors`; else the true state), the residual
   failure detector when it is on (:mod:`.detector`), the controller's
   :math:`\Omega_r` (:func:`~.controllers.command_at`: the paper's, PX4's or
   one set from Python) and, for
   instantaneous motors, the produced speeds and :math:`\dot\Omega_R` (Eq 16,
   a speed step spread over one control period);
2. :func:`plant_step`: the motors (lag), the actuator thrusts
   ``ctrl = eta b Omega^2`` (times the ground effect when on; with lagged
   motors the step's exact mean of Omega^2), the gusts when
   turbulent (:mod:`.wind`) and the body wrench of :func:`~.plant.body_wrench`
   on the air-relative velocity.

A run's variables are rows of :class:`Runs`; failure events are data (rows of
``ev_*``, sorted by step), not branches in the loop.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .controllers import command_at
from .detector import Detector, detect, new_detector
from .features import when
from .indi import state_size
from .jit import kernel
from .landing import TD_SIZE, setpoint_now
from .paper_controller import add_residual, clipped_speeds
from .plant import body_wrench, ground_effect, motors, spin_sum
from .rng import STREAMS
from .sensors import imu_sample, sense
from .state import paper_state, rotation
from .wind import DRYDEN_SIZE, gust_step

__all__ = [
    "KILL", "SWITCH", "DEGRADE", "STUCK", "DETECT", "NEVER", "GROUND_CONTACT", "ATTITUDE_LOST", "Runs", "new_runs",
    "control_step",
]  # fmt: skip

#: Event kinds: a motor stops producing thrust and torque; the controller switches configuration;
#: a motor keeps the fraction ev_eta of its thrust and torque; a motor holds its speed and ignores
#: commands; the controller learns of failures (an oracle: the loop stops for Python to plan).
KILL, SWITCH, DEGRADE, STUCK, DETECT = 0, 1, 2, 3, 4
#: The step of an event that never happens.
NEVER = np.iinfo(np.int64).max
#: End reasons (0: the flight goes on).
GROUND_CONTACT, ATTITUDE_LOST = 1, 2


class Runs(NamedTuple):
    """The state of N runs beside MuJoCo's (rows are runs, n rotors, E events).

    alive (N, n): 1 for a working motor, 0 for a dead one.
    config (N,): the controller configuration in use (row of PaperTables).
    omega, omega_cmd (N, n): produced and commanded rotor speeds [rad/s].
    wr (N, n): the controller's unclipped Omega_r.
    wR_prev, wR_dot (N,): Omega_R at the last control step, and dOmega_R/dt.
    x (N, 12): the paper state at the last control step.
    R (N, 3, 3): MuJoCo body rotation at the current step.
    saturated (N,): the last command was clipped.
    dist (N, 3): constant body torque, FRD [N m].
    ev_step, ev_kind, ev_motor, ev_value (N, E): events (step, kind,
    0-based motor, configuration switched to), sorted by step, NEVER-padded;
    ev_eta (N, E): a DEGRADE event's effectiveness.
    ev_next (N,): the first event not yet applied.

    Landing, wind and sensors (:mod:`~hexfail_mj.core.landing`, :mod:`.wind`, :mod:`.sensors`):
    sp (N, 4): the setpoint at the last control step; land_step (N,): the step
    the descent starts (NEVER: no landing); descent (N,): its rate [m/s];
    td_step (N,), td (N, TD_SIZE): the touchdown's step and state;
    wind, air (N, 3): mean wind and air velocity (MuJoCo world) [m/s];
    dryden (N, DRYDEN_SIZE), gust_x (N, 6): the gust filters and their states;
    rng (N, STREAMS) uint64: the random streams; imu (N, 6): the last gyro and
    accelerometer samples (FRD); v_prev (N, 3): the world velocity at the last
    sample; xhat (N, 12), vhat (N, 3): the estimate (paper state, NED velocity);
    scratch (N, 3); height (N,): centre of mass height [m]; w_prev (N, 6): the body rates (FLU,
    ``qvel[3:6]``) one and two physics steps ago, NaN before (:func:`~.plant.body_wrench`).

    Failures (:mod:`hexfail_mj.analysis.failures`): eff (N, n): effectiveness of
    each motor's thrust and torque (1 healthy); hold (N, n): a stuck motor's speed
    [rad/s], -1 for a motor that follows its command; motor_in (N, n): what each
    motor is driven to (the command, or the stuck speed); plan_req (N,): 1 when the
    run waits for Python to plan a configuration (the loop returns and resumes at
    the same step; see :func:`control_step`); det: the residual detector's state
    (:class:`~hexfail_mj.core.detector.Detector`; it reads ``imu``).

    ctl (N, S): the controller's own state per run (INDI's filters and actuator model,
    :func:`~hexfail_mj.core.indi.state_size`; zero at the start, unread by the others).
    """

    alive: np.ndarray
    config: np.ndarray
    omega: np.ndarray
    omega_cmd: np.ndarray
    wr: np.ndarray
    wR_prev: np.ndarray
    wR_dot: np.ndarray
    x: np.ndarray
    R: np.ndarray
    saturated: np.ndarray
    dist: np.ndarray
    ev_step: np.ndarray
    ev_kind: np.ndarray
    ev_motor: np.ndarray
    ev_value: np.ndarray
    ev_next: np.ndarray
    sp: np.ndarray
    land_step: np.ndarray
    descent: np.ndarray
    td_step: np.ndarray
    td: np.ndarray
    wind: np.ndarray
    air: np.ndarray
    dryden: np.ndarray
    gust_x: np.ndarray
    rng: np.ndarray
    imu: np.ndarray
    v_prev: np.ndarray
    xhat: np.ndarray
    vhat: np.ndarray
    scratch: np.ndarray
    height: np.ndarray
    w_prev: np.ndarray
    ev_eta: np.ndarray
    eff: np.ndarray
    hold: np.ndarray
    motor_in: np.ndarray
    plan_req: np.ndarray
    det: Detector
    ctl: np.ndarray


def new_runs(events, omega0, spin, dist_frd, detector=None) -> Runs:
    """Runs starting at rotor speeds ``omega0`` (n,), with per-run event lists.

    events : list (N) of lists of (step, kind, motor, value[, eta]); dist_frd : (N, 3);
    detector : a :class:`~hexfail_mj.core.detector.Detector` (default: off for every run).
    """
    N, n = len(events), len(omega0)
    E = max(1, max((len(e) for e in events), default=1))
    ev = np.zeros((4, N, E), dtype=np.int64)
    ev[0] = NEVER
    eta = np.zeros((N, E))
    for i, evs in enumerate(events):
        for j, e in enumerate(sorted(evs, key=lambda e: (e[0], e[1]))):
            ev[:, i, j] = e[:4]
            eta[i, j] = e[4] if len(e) > 4 else 0.0
    omega = np.repeat(np.asarray(omega0, dtype=float)[None, :], N, axis=0)
    return Runs(
        alive=np.ones((N, n)),
        config=np.zeros(N, dtype=np.int64),
        omega=omega,
        omega_cmd=omega.copy(),
        wr=np.zeros((N, n)),
        wR_prev=np.full(N, float(np.asarray(spin) @ np.asarray(omega0, dtype=float))),
        wR_dot=np.zeros(N),
        x=np.zeros((N, 12)),
        R=np.zeros((N, 3, 3)),
        saturated=np.zeros(N, dtype=np.bool_),
        dist=np.ascontiguousarray(np.asarray(dist_frd, dtype=float).reshape(N, 3)),
        ev_step=ev[0].copy(),
        ev_kind=ev[1].copy(),
        ev_motor=ev[2].copy(),
        ev_value=ev[3].copy(),
        ev_next=np.zeros(N, dtype=np.int64),
        sp=np.zeros((N, 4)),
        land_step=np.full(N, NEVER, dtype=np.int64),
        descent=np.zeros(N),
        td_step=np.full(N, NEVER, dtype=np.int64),
        td=np.full((N, TD_SIZE), np.nan),
        wind=np.zeros((N, 3)),
        air=np.zeros((N, 3)),
        dryden=np.zeros((N, DRYDEN_SIZE)),
        gust_x=np.zeros((N, 6)),
        rng=np.zeros((N, STREAMS), dtype=np.uint64),
        imu=np.zeros((N, 6)),
        v_prev=np.zeros((N, 3)),
        xhat=np.zeros((N, 12)),
        vhat=np.zeros((N, 3)),
        scratch=np.zeros((N, 3)),
        height=np.zeros(N),
        w_prev=np.full((N, 6), np.nan),
        ev_eta=eta,
        eff=np.ones((N, n)),
        hold=np.full((N, n), -1.0),
        motor_in=omega.copy(),
        plan_req=np.zeros(N, dtype=np.int64),
        det=detector if detector is not None else new_detector(N, n),
        ctl=np.zeros((N, state_size(n))),
    )


#: The residual detector, its IMU sample, the sensor model and the turbulence, where the loop is compiled with them
#: (:mod:`.features`).
detect_if = when("residual", detect, False)
imu_sample_if = when("residual", imu_sample)
sense_if = when("sensors", sense)
gust_step_if = when("turbulence", gust_step)


@kernel
def apply_events(i, k, spin, runs, ctrlrange, act):
    """Apply run i's events due at step k (ctrlrange: the run's actuator ranges, (nu, 2))."""
    alive, omega, ev_next, ev_step = runs.alive, runs.omega, runs.ev_next, runs.ev_step
    E = ev_step.shape[1]
    while ev_next[i] < E and ev_step[i, ev_next[i]] <= k:
        e = ev_next[i]
        kind, m = runs.ev_kind[i, e], runs.ev_motor[i, e]
        if kind == KILL:
            alive[i, m] = 0.0
            omega[i, m] = 0.0
            ctrlrange[act[m], 0] = 0.0  # MuJoCo's actuator produces nothing whatever is commanded
            ctrlrange[act[m], 1] = 0.0
            runs.wR_prev[i] = spin_sum(spin, omega[i])  # a dead rotor's spin-down does not yaw the body
        elif kind == SWITCH:
            runs.config[i] = runs.ev_value[i, e]
        elif kind == DEGRADE:
            runs.eff[i, m] = runs.ev_eta[i, e]  # thrust and reaction torque both scale (actuator gear)
        elif kind == STUCK:
            runs.hold[i, m] = omega[i, m]  # the speed it has now, whatever is commanded later
            runs.motor_in[i, m] = omega[i, m]
        elif kind == DETECT:
            runs.plan_req[i] = 1
        ev_next[i] = e + 1


@kernel(inline=True)
def control_step(i, k, tab, pl, runs, qpos, qvel, ctrlrange, act):
    """Events, rotation and (on control steps) the controller for run i at step k.

    Returns True on a control step: then ``runs.x[i]``, ``runs.wr[i]``,
    ``runs.omega_cmd[i]`` and ``runs.saturated[i]`` are this step's sample.
    Returns False at once, before any command, when the run needs a new plan
    (``runs.plan_req[i]``: an oracle's detection, or the residual detector's):
    the loop then hands over to Python, which fills a configuration row,
    clears the request and calls this again at the same step (whose sensor
    sample is then not taken twice).
    """
    apply_events(i, k, pl.spin, runs, ctrlrange, act)
    R, x, wr, omega_cmd = runs.R[i], runs.x[i], runs.wr[i], runs.omega_cmd[i]
    if runs.plan_req[i]:
        return False
    rotation(qpos, R)
    runs.height[i] = qpos[2]
    if pl.every != 1 and k % pl.every != 0:
        return False
    paper_state(qpos, qvel, R, x)
    setpoint_now(k, pl.dt, tab.setpoint, runs.sp[i], runs.land_step[i], runs.descent[i])  # hover, or descent
    fresh = runs.det.k_last[i] != k  # a step resumed after a plan has its sample already
    if pl.sensors.on:  # the controller reads the estimate from noisy sensors
        if fresh:
            sense_if(pl.features, i, k, pl.sensors, pl.every, pl.period, runs, qvel, R, x)
        xc = runs.xhat[i]
        cos_psi, sin_psi = math.cos(xc[5]), math.sin(xc[5])
    else:
        xc = x
        # cos and sin of psi = atan2(-R_10, R_00) from R itself, cheaper than two more transcendentals
        # (h = cos(theta); at theta = +-90 deg, where psi is arbitrary, from psi)
        h = math.sqrt(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0])
        cos_psi, sin_psi = (R[0, 0] / h, -R[1, 0] / h) if h > 0.0 else (math.cos(x[5]), math.sin(x[5]))
        if fresh and runs.det.on[i]:
            imu_sample_if(pl.features, i, k, pl.sensors, pl.period, runs, qvel, R)  # true rates, specific force
    if runs.det.on[i] and detect_if(pl.features, i, k, runs.det, runs.imu[i], omega_cmd, pl.period):
        runs.plan_req[i] = 1
        return False
    runs.saturated[i] = command_at(pl.features, tab, runs.config[i], xc, runs.sp[i], cos_psi, sin_psi, wr,
                                   runs.omega[i], runs.ctl[i])  # fmt: skip
    if tab.residual.shape[0] and add_residual(wr, tab.residual, tab.omega_r_max):  # a Gym agent's correction
        runs.saturated[i] = True
    clipped_speeds(wr, tab.omega_r_max, omega_cmd)
    hold, motor_in = runs.hold[i], runs.motor_in[i]
    for j in range(hold.shape[0]):  # a stuck motor ignores its command
        motor_in[j] = omega_cmd[j] if hold[j] < 0.0 else hold[j]
    if pl.tau_s == 0.0:  # rotors follow at once; Eq 16's torque spread over the period
        om, alive = runs.omega[i], runs.alive[i]
        for j in range(om.shape[0]):
            om[j] = motor_in[j] * alive[j]
        wR = spin_sum(pl.spin, om)
        # no jump before the first command: the EOM simulation starts from rest too
        runs.wR_dot[i] = (wR - runs.wR_prev[i]) / pl.period if k > 0 else 0.0
        runs.wR_prev[i] = wR
    return True


@kernel(inline=True)
def plant_step(i, pl, runs, qvel, ctrl, xfrc, act):
    """Motors, actuator thrusts and body wrench of run i for the physics step to come."""
    om = runs.omega[i]
    ge, eff = ground_effect(pl, runs.height[i]), runs.eff[i]
    if pl.tau_s > 0.0:  # lagged motors: thrusts, Omega_R and its rate as their exact means over the step
        runs.wR_dot[i], wR = motors(pl, runs.motor_in[i], runs.alive[i], om, ge, eff, ctrl, act)
    else:  # instantaneous motors: the speeds the control step set
        for j in range(om.shape[0]):
            ctrl[act[j]] = pl.b[j] * ge * om[j] * om[j] * eff[j]
        wR = spin_sum(pl.spin, om)
    if pl.turbulent:
        gust_step_if(pl.features, i, runs)
    w_prev = runs.w_prev[i]
    body_wrench(pl, runs.R[i], qvel, runs.air[i], wR, runs.wR_dot[i], w_prev, runs.dist[i], xfrc)
    for a in range(3):
        w_prev[3 + a] = w_prev[a]
        w_prev[a] = qvel[3 + a]


@kernel(inline=True)
def end_reason(qpos, sensordata, contact_sensors):
    """After a physics step: GROUND_CONTACT (a leg's distance sensor to the floor is negative),
    ATTITUDE_LOST (body z below the horizon: R_33 < 0), or 0."""
    reason = 0
    for s in contact_sensors:
        if sensordata[s] < 0.0:
            reason = GROUND_CONTACT
    qx, qy = qpos[4], qpos[5]
    if 1.0 - 2.0 * (qx * qx + qy * qy) < 0.0:
        reason = ATTITUDE_LOST
    return reason
