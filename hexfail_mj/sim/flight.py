"""A MuJoCo flight with motors killed mid-air, flown by the paper's controller.

:func:`fly` runs one flight and returns a :class:`FlightRecord`; it never
renders (see :mod:`hexfail_mj.viz.video`) and computes no verdict (see
:mod:`hexfail_mj.results.metrics`).

Physics per step (timestep 1 ms, MuJoCo's Euler by default, RK4 on request):

* rotor thrusts are the actuators' ctrl, clamped by MuJoCo to the
  actuator's ctrlrange; a killed motor gets ctrlrange [0, 0], so it produces
  nothing whatever is commanded;
* rotor drag K_T, air resistance K_D (Eq 8-9), gyroscopic torque (Eq 15) and
  yaw counter torque (Eq 16) go in through ``xfrc_applied``, with rotor speeds
  from the thrust actually produced. The yaw counter torque is that of the
  living motors: a dead motor exerts no torque on the body, so its rotor's
  spin-down does not yaw the vehicle.

The controller runs every ``1/control_rate_hz`` seconds (zero-order hold).
At the kill, the plant loses the motors; ``detect_delay_s`` later the
controller switches to the failure's trim and allocation (Section 4).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import itertools
import math

import mujoco
import numpy as np

from ..analysis.controller import make_controller, straight_line_command
from ..analysis.layout import PNPNPN, RotorLayout
from ..analysis.lqr import design_lqr
from ..analysis.params import HexParams
from .frames import mujoco_state, paper_states
from .model import load_model, rotor_ids

__all__ = ["FlightConfig", "FlightRecord", "fly", "FlightConfigError", "END_REASONS", "INTEGRATORS"]

END_REASONS = ("duration", "ground_contact", "attitude_lost")

#: MuJoCo integrators by name: Euler (MuJoCo's default, semi-implicit) is the
#: default here; RK4 reproduces the paper's EOM to 1e-7 m (tests/test_flight.py).
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}


class FlightConfigError(ValueError):
    """A flight configuration that cannot be flown (bad times, rates, rotors)."""


@dataclasses.dataclass(frozen=True)
class FlightConfig:
    """What to fly.

    Attributes
    ----------
    failed : tuple of int
        0-based rotors to kill.
    at_s : float
        Kill time [s] after the start of a healthy hover.
    duration_s : float
        Flight length [s].
    detect_delay_s : float
        Time from the kill to the controller's switch [s]; 0 as in the paper.
    control_rate_hz : float
        Controller rate; must divide the physics rate (1/timestep).
    altitude_m : float
        Hover altitude above the floor [m] (the setpoint).
    x0 : tuple of 12 floats
        Initial offset from hover in the paper's state; by default the offset of
        Section 5.1, from which the healthy controller has not fully converged at
        the kill (a kill from an exact hover would leave Cases 4 and 6 balanced on
        their unstable trim forever, which no real flight does).
    params, layout, yaw_policy, position_frame :
        See :class:`HexParams`, :class:`RotorLayout`,
        :func:`hexfail_mj.analysis.allocation.allocate`, :class:`Controller`.
    timestep_s : float
        Physics timestep [s].
    integrator : {"euler", "rk4"}
        MuJoCo integrator (see :data:`INTEGRATORS`).
    disturbance_torque_nm : tuple of 3 floats
        A constant torque in the paper's body frame (FRD) [N m], e.g. a
        centre of mass off the rotor plane's centre (1e-3 N m is 0.04 mm).
        Not in the paper; 0 by default, drawn per run by campaigns.
    """

    failed: tuple[int, ...] = ()
    at_s: float = 2.0
    duration_s: float = 10.0
    detect_delay_s: float = 0.0
    control_rate_hz: float = 1000.0
    altitude_m: float = 2.0
    x0: tuple[float, ...] = (0.0, 0.0, 0.1, 0.05, -0.05, 0.1, 0.01, -0.01, 0.1, 0.0, 0.0, 0.0)
    params: HexParams = dataclasses.field(default_factory=HexParams)
    layout: RotorLayout = PNPNPN
    yaw_policy: str = "release"
    position_frame: str = "heading"
    timestep_s: float = 0.001
    integrator: str = "euler"
    disturbance_torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self) -> None:
        """Raise :class:`FlightConfigError` with a one-line reason."""
        n = self.layout.n_rotors
        for name in ("at_s", "duration_s", "detect_delay_s", "altitude_m", "control_rate_hz", "timestep_s"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise FlightConfigError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.duration_s <= 0:
            raise FlightConfigError("duration must be > 0")
        if self.timestep_s <= 0 or self.control_rate_hz <= 0:
            raise FlightConfigError("timestep and control rate must be > 0")
        if self.failed and self.at_s > self.duration_s:
            raise FlightConfigError(f"kill time {self.at_s} s is beyond the duration {self.duration_s} s")
        if self.altitude_m <= 0.2:
            raise FlightConfigError("altitude must be above 0.2 m")
        ratio = 1.0 / (self.control_rate_hz * self.timestep_s)
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise FlightConfigError(
                f"control rate {self.control_rate_hz:g} Hz must divide the physics rate {1 / self.timestep_s:g} Hz"
            )
        if len(set(self.failed)) != len(self.failed) or any(not 0 <= i < n for i in self.failed):
            raise FlightConfigError(f"failed rotors must be distinct indices 0..{n - 1}")
        if self.integrator not in INTEGRATORS:
            raise FlightConfigError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")
        if len(self.disturbance_torque_nm) != 3 or not all(math.isfinite(v) for v in self.disturbance_torque_nm):
            raise FlightConfigError("disturbance_torque_nm must be 3 finite numbers")
        if len(self.x0) != 12:
            raise FlightConfigError("x0 must have 12 entries")


@dataclasses.dataclass(frozen=True)
class FlightRecord:
    """Everything a flight produced, sampled at every control step.

    Attributes
    ----------
    config : FlightConfig
    t_s : ndarray (N,)
    x : ndarray (N, 12)
        Paper state (NED position, Euler angles, body velocities and rates).
    qpos : ndarray (N, 7)
        MuJoCo free-joint pose, for rendering.
    omega_cmd, omega : ndarray (N, n)
        Commanded and produced rotor speeds [rad/s].
    saturated : ndarray (N,) of bool
        A spinning rotor's command was clipped at 0 or omega_max.
    events : tuple of (t_s, name, detail)
    end_reason : str
        One of :data:`END_REASONS`.
    setpoint : ndarray (4,)
        Hover position (NED) and heading.
    active_rotors_after : ndarray (n,) of bool
        Rotors the failure controller's trim spins.
    """

    config: FlightConfig
    t_s: np.ndarray
    x: np.ndarray
    qpos: np.ndarray
    omega_cmd: np.ndarray
    omega: np.ndarray
    saturated: np.ndarray
    events: tuple
    end_reason: str
    setpoint: np.ndarray
    active_rotors_after: np.ndarray

    @property
    def kill_s(self) -> float:
        return self.config.at_s

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series as a dict of arrays (for .npz / .csv logs)."""
        return {
            "t_s": self.t_s,
            "x": self.x,
            "qpos": self.qpos,
            "omega_cmd": self.omega_cmd,
            "omega": self.omega,
            "saturated": self.saturated,
        }


@contextlib.contextmanager
def _gc_paused():
    """Pause Python's cyclic garbage collector (reference counting goes on)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _stack(rows: list, width: int) -> np.ndarray:
    """Rows of floats (lists or tuples) as an (N, width) array, without numpy's nested-list discovery."""
    return np.fromiter(itertools.chain.from_iterable(rows), float, count=len(rows) * width).reshape(-1, width)


def hover_setpoint(cfg: FlightConfig) -> np.ndarray:
    """The hover the flight holds: (x, y, z) NED [m] and heading psi [rad]."""
    return np.array([0.0, 0.0, -cfg.altitude_m, 0.0])


def _controllers(cfg: FlightConfig, K: np.ndarray):
    """The flight's controller set-up: healthy and failure controllers and their straight-line laws.

    Returns ``(healthy, failure, healthy_law, failure_law)``; without a
    failure, the failure entries are the healthy ones.
    """
    p, layout, setpoint = cfg.params, cfg.layout, hover_setpoint(cfg)
    healthy = make_controller((), p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame)
    healthy_law = straight_line_command(healthy, p.b)
    if not cfg.failed:
        return healthy, healthy, healthy_law, healthy_law
    failed = make_controller(cfg.failed, p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame, best_effort=True)
    return healthy, failed, healthy_law, straight_line_command(failed, p.b)


def fly(cfg: FlightConfig, K: np.ndarray | None = None, model: mujoco.MjModel | None = None) -> FlightRecord:
    """Fly one configuration in MuJoCo and return its record.

    Parameters
    ----------
    cfg : FlightConfig
    K : ndarray (4, 12), optional
        Gain; by default the healthy LQR of Section 5.1 for ``cfg.params``.
    model : MjModel, optional
        A model from :func:`hexfail_mj.sim.model.load_model` for ``cfg.params``
        (a fresh one is loaded otherwise; the kill modifies it).
    """
    cfg.validate()
    p, layout = cfg.params, cfg.layout
    n = layout.n_rotors
    if K is None:
        K = design_lqr(p=p).K
    model = model if model is not None else load_model(p, layout)
    model.opt.timestep = cfg.timestep_s
    model.opt.integrator = INTEGRATORS[cfg.integrator]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    setpoint = hover_setpoint(cfg)
    x_start = np.asarray(cfg.x0, dtype=float).copy()
    x_start[2] += setpoint[2]
    data.qpos[:7], data.qvel[:6] = mujoco_state(x_start)
    healthy, failure, command, failure_command = _controllers(cfg, K)

    acts = rotor_ids(model, n)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hexacopter")
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    dt = cfg.timestep_s
    n_steps = int(round(cfg.duration_s / dt))
    every = int(round(1.0 / (cfg.control_rate_hz * dt)))
    period = every * dt
    kill_step = int(round(cfg.at_s / dt)) if cfg.failed else -1
    switch_step = int(round((cfg.at_s + cfg.detect_delay_s) / dt)) if cfg.failed else -1

    # The loop records the raw state and the unclipped command Omega_r; the
    # paper state, rotor speeds and saturation are derived after it.
    lag = math.exp(-dt / p.motor_tau_s) if p.motor_tau_s > 0 else None
    events: list[tuple[float, str, str]] = []

    b, Jr, KT, KD = p.b, p.J_r, p.K_T, p.K_D
    rotor_physics = Jr > 0.0 or lag is not None  # rotor speeds matter beyond thrust
    dist_x, dist_y, dist_z = cfg.disturbance_torque_nm  # FRD
    disturbed = any(cfg.disturbance_torque_nm)
    spin_axis = layout.spin_axis_sign()
    alive = np.ones(n)
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    xfrc = data.xfrc_applied[body]
    wr_max = healthy.omega_r_max
    omega_lim = wr_max * wr_max
    omega = healthy.omega_r_bar**2  # plant rotor speeds (used with J_r or lag)
    omega_cmd = omega.copy()
    r22 = 1.0
    wR_prev = float(spin_axis @ omega)
    wR_dot = 0.0
    end_reason = "duration"
    sx, sy, sz, spsi = setpoint.tolist()
    heading = healthy.position_frame == "heading"
    atan2, asin, cos, sin, sqrt, pi = math.atan2, math.asin, math.cos, math.sin, math.sqrt, math.pi
    two_pi = 2 * pi
    array, step = np.array, mujoco.mj_step

    minimum = np.minimum
    uclip = np._core.umath.clip if hasattr(np, "_core") else np.clip  # the ufunc, not np.clip's wrapper
    q_list, v_list, wr_list, plant_list = [], [], [], []
    # Euler: mj_step1 makes xmat current before the controller runs, mj_step2
    # integrates (= mj_step). RK4 needs mj_step whole: R from the quaternion.
    split = cfg.integrator == "euler"
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    xmat = data.xmat[body]
    if split:
        mujoco.mj_forward(model, data)
    # segments between events, so that the inner loop tests nothing per step
    bounds = sorted({0, n_steps + 1} | ({kill_step, switch_step} if cfg.failed else set()))
    k = 0
    # the loop allocates only acyclic objects (floats, lists of floats); the cyclic
    # collector would rescan the growing record lists every ~700 allocations
    with _gc_paused():
        for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
            if k0 == kill_step:
                for i in cfg.failed:
                    model.actuator_ctrlrange[acts[i]] = (0.0, 0.0)
                alive[list(cfg.failed)] = 0.0
                omega = omega * alive
                wR_prev = float(spin_axis @ omega)  # a dead motor's spin-down does not yaw the body
                events.append((k0 * dt, "kill", ",".join(str(i + 1) for i in cfg.failed)))
            if k0 == switch_step:
                command = failure_command
                events.append((k0 * dt, "switch", f"{failure.trim.yaw} trim, {failure.allocation.kind}"))
            for k in range(k0, k1):
                qp = qpos.tolist()
                qv = qvel.tolist()
                vx, vy, vz = qv[0], qv[1], qv[2]
                if split:
                    r00, r01, r02, r10, r11, r12, r20, r21, r22 = xmat.tolist()
                else:
                    w, qx, qy, qz = qp[3], qp[4], qp[5], qp[6]
                    xx, yy, zz2 = qx * qx, qy * qy, qz * qz
                    r00, r11, r22 = 1 - 2 * (yy + zz2), 1 - 2 * (xx + zz2), 1 - 2 * (xx + yy)
                    r01, r10 = 2 * (qx * qy - w * qz), 2 * (qx * qy + w * qz)
                    r02, r20 = 2 * (qx * qz + w * qy), 2 * (qx * qz - w * qy)
                    r12, r21 = 2 * (qy * qz - w * qx), 2 * (qy * qz + w * qx)
                if every == 1 or k % every == 0:
                    # --- paper state (frames.paper_states, inlined for one state) ---
                    theta = asin(r20) if -1.0 < r20 < 1.0 else (pi / 2 if r20 > 0 else -pi / 2)
                    psi = atan2(-r10, r00)
                    ex, ey, ez = qp[0] - sx, -qp[1] - sy, -qp[2] - sz
                    if heading:
                        c, s = cos(psi), sin(psi)
                        ex, ey = c * ex + s * ey, c * ey - s * ex
                    # --- the paper's controller, Figure 4: Omega_r = trim + R_a M (-K dx),
                    # thrust b clip(Omega_r)^4 written to ctrl (straight_line_command) ---
                    wr = command(
                        ctrl,
                        ex,
                        ey,
                        ez,
                        atan2(r21, r22),
                        theta,
                        (psi - spsi + pi) % two_pi - pi,
                        r00 * vx + r10 * vy + r20 * vz,
                        -(r01 * vx + r11 * vy + r21 * vz),
                        -(r02 * vx + r12 * vy + r22 * vz),
                        qv[3],
                        -qv[4],
                        -qv[5],
                    )
                    q_list.append(qp)
                    v_list.append(qv)
                    wr_list.append(wr)
                    if rotor_physics:
                        om = uclip(array(wr), 0.0, wr_max)
                    if lag is None:
                        if rotor_physics:
                            omega = om * om * alive
                            wR = float(spin_axis @ omega)
                            wR_dot = (wR - wR_prev) / period  # Eq 16: speed steps spread over one period
                            wR_prev = wR
                    else:
                        omega_cmd = om * om
                        plant_list.append(omega)
                if k == n_steps:
                    break
                if lag is not None:
                    # first-order motors, exact over one step, within the speed limit
                    target = minimum(omega_cmd, omega_lim) * alive
                    wR_dot = float(spin_axis @ ((target - omega) * alive)) / p.motor_tau_s
                    omega = target + (omega - target) * lag
                    ctrl[:] = b * omega * omega
                # --- Eq 8-9 in world coordinates: -(K_T + K_D V) v + K_T (v . z_b) z_b ---
                V = sqrt(vx * vx + vy * vy + vz * vz)
                kv = -(KT + KD * V)
                vz_b = KT * (vx * r02 + vy * r12 + vz * r22)
                xfrc[0] = kv * vx + vz_b * r02
                xfrc[1] = kv * vy + vz_b * r12
                xfrc[2] = kv * vz + vz_b * r22
                if rotor_physics or disturbed:
                    # Eq 15-16 (and the disturbance) in the paper's body frame (FRD),
                    # then FLU (P) and world (R_mj)
                    wR_now = float(spin_axis @ omega) if rotor_physics else 0.0
                    pr, qr = qv[3], -qv[4]
                    tx = -Jr * qr * wR_now + dist_x
                    ty_ = -(Jr * pr * wR_now + dist_y)
                    tz_ = Jr * wR_dot - dist_z
                    xfrc[3] = r00 * tx + r01 * ty_ + r02 * tz_
                    xfrc[4] = r10 * tx + r11 * ty_ + r12 * tz_
                    xfrc[5] = r20 * tx + r21 * ty_ + r22 * tz_
                if split:
                    step2(model, data)
                    step1(model, data)
                else:
                    step(model, data)
                # --- end of flight: ground contact or loss of attitude ---
                if data.ncon:
                    con = data.contact
                    if np.any((con.geom1 == floor) | (con.geom2 == floor)):
                        end_reason = "ground_contact"
                # body z below the horizon (tilt beyond 90 degrees), on the new state
                if (xmat[8] if split else 1.0 - 2.0 * (qpos[4] * qpos[4] + qpos[5] * qpos[5])) < 0.0:
                    end_reason = "attitude_lost"
                if end_reason != "duration":
                    events.append(((k + 1) * dt, end_reason, ""))
                    break
            if end_reason != "duration" or k == n_steps:
                break

    j = len(q_list)
    q_rec = _stack(q_list, len(qpos))[:, :7]
    v_rec = _stack(v_list, len(qvel))[:, :6]
    wr_rec = _stack(wr_list, n)
    plant_rec = np.array(plant_list).reshape(-1, n) if lag is not None else None
    if end_reason != "duration":
        # one last sample at the moment the flight ended
        q_rec = np.vstack([q_rec, qpos[:7]])
        v_rec = np.vstack([v_rec, qvel[:6]])
        wr_rec = np.vstack([wr_rec, wr_rec[-1]])
        if plant_rec is not None:
            plant_rec = np.vstack([plant_rec, omega])
        j += 1
    t_s = np.arange(j) * period
    if end_reason != "duration":
        t_s[-1] = data.time
    wr_rec = wr_rec[:j]
    saturated = np.any((wr_rec < 0.0) | (wr_rec > wr_max), axis=1)
    omega_cmd_rec = np.clip(wr_rec, 0.0, wr_max) ** 2
    if plant_rec is None:
        dead = np.zeros((j, n), dtype=bool)
        if cfg.failed:
            dead[np.ix_(np.arange(j) * every >= kill_step, list(cfg.failed))] = True
        omega_rec = np.where(dead, 0.0, omega_cmd_rec)
    else:
        omega_rec = plant_rec
    return FlightRecord(
        config=cfg,
        t_s=t_s,
        x=paper_states(q_rec, v_rec),
        qpos=q_rec,
        omega_cmd=omega_cmd_rec,
        omega=omega_rec,
        saturated=saturated,
        events=tuple(events),
        end_reason=end_reason,
        setpoint=setpoint,
        active_rotors_after=failure.omega_r_bar > 0,
    )
