"""Many flights at once in MuJoCo's batch, flown by the compiled core.

Every run of a campaign is a simulation of one persistent ``mjBatch``
(:mod:`.mjbatch`). MuJoCo's threads fly each run a chunk of steps at a time
with :func:`hexfail_mj.core.batch_span.batch_span`: the loop of a single
:func:`~hexfail_mj.sim.flight.fly` (the same control step, plant terms and
``mj_step``) in the run's own ``mjData``, folding each sample into the run's
metrics (:mod:`hexfail_mj.core.reduce`, as ``flight_metrics`` does). Python
runs only between chunks: progress, Ctrl-C, and the re-plans some runs ask for.
Each run may have its own plant mass and inertia (the controller keeps the
nominal model, as a real one would) and its own disturbance torque.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numba
import numpy as np

from ..analysis.actuator_lqr import lqr_gains
from ..analysis.airframe import PAPER
from ..analysis.controller import make_controller
from ..analysis.failures import parse_detector
from ..analysis.motors import rotor_indices
from ..controllers import controller_tables, is_builtin, switches
from ..core.batch_span import DATA_FIELDS, NOT_RUN, Chunk, batch_span, batch_span_address, pack_chunk
from ..core.controllers import EXTERNAL
from ..core.jit import CACHE_DIR, announce_compile
from ..core.libmujoco import timers_off
from ..core.loops import NEEDS_PLAN, Record
from ..core.reduce import reference_time
from .environment import Environment
from .flight import DIVERGENCE_WARNINGS, END_REASONS, contact_sensors, failure_events, hover_setpoint
from .frames import mujoco_state
from .mjbatch import CBatch, data_offsets
from .model import BODY, free_joint_dofs, load_model, rotor_ids
from .replan import Planner, core_events, failure_list, take_detection
from .runs import RunSpec, core_inputs, with_features

__all__ = ["Scenario", "Conditions", "BatchResult", "run_batch"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One run: failed motors (numbers 1..6), kill time [s], initial offset (paper state about the
    hover), plant mass and inertia scaling, constant body torque (FRD) [N m]; whether it lands,
    its mean wind (NED) [m/s], turbulence level and random seed (:mod:`hexfail_mj.sim.environment`);
    ``failures``: the general failure specification (:class:`~hexfail_mj.analysis.failures.Failure`,
    partial, stuck, sequential), empty for total losses of ``failed`` at ``at_s``; ``spec``: the
    campaign set it was drawn from, when that is not a plain set of total losses (``"2:0.6"``);
    ``detect``: the run's detection model (``"oracle:0.02"``, ``"residual"``, ``"none"``; "": the batch's)."""

    failed: tuple[int, ...]
    at_s: float
    x0: tuple[float, ...]
    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    land: bool = False
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str | None = None
    seed: int = 0
    failures: tuple = ()
    spec: str = ""
    detect: str = ""

    @property
    def failure_list(self) -> tuple:
        """Every failure of the run, sorted by time."""
        return failure_list(self.failed, self.at_s, self.failures)


@dataclasses.dataclass(frozen=True)
class Conditions:
    """What every run of a batch shares beyond the paper's model: the landing's descent rate [m/s]
    and start after the detection [s], the sensor model (None: the true state), the ground effect."""

    descent_rate_m_s: float = 0.5
    land_after_s: float = 1.0
    noise: object = None
    ground_effect: bool = False


@dataclasses.dataclass
class BatchResult:
    """Per run: the metric accumulators (a row of :mod:`hexfail_mj.core.reduce`) and the end
    reason; ``done``: runs that ended (crashed or ran their full duration); ``interrupted``:
    Ctrl-C stopped the batch; ``physics_share``: the share of the wall time spent inside MuJoCo's
    batch calls, which fly the runs (physics and the compiled control step)."""

    acc: np.ndarray
    reasons: list
    wall_s: float
    done: np.ndarray
    interrupted: bool
    setpoint: np.ndarray
    period_s: float
    duration_s: float
    physics_share: float = 0.0  # share of the wall time inside MuJoCo's batch calls (physics and control)
    detections: list = dataclasses.field(default_factory=list)
    touchdown: np.ndarray | None = None
    clipped_commands: np.ndarray | None = None  # a Python controller's: control steps whose command was clipped

    @property
    def simulated_s(self) -> float:
        """Simulated time flown by all runs together [s] (up to where each stopped)."""
        from ..core.reduce import LAST_T

        return float(self.acc[:, LAST_T].sum())

    @property
    def metrics(self) -> list[dict]:
        """Each run's metrics (:func:`hexfail_mj.results.metrics.metrics_from_accumulators`)."""
        from ..results.metrics import metrics_from_accumulators

        return [metrics_from_accumulators(self.acc[i], self.setpoint, self.period_s) for i in range(len(self.reasons))]


#: Steps of each run per call of MuJoCo's batch (between two progress reports; where Ctrl-C takes effect).
CHUNK_STEPS = 200


class _Engine:
    """Every run of a campaign in one persistent ``mjBatch`` (:class:`~.mjbatch.CBatch`).

    Each call (:meth:`advance`) flies every live run up to the next chunk's end
    on MuJoCo's threads, :func:`~hexfail_mj.core.batch_span.batch_span` in each
    run's own ``mjData``: the compiled control step and MuJoCo's step without
    Python in between. A run that stops for a plan is planned in Python after
    the call and goes on from that step in the next one.
    """

    def __init__(self, model, scenarios, setpoint, threads: int, shared):
        tab, pl, runs, me, n_steps, self.planner, self.models = shared
        n = len(scenarios)
        self.failures = [s.failure_list for s in scenarios]
        self.detections: list[list] = [[] for _ in range(n)]
        self.batch = batch = CBatch(model, n, threads)
        body = model.body(BODY).id
        if any(s.mass_scale != 1.0 or s.inertia_scale != (1.0, 1.0, 1.0) for s in scenarios):
            mass, inertia = batch.expand("body_mass"), batch.expand("body_inertia").reshape(n, model.nbody, 3)
            mass[:, body] *= np.array([s.mass_scale for s in scenarios])
            inertia[:, body] *= np.array([s.inertia_scale for s in scenarios])
            batch.set_const()
        batch.reset(np.full(n, model.key("hover").id), mujoco.mjtStage.mjSTAGE_NONE.value)
        for i, s in enumerate(scenarios):
            x = np.asarray(s.x0, dtype=float).copy()
            x[2] += setpoint[2]
            batch.qpos[i, :7], batch.qvel[i, :6] = mujoco_state(x)
        batch.forward(mujoco.mjtStage.mjSTAGE_ACC.value)
        nu = model.nu
        offsets = data_offsets(model, DATA_FIELDS)
        self.chunk = Chunk(
            check=0, k1=0, n_steps=n_steps, split=True,
            offsets=np.array([offsets[f] for f in DATA_FIELDS], dtype=np.int64),
            sizes=np.array([model.nq, model.nv, nu, model.nsensordata, free_joint_dofs(model).start], dtype=np.int64),
            tab=tab, pl=pl, runs=runs, me=me, rec=_no_record(runs.omega.shape[1]),
            # A dead motor's thrust is zero because the core commands it zero (the alive mask); the run's own
            # ctrlrange rows record the kill as a single flight's model does.
            ctrlrange=np.repeat(model.actuator_ctrlrange[None].copy(), n, axis=0),
            act=rotor_ids(model), contact_sensors=contact_sensors(model),
            k=np.zeros(n, dtype=np.int64), reason=np.zeros(n, dtype=np.int64), done=np.zeros(n, dtype=np.bool_),
        )  # fmt: skip
        self.type = numba.typeof(self.chunk)
        self.func = None  # batch_span's address, resolved at the first chunk
        self._packed = None  # (tables, words) of the last call
        self.external = tab.kind == EXTERNAL  # a Python controller: detections are taken, not planned
        self.changed_s = np.full(n, np.nan)  # when each run's detector last reported (NaN: told already)
        self.engine_s = 0.0  # wall time inside MuJoCo's batch calls

    def advance(self, k1: int, plan_again: bool = False) -> np.ndarray:
        """Fly every live run up to step k1 (exclusive); plan the runs that stopped for one; returns the
        ids of the runs flown. ``plan_again``: fly the planned runs on to k1 too, until none stops (a
        Python controller's campaign: every run at k1 before the next command)."""
        live = np.flatnonzero(~self.chunk.done).astype(np.int32)
        ids = live
        while ids.size:
            planned = self._apply(k1, ids)
            if not plan_again:
                break
            ids = planned
        return live

    def _words(self, c: Chunk) -> np.ndarray:
        """The packed chunk (packed again only when its tables changed: a re-plan; else k1 rewritten)."""
        if self._packed is None or self._packed[0] is not c.tab:
            self._packed = (c.tab, pack_chunk(c, self.type))
        words = self._packed[1]
        words[1] = c.k1  # Chunk's second field
        return words

    def _apply(self, k1: int, live) -> np.ndarray:
        """One call of MuJoCo's batch on runs ``live`` up to k1; returns the runs it planned."""
        c = self.chunk = self.chunk._replace(k1=k1)
        if self.func is None:
            self.func = batch_span_address(c)
        words = self._words(c)
        c.reason[live] = NOT_RUN
        t = time.perf_counter()
        failed = self.batch.apply(self.func, live, words.ctypes.data)
        self.engine_s += time.perf_counter() - t
        if failed:  # MuJoCo raised an error in these runs (it restored their state): they end, diverged
            c.done[failed] = True
            c.reason[failed] = END_REASONS.index("diverged")
        idle = live[c.reason[live] == NOT_RUN]
        if idle.size == live.size:
            raise RuntimeError(
                f"the compiled batch_span in {CACHE_DIR} was made for other argument types (a change outside "
                "hexfail_mj/core/); delete that folder to compile it again"
            )
        if idle.size:  # the compiled loop raised (numba printed why): these runs stopped somewhere in the chunk
            raise RuntimeError(f"the compiled loop failed in runs {', '.join(str(i) for i in idle[:10])}")
        planned = live[c.reason[live] == NEEDS_PLAN]
        for i in planned:
            k = int(c.k[i])
            if self.external:  # a Python controller is told, not re-planned (sim/external.py's Spans)
                found = take_detection(int(i), k, c.runs, self.failures[i], *self.models[i], self.planner.dt)[3]
                self.changed_s[i] = round(k * self.planner.dt, 9)
            else:
                tab, _, found = self.planner.plan(int(i), k, c.runs, c.tab, self.failures[i], *self.models[i])
                self.chunk = c = c._replace(tab=tab)
            self.detections[i].append(found)
        return planned


def _no_record(n: int) -> Record:
    """A record without rows: a campaign's runs keep only their metrics."""
    rows = (np.zeros((0, 7)), np.zeros((0, 6)), np.zeros((0, n)), np.zeros((0, n)), np.zeros(0, dtype=np.bool_))
    return Record(1, *rows)


def _fly(engine: _Engine, n_steps: int, progress) -> tuple[float, bool]:
    """Fly every run to its end, CHUNK_STEPS at a time; between chunks report the progress, and stop
    at the chunk's end on Ctrl-C (or a KeyboardInterrupt from ``progress``). Returns (wall time [s],
    interrupted)."""
    t0 = time.perf_counter()
    k1 = 0
    try:
        while True:
            k1 = min(k1 + CHUNK_STEPS, n_steps + 1)
            if engine.advance(k1).size == 0:
                break
            if progress is not None:
                progress(min(1.0, k1 / max(1, n_steps)))
    except KeyboardInterrupt:  # Ctrl-C, or the progress callback: keep what flew
        return time.perf_counter() - t0, True
    return time.perf_counter() - t0, False


def run_batch(
    scenarios,
    duration_s=10.0,
    threads=0,
    p=None,
    progress=None,
    altitude_m=2.0,
    detect_delay_s=0.0,
    detect="oracle",
    controller="paper",
    px4_airmode=0,
    conditions: Conditions | None = None,
    lqr: str = "paper",
    first_run: int = 0,
) -> BatchResult:
    """Fly all scenarios with the compiled core in MuJoCo's batch, on ``threads`` threads (0: all cores).

    Every run is a simulation of one persistent batch; MuJoCo's threads fly
    the runs CHUNK_STEPS steps at a time, each run in compiled code that
    alternates the control step and ``mj_step`` without returning to Python.
    A run's result does not depend on the thread that flies it.

    The controller is the paper's (healthy LQR gain, re-trim and allocation
    per failure set, heading-frame position error), or another built-in one
    (``controller``: ``px4`` with ``px4_airmode``, ``none``; see
    :mod:`hexfail_mj.controllers`) on the same draws; the physics that of
    :func:`hexfail_mj.sim.flight.fly` with Euler at 1 ms and control at 1 kHz.
    Metrics count from each run's kill time ``at_s`` (a healthy run's too,
    when it lies within the flight; from the start otherwise), as a single
    flight's do. ``progress(fraction)`` is called now and then, from the
    calling thread; a KeyboardInterrupt it raises (or Ctrl-C) stops the
    campaign, which then returns what had been flown with ``interrupted`` set.
    ``detect``: what the controller learns of the failures (``oracle``, after
    ``detect_delay_s``; ``residual``; ``none``), as in a single flight; each
    run's detections are in ``BatchResult.detections``.
    ``conditions`` (:class:`Conditions`) sets the landing, sensors and ground effect of the runs.
    ``lqr``: the gain's design, the paper's or the actuator-aware one
    (:mod:`hexfail_mj.analysis.actuator_lqr`, designed on the nominal ``p``), as in a single flight.
    ``controller`` may be a Python one (``indi``, ``module:function``, ``file.py:function``): the runs
    then fly one control period per batch call (:mod:`hexfail_mj.sim.user_batch`); ``first_run``, the
    campaign's id of the first scenario, numbers the runs its errors name.
    """
    p = p or PAPER
    N = len(scenarios)
    if N == 0:
        raise ValueError("run_batch: no scenarios to fly")
    if lqr != "paper" and controller == "indi":
        raise ValueError(f"lqr {lqr!r} is the LQR's design; indi has no LQR")
    model = load_model(p)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    dt = model.opt.timestep
    K, K_omega = lqr_gains(p, lqr, 1.0 / dt)  # control every physics step
    n_steps = int(round(duration_s / dt))
    setpoint = hover_setpoint(altitude_m)
    python = not is_builtin(controller)  # a Python controller (a user's; indi): one batch call per control period
    if python:
        from .user_batch import controller_factory

        ctl = controller_factory(controller, p, N, 1.0 / dt, first_run)  # ControllerError: one line
    planner = Planner(p, K, setpoint, dt=dt)
    healthy = planner.controller((), np.ones(p.n_rotors), {})
    models = [parse_detector(s.detect) if s.detect else (detect, detect_delay_s) for s in scenarios]
    if not switches(controller):  # 'none' never learns of a failure, whatever the detector
        models = [("none", d) for _, d in models]
    simple = (
        not python
        and all(m != "residual" for m, _ in models)
        and all(all(f.kind == "total" and f.t_s == s.at_s for f in s.failure_list) for s in scenarios)
    )  # a Python controller stops for each detection, to be told of it (as in fly)
    delays = [round(d / dt) if switches(controller) and m != "none" else n_steps + 1 for m, d in models]
    kill = [int(round(s.at_s / dt)) for s in scenarios]
    if simple:  # total losses at one time (every controller): the failure configurations known in advance
        configs, events = _known_configurations(scenarios, p, K, setpoint, healthy, kill, delays, n_steps)
    else:  # the loop stops for each plan
        configs = [healthy]
        events = [core_events(s.failure_list, dt, n_steps, m, d) for s, (m, d) in zip(scenarios, models, strict=True)]
    tab = controller_tables("external" if python else controller, configs, p, px4_airmode, K_omega, 1.0 / dt)
    cond = conditions or Conditions()
    specs = _run_specs(scenarios, events, models, cond, detect_delay_s, duration_s, dt)
    pl, runs, me = core_inputs(p, dt, 1, healthy.omega_r_bar**2, specs, setpoint, duration_s, altitude_m,
                               cond.noise, cond.ground_effect)  # fmt: skip
    pl = with_features(pl, tab, runs)
    shared = (tab, pl, runs, me, n_steps, planner, models)
    engine = _Engine(model, scenarios, setpoint, threads, shared)
    announce_compile(batch_span(pl.features))
    clipped = None
    with timers_off():
        if python:
            from .user_batch import fly_python

            wall, interrupted, clipped = fly_python(engine, ctl, n_steps, 1, dt, progress)
        else:
            wall, interrupted = _fly(engine, n_steps, progress)
    c = engine.chunk
    reason = c.reason.copy()
    reason[~c.done | (reason < 0)] = 0  # still flying (interrupted), or waiting for a plan
    blown = engine.batch.warning[:, list(DIVERGENCE_WARNINGS), 1].any(axis=1)  # MuJoCo reset these mid-flight
    reason[blown] = END_REASONS.index("diverged")
    return BatchResult(
        acc=me.acc,
        reasons=[END_REASONS[r] for r in reason],
        wall_s=wall,
        done=c.done.copy(),
        interrupted=interrupted,
        setpoint=setpoint,
        period_s=dt,
        duration_s=duration_s,
        physics_share=engine.engine_s / wall if wall > 0 else 0.0,
        detections=engine.detections if not simple else _known_switches(scenarios, kill, delays, n_steps, dt, me.acc),
        touchdown=runs.td,
        clipped_commands=clipped,
    )


def _known_configurations(scenarios, p, K, setpoint, healthy, kill, delays, n_steps: int):
    """Runs whose failures are total losses at one time: (configurations, events), the healthy one and one
    per distinct failure set (best effort where none holds), each run's kill at its step and its switch to
    its set's row ``delays`` steps later (never past the flight)."""
    configs, config_of = [healthy], {}
    for s in scenarios:
        if s.failed and s.failed not in config_of:
            config_of[s.failed] = len(configs)
            rotors = rotor_indices(s.failed, p.n_rotors)
            configs.append(make_controller(rotors, p, K=K, setpoint=setpoint, best_effort=True))
    events = [
        failure_events(rotor_indices(s.failed, p.n_rotors), k, min(n_steps + 1, k + ds), config_of.get(s.failed, 0))
        for s, k, ds in zip(scenarios, kill, delays, strict=True)
    ]
    return configs, events


def _run_specs(scenarios, events, models, cond: Conditions, detect_delay_s: float, duration_s: float, dt: float):
    """Each run's :class:`~hexfail_mj.sim.runs.RunSpec`: its events, body torque, detector, landing and
    weather, and the time its metrics count from."""
    specs = []
    for s, ev, (m, _) in zip(scenarios, events, models, strict=True):
        start = s.at_s + (detect_delay_s if s.failed else 0.0) + cond.land_after_s
        land_step = int(round(start / dt)) if s.land else None
        env = Environment(land_step, cond.descent_rate_m_s, s.wind_ned_m_s, s.turbulence, s.seed)
        specs.append(RunSpec(ev, s.torque_nm, m == "residual", env, reference_time(s.at_s, duration_s, dt)))
    return specs


def _known_switches(scenarios, kill, delays, n_steps: int, dt: float, acc) -> list[list[dict]]:
    """The oracle's detections of runs whose failure configuration was known in advance (a SWITCH event):
    one per run whose switch fell within what it flew."""
    from ..core.reduce import LAST_T

    out = []
    for i, (s, k, delay_steps) in enumerate(zip(scenarios, kill, delays, strict=True)):
        ks = k + delay_steps
        flown = s.failed and ks <= n_steps and acc[i, LAST_T] >= ks * dt - 1e-9
        out.append(
            [{"t_s": round(ks * dt, 9), "motors": list(s.failed), "effectiveness": [0.0] * len(s.failed),
              "kinds": ["total"] * len(s.failed), "delay_s": round(delay_steps * dt, 9)}] if flown else []
        )  # fmt: skip
    return out
