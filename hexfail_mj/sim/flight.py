"""A MuJoCo flight with motors killed mid-air, flown by the paper's controller.

:func:`fly` runs one flight and returns a :class:`FlightRecord`; it never
renders (see :mod:`hexfail_mj.viz.video`) and computes no verdict (see
:mod:`hexfail_mj.results.metrics`).

Physics per step (timestep 1 ms, MuJoCo's Euler by default, RK4 on request):

* rotor thrusts are the actuators' ctrl, clamped by MuJoCo to the
  actuator's ctrlrange; a killed motor gets ctrlrange [0, 0], so it produces
  nothing whatever is commanded;
* rotor drag K_T, air resistance K_D (Eq 8-9), gyroscopic torque (Eq 15) and
  yaw counter torque (Eq 16) go in through ``qfrc_applied``, with rotor speeds
  from the thrust actually produced. The yaw counter torque is that of the
  living motors: a dead motor exerts no torque on the body, so its rotor's
  spin-down does not yaw the vehicle.

The controller runs every ``1/control_rate_hz`` seconds (zero-order hold).
At each failure the plant loses the motor (all of it, a fraction eta of its
thrust and torque, or its response to commands: ``FlightConfig.failures``);
what the controller learns is ``FlightConfig.detect``: an oracle
``detect_delay_s`` later (the paper's assumption), the residual detector, or
nothing. Each detection re-plans the trim and allocation (Section 4) for what
the controller then believes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time

import mujoco
import numpy as np

from ..analysis.actuator_lqr import LQR_DESIGNS, lqr_gains
from ..analysis.airframe import PAPER, PAPER_X0, Airframe
from ..analysis.airframe_file import AirframeFileError, load_airframe
from ..analysis.controller import Controller
from ..analysis.failures import Failure, FailureSpecError, parse_detector, parse_failures
from ..analysis.lqr import NotStabilizableError, design_lqr
from ..analysis.motors import motor_numbers, rotor_indices
from ..analysis.sampling import sampled_spectral_radius, slowest_stable_rate
from ..controllers import (
    AIRMODES,
    BUILTIN,
    controller_tables,
    is_builtin,
    load_controller,
    switches,
)
from ..core.jit import announce_compile
from ..core.libmujoco import timers_off
from ..core.loops import NEEDS_PLAN, Record, fly_loop, fly_span, run_span
from ..core.reduce import new_accumulators, reference_time
from ..core.step import KILL, SWITCH
from ..core.wind import TURBULENCE_W20_KT
from .environment import Environment
from .frames import mujoco_state, paper_states
from .model import free_joint_dofs, load_model, rotor_ids
from .noise import NoiseFileError, NoiseModel
from .replan import Planner, core_events, failure_list
from .runs import RunSpec, core_inputs, with_features

__all__ = [
    "FlightConfig",
    "FlightRecord",
    "fly",
    "prepare_flight",
    "finish_flight",
    "FlightSetup",
    "FlightConfigError",
    "END_REASONS",
    "INTEGRATORS",
    "FlightConfigError",
    "END_REASONS",
    "INTEGRATORS",
    "landing_duration_s",
]

END_REASONS = ("duration", "ground_contact", "attitude_lost", "diverged")

#: The highest hover setpoint accepted [m]: above any multirotor's service ceiling, far from float trouble.
MAX_ALTITUDE_M = 10_000.0

#: MuJoCo's warnings that mean the simulation blew up (it then resets the data and goes on).
DIVERGENCE_WARNINGS = tuple(
    int(w)
    for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
)

#: MuJoCo integrators by name: Euler (MuJoCo's default, semi-implicit) is the
#: default here; RK4 reproduces the paper's EOM to 1e-7 m (tests/test_flight.py).
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}


class FlightConfigError(ValueError):
    """A flight configuration that cannot be flown.

    ``field`` names the FlightConfig attribute, ``value`` is what it was
    given and ``requirement`` states its real range; the message is
    ``"<field>=<value>: <requirement>"`` (the CLIs show their option's name
    instead of the field).
    """

    def __init__(self, field: str, value, requirement: str):
        self.field, self.value, self.requirement = field, value, requirement
        super().__init__(f"{field}={value!r}: {requirement}")


@dataclasses.dataclass(frozen=True)
class FlightConfig:
    """What to fly.

    Attributes
    ----------
    failed : tuple of int
        Motors to kill, numbered 1..n (the airframe's rotor n-1 is motor n; the paper's Eq 12-14); stored
        sorted. :attr:`rotor_indices` gives them 0-based, for arrays.
    at_s : float
        Kill time [s] after the start of a healthy hover. It is also the
        reference time of every flight's metrics, a healthy one's too (when
        it lies within the flight; from the start otherwise).
    duration_s : float
        Flight length [s].
    detect_delay_s : float
        Time from the kill to the controller's switch [s]; 0 as in the paper.
    control_rate_hz : float
        Controller rate [Hz]; must divide the physics rate (1/timestep) and leave two control periods in the
        flight (at least 2 / duration_s); with the paper's LQR, at least its slowest stable rate (333.3 Hz for
        Table 1), unless ``allow_unstable``.
    altitude_m : float
        Hover altitude above the floor [m] (the setpoint).
    x0 : tuple of 12 floats
        Initial offset from hover in the paper's state; by default the offset of
        Section 5.1, from which the healthy controller has not fully converged at
        the kill (a kill from an exact hover would leave Cases 4 and 6 balanced on
        their unstable trim forever, which no real flight does).
    airframe : Airframe or str
        The vehicle (:class:`~hexfail_mj.analysis.airframe.Airframe`; a shipped name such as ``"octo-x"``
        or an airframe file's path is loaded); Table 1's hexacopter by default.
    yaw_policy, position_frame :
        See
        :func:`hexfail_mj.analysis.allocation.allocate`, :class:`Controller`.
    timestep_s : float
        Physics timestep [s].
    integrator : {"euler", "rk4"}
        MuJoCo integrator (see :data:`INTEGRATORS`).
    record_rate_hz : float, optional
        Rate of the record's samples [Hz]; by default the control rate. It
        must divide the control rate. Metrics are measured at the control
        rate whatever the record rate.
    max_record_bytes : int, optional
        Refuse a flight whose record would need more memory [bytes]; by
        default half of this machine's physical memory.
    allow_unstable : bool
        Fly configurations known to be unstable (a control rate whose sampled
        loop diverges, a rotor inertia without motor lag) instead of refusing
        them: for showing why they are refused.
    disturbance_torque_nm : tuple of 3 floats
        A constant torque in the paper's body frame (FRD) [N m], e.g. a
        centre of mass off the rotor plane's centre (1e-3 N m is 0.04 mm).
        Not in the paper; 0 by default, drawn per run by campaigns.
    controller : str
        ``"paper"`` (default), ``"px4"``, ``"none"``, ``"indi"`` (compiled INDI; ``lqr`` must stay
        ``"paper"``: it has no LQR) or ``"module:function"``,
        a Python controller of your own (:mod:`hexfail_mj.controllers`: it reads the estimate under
        ``noise``, and is told what ``detect`` reports, for every failure kind).
    px4_airmode : int
        PX4's MC_AIRMODE (0, 1, 2) for ``controller="px4"``.
    land : bool
        Fly the emergency landing (:mod:`hexfail_mj.core.landing`): from
        ``land_after_s`` after the detection (the controller's switch; for a
        healthy flight after ``at_s``) the setpoint descends at
        ``descent_rate_m_s`` to the floor; the flight ends 1 s after the
        touchdown (or at ``duration_s``, the limit). See :func:`landing_duration_s`.
    descent_rate_m_s, land_after_s : float
        The landing's descent rate [m/s] (default 0.5) and its start after the detection [s] (default 1).
    ground_effect : bool
        Multiply the rotors' thrust by the Cheeseman-Bennett ground-effect factor (off by default).
    wind_ned_m_s : tuple of 3 floats
        Constant mean wind, NED [m/s]; the drag (Eq 8-9) acts on the air-relative velocity.
    turbulence : {None, "light", "moderate", "severe"}
        Dryden gusts of MIL-F-8785C at low altitude (:mod:`hexfail_mj.core.wind`), seeded by ``seed``.
    noise : NoiseModel, optional
        Sensor noise and the estimator (:mod:`hexfail_mj.sim.noise`); None (default): the true state.
    seed : int
        Seed of the flight's random draws (turbulence, sensor noise) [>= 0].
    failures : tuple of Failure, or a spec string
        The general failure specification (partial, stuck, sequential;
        :mod:`hexfail_mj.analysis.failures`, e.g. ``"1@2:0.5,3@4"``, items
        without a time at ``at_s``). When given, ``failed`` becomes its motors
        and ``at_s`` its first failure time. Empty: total losses of ``failed``
        at ``at_s`` (:attr:`failure_list`).
    detect : str
        What the controller learns of the failures: ``"oracle"`` (each one
        ``detect_delay_s`` after it happens; ``"oracle:0.02"`` sets the delay),
        ``"residual"`` (:mod:`hexfail_mj.core.detector`) or ``"none"`` (never:
        the healthy allocation keeps commanding the failed motors).
    lqr : {"paper", "actuator"}
        The gain's design: the paper's (Section 5.1, on instantaneous rotors; default) or the
        actuator-aware one (:mod:`hexfail_mj.analysis.actuator_lqr`: designed on the healthy hover with
        the airframe's first-order motors and Eq 16's J_r dOmega/dt, discretised at the control rate,
        and fed back the rotor speeds the ESCs measure). Either is designed once, on the healthy vehicle.
    """

    failed: tuple[int, ...] = ()
    at_s: float = 2.0
    duration_s: float = 10.0
    detect_delay_s: float = 0.0
    control_rate_hz: float = 1000.0
    altitude_m: float = 2.0
    x0: tuple[float, ...] = PAPER_X0
    airframe: Airframe = PAPER
    yaw_policy: str = "release"
    position_frame: str = "heading"
    timestep_s: float = 0.001
    integrator: str = "euler"
    disturbance_torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    record_rate_hz: float | None = None
    max_record_bytes: int | None = None
    allow_unstable: bool = False
    controller: str = "paper"
    px4_airmode: int = 0
    land: bool = False
    descent_rate_m_s: float = 0.5
    land_after_s: float = 1.0
    ground_effect: bool = False
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str | None = None
    noise: NoiseModel | None = None
    seed: int = 0
    failures: tuple = ()
    detect: str = "oracle"
    lqr: str = "paper"

    def __post_init__(self) -> None:
        if not isinstance(self.airframe, Airframe):
            try:
                object.__setattr__(self, "airframe", load_airframe(self.airframe))
            except AirframeFileError as e:
                raise FlightConfigError("airframe", self.airframe, str(e)) from None
        object.__setattr__(self, "failed", motor_numbers(rotor_indices(self.failed, self.airframe.n_rotors)))
        try:
            kind, delay = parse_detector(self.detect)
            failures = self.failures
            if isinstance(failures, str):
                failures = parse_failures(failures, self.at_s, self.airframe.n_rotors)
        except FailureSpecError as e:
            field = "detect" if "oracle" in str(e) else "failures"
            raise FlightConfigError(field, getattr(self, field), str(e)) from None
        if ":" in self.detect:
            if self.detect_delay_s not in (0.0, delay):
                raise FlightConfigError("detect", self.detect, "gives a delay; detect_delay_s gives another")
            object.__setattr__(self, "detect_delay_s", delay)
        object.__setattr__(self, "detect", kind)
        if failures:
            failures = tuple(sorted(failures, key=lambda f: (f.t_s, f.motor)))
            motors = tuple(sorted(f.motor for f in failures))
            if len(set(motors)) != len(motors):
                raise FlightConfigError("failures", failures, "a motor may fail once")
            n = self.airframe.n_rotors
            if motors[-1] > n:
                raise FlightConfigError("failures", failures, f"motor {motors[-1]} does not exist (motors are 1-{n})")
            if self.failed and self.failed != motors:
                raise FlightConfigError("failed", self.failed, f"must be empty or the failures' motors {motors}")
            object.__setattr__(self, "failed", motors)
            object.__setattr__(self, "at_s", failures[0].t_s)
        object.__setattr__(self, "failures", tuple(failures))

    @property
    def simple_failures(self) -> bool:
        """Total losses at one time, learnt by the oracle or never: a compiled controller flies them with
        the failure configuration known in advance. Anything else stops the loop at each detection: a
        re-plan (paper, px4) or a report to a Python controller (which is told of every failure so)."""
        fails = self.failure_list
        return self.detect != "residual" and all(f.kind == "total" and f.t_s == self.at_s for f in fails)

    @property
    def failure_list(self) -> tuple[Failure, ...]:
        """Every failure of the flight (:class:`~hexfail_mj.analysis.failures.Failure`, sorted by time)."""
        return failure_list(self.failed, self.at_s, self.failures)

    @property
    def rotor_indices(self) -> tuple[int, ...]:
        """The failed motors as 0-based rotor indices (for arrays)."""
        return tuple(i - 1 for i in self.failed)

    @property
    def reference_s(self) -> float:
        """Where the metrics start [s]: the kill time, if it leaves two control periods of flight; else 0."""
        return reference_time(self.at_s, self.duration_s, self.steps_per_control * self.timestep_s)

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control update (the control rate snapped to a divisor of the physics rate)."""
        return int(round(1.0 / (self.control_rate_hz * self.timestep_s)))

    @property
    def steps_per_record(self) -> int:
        """Physics steps between two recorded samples (a multiple of :attr:`steps_per_control`)."""
        if self.record_rate_hz is None:
            return self.steps_per_control
        return int(round(1.0 / (self.record_rate_hz * self.timestep_s)))

    @property
    def land_start_s(self) -> float:
        """When a landing's descent starts [s]: ``land_after_s`` after the detection (the controller's
        switch), or after ``at_s`` for a healthy flight."""
        return self.at_s + (self.detect_delay_s if self.failed else 0.0) + self.land_after_s

    def record_bytes(self) -> int:
        """Memory the record needs [bytes]: per sample the pose, velocity, commanded and produced rotor
        speeds, the saturation flag, and the paper state computed from them at the end."""
        samples = int(round(self.duration_s / self.timestep_s)) // self.steps_per_record + 2
        return samples * (8 * (7 + 6 + 2 * self.airframe.n_rotors + 12) + 1)

    def validate(self) -> None:
        """Raise :class:`FlightConfigError` naming the first field outside its range."""
        for name in ("duration_s", "timestep_s", "control_rate_hz"):
            v = getattr(self, name)
            if not _finite(v) or v <= 0:
                raise FlightConfigError(name, v, "must be a finite number > 0")
        if 2.0 / self.control_rate_hz > self.duration_s:  # a slower controller never commands a second time
            raise FlightConfigError(
                "control_rate_hz",
                self.control_rate_hz,
                f"must be >= {2.0 / self.duration_s:g} Hz: two control periods within the {self.duration_s:g}-s flight",
            )
        last = self.duration_s - 2.0 / self.control_rate_hz  # two control samples after the kill
        if self.failed and (not _finite(self.at_s) or not 0 <= self.at_s <= last):
            raise FlightConfigError(
                "at_s",
                self.at_s,
                f"the kill must lie within the flight: 0 <= at_s <= {last:g} s (2 control periods before its end)",
            )
        if not _finite(self.at_s) or self.at_s < 0:
            raise FlightConfigError("at_s", self.at_s, "must be a finite number >= 0")
        for f in self.failures:
            if f.t_s > last:
                raise FlightConfigError(
                    "failures",
                    f"{f.motor}@{f.t_s:g}",
                    f"every failure must lie within the flight: time <= {last:g} s (2 control periods before its end)",
                )

        if not _finite(self.detect_delay_s) or self.detect_delay_s < 0:
            raise FlightConfigError("detect_delay_s", self.detect_delay_s, "must be a finite number >= 0")
        if self.lqr not in LQR_DESIGNS:
            raise FlightConfigError("lqr", self.lqr, f"must be one of {', '.join(LQR_DESIGNS)}")
        if self.lqr != "paper" and self.controller == "indi":
            raise FlightConfigError("lqr", self.lqr, "is the LQR's design; indi has no LQR (use lqr='paper')")
        if self.lqr != "paper" and not is_builtin(self.controller):
            raise FlightConfigError(
                "lqr", self.lqr, "is the gain of the built-in controllers (paper, px4, none), not of a Python one"
            )
        self._validate_rotors()
        self._validate_control_rate()
        if self.record_rate_hz is not None:
            ok = _finite(self.record_rate_hz) and 0 < self.record_rate_hz <= self.control_rate_hz * (1 + 1e-9)
            steps = 1.0 / (self.record_rate_hz * self.timestep_s) if ok else 0.0
            if not ok or abs(steps - round(steps)) > 1e-6 * steps or round(steps) % self.steps_per_control:
                raise FlightConfigError(
                    "record_rate_hz", self.record_rate_hz, f"must divide the control rate {self.control_rate_hz:g} Hz"
                )
        if self.integrator not in INTEGRATORS:
            raise FlightConfigError("integrator", self.integrator, f"must be one of {', '.join(INTEGRATORS)}")
        if len(self.disturbance_torque_nm) != 3 or not all(_finite(v) for v in self.disturbance_torque_nm):
            raise FlightConfigError("disturbance_torque_nm", self.disturbance_torque_nm, "must be 3 finite numbers")
        if len(self.x0) != 12 or not all(_finite(v) for v in self.x0):
            raise FlightConfigError("x0", self.x0, "must be 12 finite numbers")
        lowest = lowest_altitude_m(tuple(float(v) for v in self.x0))
        if not _finite(self.altitude_m) or self.altitude_m <= lowest:
            raise FlightConfigError(
                "altitude_m",
                self.altitude_m,
                f"must be above {lowest:.3f} m: below that, the start state (x0 about the setpoint) has a landing "
                "leg in the floor",
            )
        if self.altitude_m > MAX_ALTITUDE_M:
            raise FlightConfigError(
                "altitude_m",
                self.altitude_m,
                f"must be at most {MAX_ALTITUDE_M:g} m (higher than any multirotor flies)",
            )
        if self.px4_airmode not in AIRMODES:
            raise FlightConfigError("px4_airmode", self.px4_airmode, "must be 0, 1 or 2 (PX4's MC_AIRMODE)")
        if not isinstance(self.controller, str) or not (
            is_builtin(self.controller) or ":" in self.controller
        ):
            raise FlightConfigError(
                "controller",
                self.controller,
                f"must be one of {', '.join(BUILTIN)} or module:function",
            )
        self._validate_environment()
        limit = self.max_record_bytes if self.max_record_bytes is not None else _default_memory_limit()
        if self.record_bytes() > limit:
            raise FlightConfigError(
                "duration_s",
                self.duration_s,
                f"the record would need {self.record_bytes() / 2**30:.3g} GiB, over the limit of "
                f"{limit / 2**30:.3g} GiB (max_record_bytes); record less often (record_rate_hz) or fly shorter",
            )

    def _validate_rotors(self) -> None:
        """The airframe's rotor dynamics against the step and the design (part of :meth:`validate`)."""
        tau, J_r = self.airframe.motor_tau_s, self.airframe.J_r
        if 0 < tau < self.timestep_s:
            raise FlightConfigError(
                "motor_tau_s", tau, f"must be 0 (instant motors) or >= the step {self.timestep_s:g} s"
            )
        if J_r > 0 and tau == 0 and (not self.allow_unstable or self.lqr != "paper"):
            raise FlightConfigError(
                "J_r",
                J_r,
                "a rotor inertia needs a motor lag motor_tau_s > 0: with instant rotors the yaw counter torque "
                "(Eq 16) destabilises the sampled yaw loop (docs/method.md, erratum E17)",
            )

    def _validate_control_rate(self) -> None:
        """The control rate against the physics rate and the loop's design (part of :meth:`validate`): it
        divides the physics rate, the paper's sampled loop is stable at it, the actuator-aware LQR has a design."""
        physics_hz = 1.0 / self.timestep_s
        ratio = physics_hz / self.control_rate_hz
        if ratio < 1 - 1e-3 or abs(ratio - round(ratio)) > 1e-3 * ratio:  # 333.3 stands for 1000/3
            raise FlightConfigError(
                "control_rate_hz", self.control_rate_hz, f"must divide the physics rate {physics_hz:g} Hz"
            )
        rate = physics_hz / round(ratio)
        slowest = _slowest_stable_rate(self.airframe, physics_hz) if self.lqr == "paper" else 0.0
        if rate < slowest * (1 - 1e-9) and not self.allow_unstable and self.lqr == "paper":
            rho = _spectral_radius(self.airframe, rate)
            raise FlightConfigError(
                "control_rate_hz",
                self.control_rate_hz,
                f"the sampled loop of the paper's LQR is unstable at this rate (spectral radius {rho:.3f}); the "
                f"slowest stable rate dividing {physics_hz:g} Hz is {slowest:.4g} Hz (docs/method.md, 'sampled "
                "control')",
            )
        if self.lqr == "actuator":  # with paper, px4 or none (validate checked)
            try:
                lqr_gains(self.airframe, "actuator", 1.0 / (self.steps_per_control * self.timestep_s))  # the flight's
                # own design (prepare_flight's rate, bit for bit), kept for it
            except NotStabilizableError as e:
                raise FlightConfigError(
                    "control_rate_hz", self.control_rate_hz, f"the actuator-aware LQR has no design at this rate: {e}"
                ) from None

    def _validate_environment(self) -> None:
        """The landing, wind, turbulence, noise and seed fields."""
        if self.land:
            if not _finite(self.descent_rate_m_s) or not 0 < self.descent_rate_m_s <= MAX_DESCENT_M_S:
                raise FlightConfigError(
                    "descent_rate_m_s", self.descent_rate_m_s, f"must be in (0, {MAX_DESCENT_M_S:g}] m/s"
                )
            if not _finite(self.land_after_s) or self.land_after_s < 0:
                raise FlightConfigError("land_after_s", self.land_after_s, "must be a finite number >= 0")
            if self.land_start_s >= self.duration_s:
                raise FlightConfigError(
                    "duration_s",
                    self.duration_s,
                    f"the landing starts at {self.land_start_s:g} s (kill + detection + land_after_s): the flight "
                    f"must last longer (a descent from {self.altitude_m:g} m needs about "
                    f"{landing_duration_s(self):.3g} s)",
                )
        if len(self.wind_ned_m_s) != 3 or not all(_finite(v) for v in self.wind_ned_m_s):
            raise FlightConfigError("wind_ned_m_s", self.wind_ned_m_s, "must be 3 finite numbers (m/s, NED)")
        if math.hypot(*self.wind_ned_m_s) > MAX_WIND_M_S:
            raise FlightConfigError(
                "wind_ned_m_s",
                self.wind_ned_m_s,
                f"must be at most {MAX_WIND_M_S:g} m/s (a storm; no multirotor flies)",
            )
        if self.turbulence is not None and self.turbulence not in TURBULENCE_W20_KT:
            raise FlightConfigError("turbulence", self.turbulence, f"must be one of {', '.join(TURBULENCE_W20_KT)}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**63:
            raise FlightConfigError("seed", self.seed, "must be an integer >= 0")
        if self.noise is not None:
            try:
                self.noise.check(self.control_rate_hz)
            except NoiseFileError as e:
                raise FlightConfigError("noise", "(model)", str(e)) from None


#: The fastest descent accepted [m/s] and the strongest mean wind [m/s].
MAX_DESCENT_M_S = 5.0
MAX_WIND_M_S = 30.0


def landing_duration_s(cfg: FlightConfig) -> float:
    """A flight length that lets a landing finish [s]: its start, the descent from the altitude
    at the descent rate twice over (the regulator's lag, a slow vehicle), and 3 s (``duration_s``
    itself when the landing's fields are out of range: validate() names them)."""
    v, start, h = cfg.descent_rate_m_s, cfg.land_start_s, cfg.altitude_m
    if not (_finite(v) and v > 0 and _finite(start) and _finite(h) and abs(h) <= MAX_ALTITUDE_M):
        return cfg.duration_s
    return cfg.land_start_s + 2.0 * cfg.altitude_m / cfg.descent_rate_m_s + 3.0


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _default_memory_limit() -> int:
    """Half of this machine's physical memory [bytes] (8 GiB where it cannot be read)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


@functools.lru_cache(maxsize=32)
def _slowest_stable_rate(p: Airframe, physics_hz: float) -> float:
    return slowest_stable_rate(design_lqr(p=p).K, p, physics_hz)


def _spectral_radius(p: Airframe, rate_hz: float) -> float:
    return sampled_spectral_radius(design_lqr(p=p).K, p, rate_hz)


@functools.lru_cache(maxsize=32)
def lowest_altitude_m(x0: tuple[float, ...]) -> float:
    """The altitude at which the start state (offset x0 from the hover, paper state) touches the floor [m].

    The landing legs' collision spheres of the MJCF at the start attitude and
    height: a setpoint must lie above this for the flight to start in the air.
    """
    model = load_model()
    data = mujoco.MjData(model)
    x = np.asarray(x0, dtype=float).copy()
    x[2] -= 2.0  # a hover 2 m up, then measure the lowest collision point
    data.qpos[:7], data.qvel[:6] = mujoco_state(x)
    mujoco.mj_kinematics(model, data)
    legs = [g for g in range(model.ngeom) if model.geom_contype[g] and model.geom_bodyid[g] != 0]
    lowest = min(data.geom_xpos[g, 2] - model.geom_size[g, 0] for g in legs)
    return 2.0 - float(lowest)


@dataclasses.dataclass(frozen=True)
class FlightRecord:
    """Everything a flight produced, sampled every ``config.steps_per_record`` physics steps.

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
    acc : ndarray (ACC_SIZE,)
        The flight's metrics as reduced in the loop at the control rate, from
        the reference time (:mod:`hexfail_mj.core.reduce`); read by
        :func:`hexfail_mj.results.metrics.flight_metrics`.
    loop_wall_s : float
        Wall time of the stepping loop alone [s] (set-up and record excluded).
    failures : tuple of Failure
        What happened to the motors (``config.failure_list``).
    detections : tuple of dict
        What the controller learnt, in order: ``{"t_s", "motors",
        "effectiveness", "kinds", "delay_s"}`` (delay None: a false alarm).
    clipped_commands : int or None
        A Python controller's rotor commands outside [0, omega_max], clipped (control steps x
        rotors); None for a compiled controller.
    controller_input : {"estimate", "true state"}
        What the controller read (a Python one: its ``x``): the estimator's state (a sensor model on)
        or the true state.
    controller_imu : bool or None
        Whether a Python controller's command took the IMU sample (its parameter ``imu``).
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
    acc: np.ndarray = dataclasses.field(default_factory=lambda: new_accumulators(1)[0], compare=False)
    loop_wall_s: float = dataclasses.field(default=0.0, compare=False)
    failures: tuple = ()
    detections: tuple = ()
    touchdown: np.ndarray | None = dataclasses.field(default=None, compare=False)
    clipped_commands: int | None = None
    controller_input: str = "true state"
    controller_imu: bool | None = None

    def setpoint_at(self, t_s) -> np.ndarray:
        """The setpoint (NED, heading) the controller flew to at time(s) ``t_s``: the hover, or during
        a landing its descending altitude (:func:`hexfail_mj.core.landing.setpoint_now`)."""
        t = np.asarray(t_s, dtype=float)
        sp = np.broadcast_to(self.setpoint, t.shape + (4,)).copy()
        cfg = self.config
        if cfg.land:
            start = round(cfg.land_start_s / cfg.timestep_s) * cfg.timestep_s
            sp[..., 2] += cfg.descent_rate_m_s * np.maximum(0.0, t - start)
        return sp

    @property
    def kill_s(self) -> float:
        """The kill time as flown [s]: ``at_s`` on the physics step grid."""
        return round(self.config.at_s / self.config.timestep_s) * self.config.timestep_s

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


def hover_setpoint(altitude_m: float) -> np.ndarray:
    """The hover a flight holds at ``altitude_m``: (x, y, z) NED [m] and heading psi [rad]."""
    return np.array([0.0, 0.0, -altitude_m, 0.0])


def failure_events(failed, kill_step: int, switch_step: int, config: int = 1) -> list[tuple[int, int, int, int]]:
    """The core's events of a failure: each motor dies at kill_step, the controller switches at switch_step."""
    if not failed:
        return []
    return [(kill_step, KILL, int(i), 0) for i in failed] + [(switch_step, SWITCH, 0, config)]


def _switch_text(cfg: FlightConfig, failure: Controller) -> str:
    """What the controller switched to, for the record's events."""
    if cfg.controller == "paper":
        return f"{failure.trim.yaw} trim, {failure.allocation.kind}"
    if cfg.controller == "px4":
        return f"PX4 allocation without motor(s) {','.join(str(i) for i in cfg.failed)}"
    if cfg.controller == "indi":
        yaw = "yaw kept" if failure.trim.yaw == "balanced" else "yaw given up"
        return f"INDI without motor(s) {','.join(str(i) for i in cfg.failed)}, {yaw}"
    return f"{cfg.controller} configured for motor(s) {','.join(str(i) for i in cfg.failed)}"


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
        Gain; by default the healthy LQR of Section 5.1 for ``cfg.airframe``.
    model : MjModel, optional
        A model from :func:`hexfail_mj.sim.model.load_model` for ``cfg.airframe``
        (a fresh one is loaded otherwise; the kill modifies it).
    """
    fs = prepare_flight(cfg, K, model)
    t0 = time.perf_counter()
    if is_builtin(cfg.controller):  # compiled: paper, px4, none, indi
        announce_compile(run_span, like=fs.tail[1])
        head = (fs.model._address, fs.data._address, fs.split)
        with timers_off():
            j, reason, steps = fly_loop(*head, fs.n_steps, *fs.tail)
            while reason == NEEDS_PLAN:  # a detection: plan, then resume at the same step
                fs.replan(steps)
                j, reason, steps = fly_span(*head, steps, fs.n_steps + 1, fs.n_steps, j, *fs.tail)
    else:
        from .external import fly_external

        make = load_controller(cfg.controller)
        if getattr(make, "batched", False):  # the batched form, as one run (sim/user_batch.py)
            from .user_batch import BatchedController

            make = BatchedController(make, cfg.controller, cfg.airframe)
        j, reason, steps, user = fly_external(fs, make)
        fs.clipped_commands, fs.controller_imu = user.clipped, user.imu
    return finish_flight(fs, j, reason, steps, time.perf_counter() - t0)


@dataclasses.dataclass
class FlightSetup:
    """A flight ready to fly (:func:`prepare_flight`): MuJoCo's model and data, the compiled loop's
    arguments from the controller tables on (``tail``), and what the record needs afterwards."""

    cfg: FlightConfig
    model: mujoco.MjModel
    data: mujoco.MjData
    split: bool
    n_steps: int
    kill_step: int
    switch_step: int
    setpoint: np.ndarray
    failure: Controller
    tail: tuple
    failures: tuple = ()
    planner: Planner | None = None
    plans: list = dataclasses.field(default_factory=list)
    detections: list = dataclasses.field(default_factory=list)
    external: bool = False
    reports: list = dataclasses.field(default_factory=list)
    clipped_commands: int | None = None
    controller_imu: bool | None = None

    @property
    def general(self) -> bool:
        """The flight stops for each detection (partial, stuck or sequential failures, the residual
        detector; every failure for a Python controller, which is told of it)."""
        return not self.cfg.simple_failures or self.external

    def replan(self, k: int) -> None:
        """Plan run 0 at step k (the loop returned NEEDS_PLAN there): a new row of the tables in ``tail``."""
        cfg, runs = self.cfg, self.tail[2]
        tab, c, found = self.planner.plan(0, k, runs, self.tail[0], self.failures, cfg.detect, cfg.detect_delay_s)
        self.tail = (tab,) + self.tail[1:]
        self.plans.append((k, c))
        self.detections.append(found)


def prepare_flight(
    cfg: FlightConfig, K: np.ndarray | None = None, model: mujoco.MjModel | None = None, external: bool = False
) -> FlightSetup:
    """Everything :func:`fly` sets up before its loop; ``external``: the command comes from Python (kind
    EXTERNAL, :func:`hexfail_mj.core.loops.fly_span` one control period at a time)."""
    cfg.validate()
    p = cfg.airframe
    n = p.n_rotors
    K_omega = None
    if K is None:
        K, K_omega = lqr_gains(p, cfg.lqr, 1.0 / (cfg.steps_per_control * cfg.timestep_s))
    elif cfg.lqr != "paper":
        raise FlightConfigError("K", "(given)", f"a given gain replaces the design: lqr must be paper, not {cfg.lqr!r}")
    elif not cfg.allow_unstable:  # validate() checked the default gain; check the one given
        rate = 1.0 / (cfg.steps_per_control * cfg.timestep_s)
        rho = sampled_spectral_radius(np.asarray(K, dtype=float), p, rate)
        if rho >= 1.0:
            raise FlightConfigError(
                "K",
                "(given)",
                f"the sampled loop of this gain is unstable at {rate:.4g} Hz (spectral radius {rho:.3f})",
            )
    model = model if model is not None else load_model(p)
    model.opt.timestep = cfg.timestep_s
    model.opt.integrator = INTEGRATORS[cfg.integrator]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    setpoint = hover_setpoint(cfg.altitude_m)
    x_start = np.asarray(cfg.x0, dtype=float).copy()
    x_start[2] += setpoint[2]
    data.qpos[:7], data.qvel[:6] = mujoco_state(x_start)

    planner = Planner(p, K, setpoint, cfg.yaw_policy, cfg.position_frame, cfg.timestep_s)
    healthy = planner.controller((), np.ones(n), {})
    dt = cfg.timestep_s
    every = cfg.steps_per_control
    n_steps = int(round(cfg.duration_s / dt))
    failures = cfg.failure_list
    kill_step = int(round(cfg.at_s / dt))
    switch_step = min(n_steps + 1, round((cfg.at_s + cfg.detect_delay_s) / dt))  # after the end: never
    detect = cfg.detect if switches(cfg.controller) else "none"  # 'none' never learns of a failure
    if detect == "none":
        switch_step = n_steps + 1
    # Total losses at one time, learnt by the oracle (or never), for a compiled controller: the failure
    # configuration is known in advance (a SWITCH event to row 1). Otherwise the loop stops for each
    # detection: a plan (the paper's controller), a report (a Python one, kind EXTERNAL).
    external = external or not is_builtin(cfg.controller)
    general = not cfg.simple_failures or external
    if general:
        events = core_events(failures, dt, n_steps, detect, cfg.detect_delay_s)
        configs, failure = [healthy], healthy
    else:
        failure = healthy if not cfg.failed else planner.controller(cfg.rotor_indices, np.ones(n), {})
        events, configs = failure_events(cfg.rotor_indices, kill_step, switch_step), [healthy, failure]
    land_step = int(round(cfg.land_start_s / dt)) if cfg.land else None
    env = Environment(land_step, cfg.descent_rate_m_s, cfg.wind_ned_m_s, cfg.turbulence, cfg.seed)
    spec = RunSpec(events, cfg.disturbance_torque_nm, detect == "residual", env, cfg.reference_s)
    pl, runs, me = core_inputs(p, dt, every, healthy.omega_r_bar**2, [spec], setpoint, cfg.duration_s,
                               cfg.altitude_m, cfg.noise, cfg.ground_effect)  # fmt: skip
    S = n_steps // cfg.steps_per_record + 2
    rec = Record(
        cfg.steps_per_record,
        *(np.empty((S, w)) for w in (7, 6, n, n)),
        np.empty(S, dtype=np.bool_),
    )
    tab = controller_tables("external" if external else cfg.controller, configs, p,
                            cfg.px4_airmode, K_omega, 1.0 / (every * dt))  # fmt: skip
    pl = with_features(pl, tab, runs)
    tail = (
        tab, pl, runs, me, rec, data.qpos, data.qvel, data.ctrl, data.qfrc_applied[free_joint_dofs(model)],
        model.actuator_ctrlrange,
        rotor_ids(model, n), data.sensordata, contact_sensors(model),
    )  # fmt: skip
    return FlightSetup(cfg, model, data, cfg.integrator == "euler", n_steps, kill_step, switch_step, setpoint,
                       failure, tail, failures, planner, external=external)  # fmt: skip


def finish_flight(fs: FlightSetup, j: int, reason: int, steps: int, loop_wall_s: float = 0.0) -> FlightRecord:
    """The record of a flight flown from :func:`prepare_flight` (``j`` rows, ended for ``reason`` after ``steps``)."""
    cfg, data, setpoint, failure = fs.cfg, fs.data, fs.setpoint, fs.failure
    kill_step, switch_step, dt, n = fs.kill_step, fs.switch_step, cfg.timestep_s, cfg.airframe.n_rotors
    runs, me, rec = fs.tail[2], fs.tail[3], fs.tail[4]
    land_step = int(round(cfg.land_start_s / dt)) if cfg.land else None
    if any(data.warning[w].number for w in DIVERGENCE_WARNINGS):
        reason = END_REASONS.index("diverged")  # MuJoCo reset the state mid-flight: nothing after it is physics
    end_reason = END_REASONS[reason]
    t_s = np.arange(j) * (cfg.steps_per_record * dt)
    if reason:
        t_s[-1] = data.time
    events = []
    if not fs.general:  # the configuration known in advance
        if cfg.failed and kill_step <= steps:
            events.append((kill_step * dt, "kill", ",".join(str(i) for i in cfg.failed)))
        if cfg.failed and switch_step <= steps:
            events.append((switch_step * dt, "switch", _switch_text(cfg, failure)))
            m = list(cfg.failed)
            fs.detections.append(
                {"t_s": round(switch_step * dt, 9), "motors": m, "effectiveness": [0.0] * len(m),
                 "kinds": ["total"] * len(m), "delay_s": round((switch_step - kill_step) * dt, 9)}
            )  # fmt: skip
    else:
        for t_f in sorted({f.t_s for f in fs.failures}):
            k_f = int(round(t_f / dt))
            if k_f <= steps:
                events.append((k_f * dt, "kill", ",".join(_item(f) for f in fs.failures if f.t_s == t_f)))
        for k_plan, c in fs.plans:
            text = f"{c.trim.yaw} trim, {c.allocation.kind}"
            if cfg.controller == "px4":
                text = f"PX4 allocation without motor(s) {','.join(str(i + 1) for i in c.trim.failed) or 'none'}"
            events.append((k_plan * dt, "switch", text))
        for k_told, report in fs.reports:  # a Python controller told of the detector's report
            told = ",".join(f"{m}:{k if k != 'partial' else f'{e:.3g}'}"
                            for m, e, k in zip(report, report.effectiveness, report.kinds, strict=True))  # fmt: skip
            events.append((k_told * dt, "switch", f"{cfg.controller} told of motor(s) {told or 'none'}"))
        events.sort(key=lambda e: e[0])
        if fs.plans:
            failure = fs.plans[-1][1]
    if cfg.land and land_step <= steps:
        events.append((land_step * dt, "land", f"descent at {cfg.descent_rate_m_s:g} m/s"))
    if cfg.land and runs.td_step[0] <= steps:
        events.append((runs.td_step[0] * dt, "touchdown", f"{runs.td[0, 1]:.2f} m/s"))
    if reason:
        events.append((steps * dt, end_reason, ""))
    return FlightRecord(
        config=cfg,
        t_s=t_s,
        x=paper_states(rec.q[:j], rec.v[:j]),
        qpos=rec.q[:j],
        omega_cmd=rec.cmd[:j],
        omega=rec.omega[:j],
        saturated=rec.sat[:j],
        events=tuple(events),
        end_reason=end_reason,
        setpoint=setpoint,
        active_rotors_after=failure.omega_r_bar > 0
        if cfg.controller == "paper"
        else ~np.isin(np.arange(n), cfg.rotor_indices),
        acc=me.acc[0].copy(),
        loop_wall_s=loop_wall_s,
        failures=fs.failures,
        detections=tuple(fs.detections),
        touchdown=runs.td[0].copy() if cfg.land else None,
        clipped_commands=fs.clipped_commands,
        controller_input="estimate" if fs.tail[1].sensors.on else "true state",
        controller_imu=fs.controller_imu,
    )


def _item(f: Failure) -> str:
    """A failure as the event detail shows it: "1" (total), "2:0.6", "4:stuck"."""
    return str(f.motor) + {"total": "", "partial": f":{f.effectiveness:g}", "stuck": ":stuck"}[f.kind]
