"""A MuJoCo flight with motors killed mid-air, flown by the paper's controller.

:func:`fly` runs one flight and returns a :class:`FlightRecord`; it never
renders (see :mod:`hexfail_mj.video`) and computes no verdict (see
:mod:`hexfail_mj.metrics`).

Physics per step (timestep 1 ms by default, MuJoCo's RK4):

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

import dataclasses
import math

import mujoco
import numpy as np

from .controller import Controller, make_controller
from .layout import PNPNPN, RotorLayout
from .lqr import design_lqr
from .model import load_model, rotor_ids
from .params import HexParams

__all__ = ["FlightConfig", "FlightRecord", "fly", "FlightConfigError", "END_REASONS"]

END_REASONS = ("duration", "ground_contact", "attitude_lost")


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
        :func:`hexfail_mj.allocation.allocate`, :class:`Controller`.
    timestep_s : float
        Physics timestep [s].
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


def _controllers(cfg: FlightConfig, K: np.ndarray, setpoint) -> tuple[Controller, Controller]:
    p, layout = cfg.params, cfg.layout
    healthy = make_controller((), p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame)
    if not cfg.failed:
        return healthy, healthy
    failed = make_controller(cfg.failed, p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame, best_effort=True)
    return healthy, failed


def fly(cfg: FlightConfig, K: np.ndarray | None = None, model: mujoco.MjModel | None = None) -> FlightRecord:
    """Fly one configuration in MuJoCo and return its record.

    Parameters
    ----------
    cfg : FlightConfig
    K : ndarray (4, 12), optional
        Gain; by default the healthy LQR of Section 5.1 for ``cfg.params``.
    model : MjModel, optional
        A model from :func:`hexfail_mj.model.load_model` for ``cfg.params``
        (a fresh one is loaded otherwise; it is modified by the kill).
    """
    cfg.validate()
    p, layout = cfg.params, cfg.layout
    n = layout.n_rotors
    if K is None:
        K = design_lqr(p=p).K
    model = model if model is not None else load_model(p, layout)
    model.opt.timestep = cfg.timestep_s
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    setpoint = np.array([0.0, 0.0, -cfg.altitude_m, 0.0])
    from .frames import mujoco_state

    x_start = np.asarray(cfg.x0, dtype=float).copy()
    x_start[2] += setpoint[2]
    qpos0, qvel0 = mujoco_state(x_start)
    data.qpos[:7], data.qvel[:6] = qpos0, qvel0
    healthy, failure = _controllers(cfg, K, setpoint)

    acts = rotor_ids(model, n)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hexacopter")
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    dt = cfg.timestep_s
    n_steps = int(round(cfg.duration_s / dt))
    every = int(round(1.0 / (cfg.control_rate_hz * dt)))
    period = every * dt
    kill_step = int(round(cfg.at_s / dt)) if cfg.failed else -1
    switch_step = int(round((cfg.at_s + cfg.detect_delay_s) / dt)) if cfg.failed else -1
    n_rec = n_steps // every + 1

    t_rec = np.empty(n_rec)
    x_rec = np.empty((n_rec, 12))
    q_rec = np.empty((n_rec, 7))
    wc_rec = np.empty((n_rec, n))
    w_rec = np.empty((n_rec, n))
    sat_rec = np.zeros(n_rec, dtype=bool)
    events: list[tuple[float, str, str]] = []

    b = p.b
    spin_axis = layout.spin_axis_sign()
    alive = np.ones(n)
    Jr, KT, KD = p.J_r, p.K_T, p.K_D
    qpos, qvel, xfrc = data.qpos, data.qvel, data.xfrc_applied[body]
    ctrl = data.ctrl
    lo = model.actuator_ctrlrange[acts, 0]
    hi = model.actuator_ctrlrange[acts, 1]
    active = healthy
    G, wr_bar, wr_max = active.G, active.omega_r_bar, active.omega_r_max
    spinning = wr_bar > 0
    wR_prev = None
    wR_dot = 0.0
    omega = np.zeros(n)
    lag = math.exp(-dt / p.motor_tau_s) if p.motor_tau_s > 0 else None
    omega_lim = math.sqrt(p.thrust_max / b) if math.isfinite(p.thrust_max) else math.inf
    if lag is not None:  # rotors start at the healthy trim speeds
        omega = healthy.omega_r_bar**2
        omega_cmd = omega.copy()
    end_reason = "duration"
    k_rec = 0
    atan2, asin, cos, sin, sqrt = math.atan2, math.asin, math.cos, math.sin, math.sqrt
    two_pi = 2 * math.pi
    sx, sy, sz, spsi = setpoint
    frame_heading = active.position_frame == "heading"
    dx = np.empty(12)
    step = mujoco.mj_step

    for k in range(n_steps + 1):
        if k == kill_step:
            for i in cfg.failed:
                model.actuator_ctrlrange[acts[i]] = (0.0, 0.0)
            lo = model.actuator_ctrlrange[acts, 0]
            hi = model.actuator_ctrlrange[acts, 1]
            alive[list(cfg.failed)] = 0.0
            wR_prev = None  # a dead motor's spin-down does not yaw the body
            events.append((k * dt, "kill", ",".join(str(i + 1) for i in cfg.failed)))
        if k == switch_step:
            active = failure
            G, wr_bar, spinning = active.G, active.omega_r_bar, active.omega_r_bar > 0
            events.append((k * dt, "switch", f"{active.trim.yaw} trim, {active.allocation.kind}"))
        # --- state in the paper's frames (frames.paper_state, inlined) ---
        w, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
        r00 = 1 - 2 * (qy * qy + qz * qz)
        r01 = 2 * (qx * qy - w * qz)
        r02 = 2 * (qx * qz + w * qy)
        r10 = 2 * (qx * qy + w * qz)
        r11 = 1 - 2 * (qx * qx + qz * qz)
        r12 = 2 * (qy * qz - w * qx)
        r20 = 2 * (qx * qz - w * qy)
        r21 = 2 * (qy * qz + w * qx)
        r22 = 1 - 2 * (qx * qx + qy * qy)
        vx, vy, vz = qvel[0], qvel[1], qvel[2]
        bu = r00 * vx + r10 * vy + r20 * vz
        bv = -(r01 * vx + r11 * vy + r21 * vz)
        bw = -(r02 * vx + r12 * vy + r22 * vz)
        pr, qr, rr = qvel[3], -qvel[4], -qvel[5]
        if k % every == 0:
            phi = atan2(r21, r22)
            theta = -asin(max(-1.0, min(1.0, -r20)))
            psi = atan2(-r10, r00)
            ex, ey, ez = qpos[0] - sx, -qpos[1] - sy, -qpos[2] - sz
            if frame_heading:
                c, s = cos(psi), sin(psi)
                ex, ey = c * ex + s * ey, -s * ex + c * ey
            dpsi = (psi - spsi + math.pi) % two_pi - math.pi
            dx[:] = (ex, ey, ez, phi, theta, dpsi, bu, bv, bw, pr, qr, rr)
            wr = wr_bar + G @ dx
            sat = bool(((wr < 0.0) | (wr > wr_max))[spinning].any())
            np.clip(wr, 0.0, wr_max, out=wr)
            omega_cmd = wr * wr
            if lag is None:
                ctrl[:] = b * omega_cmd * omega_cmd
                thrust = np.minimum(np.maximum(ctrl, lo), hi)
                omega = np.sqrt(thrust / b) * alive
                wR = float(spin_axis @ omega)
                wR_dot = 0.0 if wR_prev is None else (wR - wR_prev) / period
                wR_prev = wR
            if k_rec < n_rec:
                t_rec[k_rec] = k * dt
                x_rec[k_rec] = (qpos[0], -qpos[1], -qpos[2], phi, theta, psi, bu, bv, bw, pr, qr, rr)
                q_rec[k_rec] = qpos[:7]
                wc_rec[k_rec] = omega_cmd
                w_rec[k_rec] = omega
                sat_rec[k_rec] = sat
                k_rec += 1
        elif k == kill_step and lag is None:
            thrust = np.minimum(np.maximum(ctrl, lo), hi)
            omega = np.sqrt(thrust / b) * alive
            wR_prev = float(spin_axis @ omega)
        if lag is not None:
            # first-order motors, exact over one step; speed limits as the actuators'
            target = np.minimum(omega_cmd, omega_lim) * alive
            omega_dot = (target - omega) / p.motor_tau_s
            omega = target + (omega - target) * lag
            omega *= alive
            ctrl[:] = b * omega * omega
            wR_dot = float(spin_axis @ (omega_dot * alive))
        if k == n_steps:
            break
        # --- Eq 8, 9, 15, 16 in the paper's body frame, then to MuJoCo's world ---
        V = sqrt(bu * bu + bv * bv + bw * bw)
        fu = -(KT + KD * V) * bu
        fv = -(KT + KD * V) * bv
        fw = -KD * V * bw
        wR_now = float(spin_axis @ omega)
        tx = -Jr * qr * wR_now
        ty = Jr * pr * wR_now
        tz = -Jr * wR_dot
        # paper body -> MuJoCo body (P), then body -> world (R_mj)
        fy, fz, ty_, tz_ = -fv, -fw, -ty, -tz
        xfrc[0] = r00 * fu + r01 * fy + r02 * fz
        xfrc[1] = r10 * fu + r11 * fy + r12 * fz
        xfrc[2] = r20 * fu + r21 * fy + r22 * fz
        xfrc[3] = r00 * tx + r01 * ty_ + r02 * tz_
        xfrc[4] = r10 * tx + r11 * ty_ + r12 * tz_
        xfrc[5] = r20 * tx + r21 * ty_ + r22 * tz_
        step(model, data)
        # --- end of flight: ground contact or loss of attitude ---
        if data.ncon:
            geom1, geom2 = data.contact.geom1, data.contact.geom2
            if np.any((geom1 == floor) | (geom2 == floor)):
                end_reason = "ground_contact"
        if r22 < 0.0:  # body z below the horizon: tilt beyond 90 degrees
            end_reason = "attitude_lost"
        if end_reason != "duration":
            events.append(((k + 1) * dt, end_reason, ""))
            break

    if end_reason != "duration" and k_rec < n_rec:
        # final sample at the moment the flight ended
        from .frames import paper_state

        t_rec[k_rec] = data.time
        x_rec[k_rec] = paper_state(qpos, qvel)
        q_rec[k_rec] = qpos[:7]
        wc_rec[k_rec] = wc_rec[k_rec - 1]
        w_rec[k_rec] = omega
        sat_rec[k_rec] = sat_rec[k_rec - 1]
        k_rec += 1
    return FlightRecord(
        config=cfg,
        t_s=t_rec[:k_rec].copy(),
        x=x_rec[:k_rec].copy(),
        qpos=q_rec[:k_rec].copy(),
        omega_cmd=wc_rec[:k_rec].copy(),
        omega=w_rec[:k_rec].copy(),
        saturated=sat_rec[:k_rec].copy(),
        events=tuple(events),
        end_reason=end_reason,
        setpoint=setpoint,
        active_rotors_after=failure.omega_r_bar > 0,
    )
