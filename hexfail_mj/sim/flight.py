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

import dataclasses
import math
import time

import mujoco
import numpy as np

from ..analysis.controller import Controller, make_controller
from ..analysis.layout import PNPNPN, RotorLayout
from ..analysis.lqr import design_lqr
from ..analysis.motors import motor_numbers, rotor_indices
from ..analysis.params import HexParams
from ..core.jit import announce_compile
from ..core.loops import fly_loop
from ..core.paper_controller import paper_tables
from ..core.plant import plant_constants
from ..core.step import KILL, SWITCH, new_runs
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
        Motors to kill, numbered 1..6 as in the paper (Eq 12-14); stored
        sorted. :attr:`rotor_indices` gives them 0-based, for arrays.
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "failed", motor_numbers(rotor_indices(self.failed, self.layout.n_rotors)))

    @property
    def rotor_indices(self) -> tuple[int, ...]:
        """The failed motors as 0-based rotor indices (for arrays)."""
        return tuple(i - 1 for i in self.failed)

    def validate(self) -> None:
        """Raise :class:`FlightConfigError` with a one-line reason."""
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
    loop_wall_s : float
        Wall time of the stepping loop alone [s] (set-up and record excluded).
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
    loop_wall_s: float = dataclasses.field(default=0.0, compare=False)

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


def hover_setpoint(cfg: FlightConfig) -> np.ndarray:
    """The hover the flight holds: (x, y, z) NED [m] and heading psi [rad]."""
    return np.array([0.0, 0.0, -cfg.altitude_m, 0.0])


def _controllers(cfg: FlightConfig, K: np.ndarray) -> tuple[Controller, Controller]:
    """The flight's healthy and failure controllers (the healthy one twice without a failure)."""
    p, layout, setpoint = cfg.params, cfg.layout, hover_setpoint(cfg)
    healthy = make_controller((), p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame)
    if not cfg.failed:
        return healthy, healthy
    failed = make_controller(
        cfg.rotor_indices, p, layout, K, setpoint, cfg.yaw_policy, cfg.position_frame, best_effort=True
    )
    return healthy, failed


def failure_events(failed, kill_step: int, switch_step: int, config: int = 1) -> list[tuple[int, int, int, int]]:
    """The core's events of a failure: each motor dies at kill_step, the controller switches at switch_step."""
    if not failed:
        return []
    return [(kill_step, KILL, int(i), 0) for i in failed] + [(switch_step, SWITCH, 0, config)]


def contact_sensors(model: mujoco.MjModel) -> np.ndarray:
    """sensordata indices of the legs' distance-to-floor sensors (scene.xml)."""
    ids = [i for i in range(model.nsensor) if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_GEOMDIST]
    if not ids:
        raise ValueError("the model has no leg-to-floor distance sensors (load scene.xml)")
    return np.array([model.sensor_adr[i] for i in ids], dtype=np.int64)


def fly(cfg: FlightConfig, K: np.ndarray | None = None, model: mujoco.MjModel | None = None) -> FlightRecord:
    """Fly one configuration in MuJoCo and return its record.

    Set-up (model, controllers as arrays, failure events as data), the loop
    (:func:`hexfail_mj.core.loops.fly_loop`, compiled, around libmujoco's
    step), the record.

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
    K = design_lqr(p=p).K if K is None else K
    model = model if model is not None else load_model(p, layout)
    model.opt.timestep = cfg.timestep_s
    model.opt.integrator = INTEGRATORS[cfg.integrator]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    setpoint = hover_setpoint(cfg)
    x_start = np.asarray(cfg.x0, dtype=float).copy()
    x_start[2] += setpoint[2]
    data.qpos[:7], data.qvel[:6] = mujoco_state(x_start)

    healthy, failure = _controllers(cfg, K)
    dt = cfg.timestep_s
    every = int(round(1.0 / (cfg.control_rate_hz * dt)))
    n_steps = int(round(cfg.duration_s / dt))
    kill_step = int(round(cfg.at_s / dt))
    switch_step = int(round((cfg.at_s + cfg.detect_delay_s) / dt))
    pl = plant_constants(p, layout, dt, every)
    runs = new_runs(
        [failure_events(cfg.rotor_indices, kill_step, switch_step)],
        healthy.omega_r_bar**2,
        pl.spin,
        cfg.disturbance_torque_nm,
    )
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hexacopter")
    S = n_steps // every + 2
    rec = {"q": np.empty((S, 7)), "v": np.empty((S, 6)), "wr": np.empty((S, n)), "cmd": np.empty((S, n))}
    rec.update(omega=np.empty((S, n)), sat=np.empty(S, dtype=np.bool_))
    announce_compile(fly_loop)
    t0 = time.perf_counter()
    j, reason, steps = fly_loop(
        model._address, data._address, cfg.integrator == "euler", n_steps,
        paper_tables([healthy, failure]), pl, runs,
        data.qpos, data.qvel, data.ctrl, data.xfrc_applied[body], model.actuator_ctrlrange, rotor_ids(model, n),
        data.sensordata, contact_sensors(model),
        rec["q"], rec["v"], rec["wr"], rec["cmd"], rec["omega"], rec["sat"],
    )  # fmt: skip
    loop_wall_s = time.perf_counter() - t0

    end_reason = END_REASONS[reason]
    t_s = np.arange(j) * (every * dt)
    if reason:
        t_s[-1] = data.time
    events = []
    if cfg.failed and kill_step <= steps:
        events.append((kill_step * dt, "kill", ",".join(str(i) for i in cfg.failed)))
    if cfg.failed and switch_step <= steps:
        events.append((switch_step * dt, "switch", f"{failure.trim.yaw} trim, {failure.allocation.kind}"))
    if reason:
        events.append((steps * dt, end_reason, ""))
    return FlightRecord(
        config=cfg,
        t_s=t_s,
        x=paper_states(rec["q"][:j], rec["v"][:j]),
        qpos=rec["q"][:j].copy(),
        omega_cmd=rec["cmd"][:j].copy(),
        omega=rec["omega"][:j].copy(),
        saturated=rec["sat"][:j].copy(),
        events=tuple(events),
        end_reason=end_reason,
        setpoint=setpoint,
        active_rotors_after=failure.omega_r_bar > 0,
        loop_wall_s=loop_wall_s,
    )
