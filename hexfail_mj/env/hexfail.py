r"""``HexFail-v0``: the MuJoCo hexacopter with motor failures as a Gymnasium environment.

The environment drives the same compiled flight as ``fly`` (set-up by
:func:`hexfail_mj.sim.flight.prepare_flight`, stepped one control period per
``step`` by :func:`hexfail_mj.core.loops.fly_span`, the record by
:func:`~hexfail_mj.sim.flight.finish_flight`): plant terms, motors, failure
events, MuJoCo's step and metrics are those of every other flight; the agent
is the controller (kind EXTERNAL).

Observation (float64)
    The paper's state error :math:`\Delta x` (12: position error in the
    heading frame [m], roll, pitch, heading error wrapped to [-pi, pi) [rad],
    body velocity [m/s], body rates [rad/s]; as the paper's controller sees it:
    from the estimate under a sensor model, ``noise=``, else the true state)
    and, with ``observe_failures`` (default), what the detector has reported
    per motor (n: the loss 1 - eta of a motor reported lost or weakened, 1 for
    one reported stuck, 0 otherwise; the oracle ``detect_delay_s`` after each
    failure, the residual detector when it finds it, ``detect="none"`` never).
    ``info`` carries what a :mod:`hexfail_mj.controllers` controller is given:
    ``"x"`` (the state), ``"setpoint"``, ``"imu"`` (gyro, specific force, FRD)
    and ``"report"`` (the :class:`~hexfail_mj.controllers.Report`).
Action
    n normalised rotor thrust commands u in [0, 1] (six for Table 1's hexacopter): rotor i is
    commanded T_i = u_i b omega_max^2, i.e. Omega_i = omega_max sqrt(u_i) (clipped to [0, 1]).
    With ``controller=`` a built-in controller (``paper``, ``paper-actuator``, ``indi``, ``px4``,
    ``none``) flies, re-planning at each detection as in ``fly``, and the action is a residual on its
    command: du in [-1, 1]^n added to each rotor's thrust fraction, u_i + du_i
    (:func:`~hexfail_mj.core.paper_controller.add_residual`); zero actions fly ``fly``'s flight of that
    controller bit for bit.
Reward (per control step)
    :math:`-(|e_p| + 0.1 \sqrt{\phi^2 + \theta^2} + 0.01 |r|)\, \Delta t_c`
    (position error [m], tilt [rad], yaw rate [rad/s], control period [s]),
    and -100 once when the flight ends on the floor or upside down.
Episode
    ``duration_s`` of flight (truncated at its end); terminated by ground
    contact, attitude lost or a MuJoCo divergence. Each episode draws its
    failures from ``fail`` (a set such as ``"1,3,5"``, ``"none"``, ``"all"``
    for one set per symmetry class, a failure specification of any kind as
    :class:`~hexfail_mj.sim.flight.FlightConfig` takes it, ``"2:0.5"``,
    ``"4:stuck"``, ``"1@2,3@4"``, or a list of them) and, with
    ``offset_scale`` > 0, a random start offset around Section 5.1's, from the
    generator seeded by ``reset(seed=...)``.
Rendering
    ``render_mode="rgb_array"``: a frame of the flight so far, from the video
    renderer (:func:`hexfail_mj.viz.video.iter_frames`).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..analysis.airframe import PAPER, PAPER_X0, Airframe
from ..analysis.airframe_file import load_airframe
from ..cli import UsageError, parse_rotor_set
from ..core.loops import record
from ..core.state import wrap_angle
from ..sim.external import Spans
from ..sim.flight import DIVERGENCE_WARNINGS, END_REASONS, FlightConfig, finish_flight, prepare_flight

__all__ = ["HexFailEnv", "CRASH_PENALTY"]

#: Reward once at a crash (ground contact, attitude lost, divergence).
CRASH_PENALTY = -100.0


def failure_sets(fail, airframe) -> list:
    """The failure draws of a spec for ``airframe``: each a set of motor numbers (total losses at
    ``at_s``) or a failure specification string (partial, stuck, sequential). ``fail``: one item,
    ``"all"`` (one set per symmetry class), or a list of them."""
    items = [fail] if isinstance(fail, str) else list(fail)
    out: list = []
    for item in items:
        if isinstance(item, str) and item.strip().lower() == "all":
            from ..analysis.campaign_sets import representatives

            sets = representatives(airframe)
        elif isinstance(item, str) and any(c in item for c in ":@"):
            from ..analysis.failures import FailureSpecError, parse_failures

            try:
                parse_failures(item, 0.0, airframe.n_rotors)
            except FailureSpecError as e:
                raise ValueError(f"fail={item!r}: {e}") from None
            sets = [item.replace(" ", "")]
        else:
            try:
                n = airframe.n_rotors
                one = parse_rotor_set(item, n) if isinstance(item, str) else tuple(sorted(map(int, item)))
                sets = [one]
            except UsageError as e:
                raise ValueError(str(e).replace("--fail ", "fail=", 1)) from None
        out += [s for s in sets if s not in out]
    if not out:
        raise ValueError("fail: give at least one failure set")
    return out


def _failure_fields(draw) -> dict:
    """FlightConfig fields of one draw: a set of motors, or a failure specification."""
    return {"failures": draw} if isinstance(draw, str) else {"failed": draw}


class HexFailEnv(gym.Env):
    """The hexacopter with a motor failure per episode; see the module docstring.

    Parameters
    ----------
    fail : str or list
        Failure set(s) drawn per episode (motor numbers 1-6, ``--fail`` grammar).
    at_s, duration_s, detect_delay_s, control_rate_hz :
        As :class:`~hexfail_mj.sim.flight.FlightConfig` (kill time, episode length,
        detection delay, agent rate). FlightConfig refuses rates below 333.3 Hz,
        where the paper's LQR is unstable when sampled; an agent of its own may
        fly slower with ``allow_unstable=True``.
    observe_failures : bool
        Append the detected failure mask to the observation.
    offset_scale : float
        Spread of the random start offset (campaign's OFFSET_SIGMA units); 0: exactly Section 5.1's.
    controller : str, optional
        None (default): the agent is the controller. A built-in controller's name
        (:data:`hexfail_mj.controllers.BUILTIN`, ``paper-actuator``): it flies, and the action is a
        residual thrust fraction on its command (see the module docstring).
    render_mode : None or "rgb_array"
    **flight : further FlightConfig fields (airframe, integrator, ...).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        fail="1,3,5",
        at_s=2.0,
        duration_s=10.0,
        detect_delay_s=0.0,
        control_rate_hz=1000.0,
        observe_failures=True,
        offset_scale=0.0,
        render_mode=None,
        width=480,
        height=360,
        controller=None,
        **flight,
    ):
        airframe = flight.get("airframe", PAPER)
        if not isinstance(airframe, Airframe):
            airframe = load_airframe(airframe)  # AirframeFileError, a ValueError, for a bad name or file
            flight["airframe"] = airframe
        self.sets = failure_sets(fail, airframe)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not (math.isfinite(offset_scale) and offset_scale >= 0):
            raise ValueError(f"offset_scale must be a finite number >= 0, got {offset_scale!r}")
        if controller is not None:
            from ..controllers import ALIASES, BUILTIN, resolve

            if controller not in BUILTIN + tuple(ALIASES):
                raise ValueError(
                    f"controller={controller!r}: a built-in controller ({', '.join(BUILTIN + tuple(ALIASES))}) "
                    "whose command the action corrects, or None (the agent is the controller)"
                )
            if "controller" in flight or ("lqr" in flight and controller in ALIASES):
                raise ValueError(f"controller={controller!r}: give the controller once, not also in the flight")
            flight["controller"], flight["lqr"] = resolve(controller, flight.get("lqr", "paper"))
        self.residual = controller is not None
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.observe_failures = bool(observe_failures)
        self.offset_scale = float(offset_scale)
        self._base = dict(at_s=at_s, duration_s=duration_s, detect_delay_s=detect_delay_s,
                          control_rate_hz=control_rate_hz, **flight)  # fmt: skip
        for draw in self.sets:  # bad options fail here, not at a reset
            cfg = FlightConfig(**_failure_fields(draw), **self._base)
            cfg.validate()
        n = cfg.airframe.n_rotors
        self.n = n
        size = 12 + (n if self.observe_failures else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        low = -1.0 if self.residual else 0.0
        self.action_space = spaces.Box(low, 1.0, shape=(n,), dtype=np.float64)
        self._fs = None

    # ------------------------------------------------------------------ API

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        from ..sim.campaign import OFFSET_SIGMA

        failed = self.sets[int(self.np_random.integers(len(self.sets)))]
        x0 = np.array(PAPER_X0)
        if self.offset_scale > 0:
            x0 = x0 + self.offset_scale * OFFSET_SIGMA * self.np_random.standard_normal(12)
        cfg = FlightConfig(**_failure_fields(failed), x0=tuple(float(v) for v in x0), **self._base)
        self._fs = fs = prepare_flight(cfg, external=not self.residual)
        if self.residual:  # the built-in controller flies; the action is added to its command
            self._du = np.zeros(self.n)
            fs.tail = (fs.tail[0]._replace(residual=self._du),) + fs.tail[1:]
        self._spans = Spans(fs)
        self._k = 0
        self._period = cfg.steps_per_control * cfg.timestep_s
        return self._observe(), self._info()

    def step(self, action):
        if self._fs is None:
            raise RuntimeError("call reset() before step()")
        if self._spans.reason or self._k > self._fs.n_steps:
            raise RuntimeError("the episode has ended: call reset()")
        fs, spans = self._fs, self._spans
        if self.residual:
            self._du[:] = np.clip(np.asarray(action, dtype=float).reshape(self.n), -1.0, 1.0)
        else:
            u = np.clip(np.asarray(action, dtype=float).reshape(self.n), 0.0, 1.0)
            spans.command(fs.cfg.airframe.omega_max * np.sqrt(u))
        k1 = min(self._k + fs.cfg.steps_per_control, fs.n_steps + 1)
        spans.advance(self._k, k1)
        if any(fs.data.warning[w].number for w in DIVERGENCE_WARNINGS):
            spans.reason = END_REASONS.index("diverged")
        self._k = k1
        obs = self._observe()
        dx = obs[:12]
        reward = -(math.sqrt(dx[0] ** 2 + dx[1] ** 2 + dx[2] ** 2) + 0.1 * math.hypot(dx[3], dx[4]))
        reward = (reward - 0.01 * abs(dx[11])) * self._period
        terminated = bool(self._spans.reason)
        if terminated:
            reward += CRASH_PENALTY
        truncated = not terminated and self._k > fs.n_steps
        return obs, float(reward), terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array" or self._fs is None:
            return None
        from ..viz.video import iter_frames

        rec = self.record()
        frames = iter_frames(rec, self.width, self.height, times=[float(rec.t_s[-1])] if len(rec.t_s) else [0.0])
        try:
            return next(frames)[1].copy()
        finally:
            frames.close()

    # ------------------------------------------------------------- helpers

    def record(self):
        """The flight so far as a :class:`~hexfail_mj.sim.flight.FlightRecord` (for metrics, plots, videos)."""
        fs, spans = self._fs, self._spans
        j = spans.j
        if j == 0:  # nothing flown yet: the start state as the one row (the first span writes the same row)
            runs = fs.tail[2]
            record(0, runs.omega_cmd[0], runs.omega[0], runs.saturated[0], fs.tail[5], fs.tail[6], fs.tail[4])
            j = 1
        return finish_flight(fs, j, spans.reason, spans.steps if spans.reason else min(self._k, fs.n_steps))

    def _observe(self) -> np.ndarray:
        fs, spans = self._fs, self._spans
        tab = fs.tail[0]
        if not spans.reason and self._k <= fs.n_steps:
            spans.start(self._k)  # the events due now, the state, the sensors, the detector
        # after the end: the last span left the final state in runs.x
        x, R = spans.state, fs.tail[2].R[0]
        sp = tab.setpoint
        dx = x.copy()
        ex, ey = x[0] - sp[0], x[1] - sp[1]
        if tab.heading:
            h = 0.0 if spans.estimate else math.hypot(R[0, 0], R[1, 0])  # the estimate's heading under noise
            c, s = (R[0, 0] / h, -R[1, 0] / h) if h > 0 else (math.cos(x[5]), math.sin(x[5]))
            ex, ey = c * ex + s * ey, c * ey - s * ex
        dx[0], dx[1], dx[2] = ex, ey, x[2] - sp[2]
        dx[5] = wrap_angle(x[5] - sp[3])
        if not self.observe_failures:
            return dx
        report, mask = spans.report(), np.zeros(self.n)
        for m, eta, kind in zip(report, report.effectiveness, report.kinds, strict=True):
            mask[m - 1] = 1.0 if kind == "stuck" else 1.0 - eta
        return np.concatenate([dx, mask])

    def _info(self) -> dict:
        fs, spans = self._fs, self._spans
        report = spans.report()
        return {
            "t_s": self._k * fs.cfg.timestep_s,
            "failed": fs.cfg.failed,
            "detected": tuple(report),
            "report": report,
            "x": spans.state.copy(),
            "setpoint": spans.setpoint.copy(),
            "imu": spans.imu.copy(),
            "end_reason": END_REASONS[spans.reason] if spans.reason else None,
        }
