"""Many flights at once on ``mujoco.batch.Batch``, flown by the compiled core.

Every run of a campaign steps in one Batch (MuJoCo's thread pool, the GIL
released); between two ``Batch.step`` calls one compiled call
(:func:`hexfail_mj.core.loops.batch_control`) does the control step of
every live run (the same :func:`~hexfail_mj.core.step.control_step` as a
single :func:`~hexfail_mj.sim.flight.fly`) and folds its sample into the
run's metrics (:mod:`hexfail_mj.core.reduce`, as ``flight_metrics`` does).
Each run may have its own plant mass and inertia (the controller keeps the
nominal model, as a real one would) and its own disturbance torque.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import time

import mujoco
import numpy as np
from mujoco.batch import Batch

from ..analysis.controller import make_controller
from ..analysis.layout import PNPNPN
from ..analysis.lqr import design_lqr
from ..analysis.motors import rotor_indices
from ..analysis.params import HexParams
from ..core.jit import announce_compile
from ..core.loops import Measure, batch_control
from ..core.paper_controller import paper_tables
from ..core.plant import plant_constants
from ..core.reduce import new_accumulators, reduction_windows
from ..core.step import new_runs
from .flight import END_REASONS, contact_sensors, failure_events
from .frames import mujoco_state
from .model import load_model, rotor_ids

__all__ = ["Scenario", "BatchResult", "run_batch"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One run: failed motors (numbers 1..6), kill time [s], initial offset (paper state about the
    hover), plant mass and inertia scaling, constant body torque (FRD) [N m]."""

    failed: tuple[int, ...]
    at_s: float
    x0: tuple[float, ...]
    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclasses.dataclass
class BatchResult:
    """Per run: the metric accumulators (a row of :mod:`hexfail_mj.core.reduce`) and the end
    reason; ``done``: runs that ended (crashed or ran their full duration); ``interrupted``:
    Ctrl-C stopped the batch."""

    acc: np.ndarray
    reasons: list
    wall_s: float
    done: np.ndarray
    interrupted: bool
    setpoint: np.ndarray
    period_s: float
    duration_s: float

    @property
    def simulated_s(self) -> float:
        """Simulated time flown by all runs together [s] (up to where each stopped)."""
        from ..core.reduce import LAST_T

        return float(self.acc[:, LAST_T].sum())

    @property
    def metrics(self) -> list[dict]:
        """Each run's metrics (:func:`hexfail_mj.results.metrics.metrics_from_accumulators`)."""
        from ..results.metrics import metrics_from_accumulators

        return [
            metrics_from_accumulators(self.acc[i], self.setpoint, self.period_s, self.duration_s)
            for i in range(len(self.reasons))
        ]


@contextlib.contextmanager
def _gc_paused():
    """The loop makes no reference cycles; the cyclic collector would only rescan."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def run_batch(
    scenarios, duration_s=10.0, threads=0, p=None, progress=None, altitude_m=2.0, detect_delay_s=0.0
) -> BatchResult:
    """Fly all scenarios together in one ``mujoco.batch.Batch`` on ``threads`` threads (0: all cores).

    The controller is the paper's (healthy LQR gain, re-trim and allocation
    per failure set, heading-frame position error); the physics that of
    :func:`hexfail_mj.sim.flight.fly` with Euler at 1 ms and control at 1 kHz.
    Metrics count from each run's kill time ``at_s`` (a healthy run's too,
    when it lies within the flight; from the start otherwise), as a single
    flight's do.
    ``progress(fraction)`` is called now and then.
    """
    p = p or HexParams()
    N = len(scenarios)
    K = design_lqr(p=p).K
    model = load_model(p)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    dt = model.opt.timestep
    n_steps = int(round(duration_s / dt))
    setpoint = np.array([0.0, 0.0, -altitude_m, 0.0])
    configs = [make_controller((), p, K=K, setpoint=setpoint)]
    config_of = {}
    for s in scenarios:
        if s.failed and s.failed not in config_of:
            config_of[s.failed] = len(configs)
            configs.append(make_controller(rotor_indices(s.failed), p, K=K, setpoint=setpoint, best_effort=True))
    tab = paper_tables(configs)
    pl = plant_constants(p, PNPNPN, dt, 1)
    kill = [int(round(s.at_s / dt)) for s in scenarios]
    events = [
        failure_events(rotor_indices(s.failed), k, k + int(round(detect_delay_s / dt)), config_of.get(s.failed, 0))
        for s, k in zip(scenarios, kill, strict=True)
    ]
    runs = new_runs(events, configs[0].omega_r_bar ** 2, pl.spin, [s.torque_nm for s in scenarios])
    ref_s = [s.at_s if s.at_s <= duration_s else 0.0 for s in scenarios]
    windows = np.array([reduction_windows(t, duration_s) for t in ref_s]).reshape(N, 2)
    me = Measure(
        count_from=np.array([int(round(t / dt)) for t in ref_s], dtype=np.int64),
        tail_start_s=np.ascontiguousarray(windows[:, 0]),
        growth_ref_s=np.ascontiguousarray(windows[:, 1]),
        acc=new_accumulators(N),
        setpoint=setpoint,
    )

    batch = Batch(model, N, nthread=threads, persistent=True)
    body = model.body("hexacopter").id
    ctrlrange = batch.expand("actuator_ctrlrange")
    if any(s.mass_scale != 1.0 or s.inertia_scale != (1.0, 1.0, 1.0) for s in scenarios):
        mass, inertia = batch.expand("body_mass"), batch.expand("body_inertia")
        mass[:, body] *= np.array([s.mass_scale for s in scenarios])
        inertia[:, body] *= np.array([s.inertia_scale for s in scenarios])
        batch.set_const()
    batch.reset(keyframe=np.full(N, model.key("hover").id), stage=mujoco.mjtStage.mjSTAGE_NONE.value)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    for i, s in enumerate(scenarios):
        x = np.asarray(s.x0, dtype=float).copy()
        x[2] += setpoint[2]
        qpos[i, :7], qvel[i, :6] = mujoco_state(x)
    batch.forward()
    ctrl, xfrc, sensordata = batch.bind("ctrl"), batch.bind("xfrc_applied")[:, body, :], batch.bind("sensordata")
    act, legs = rotor_ids(model), contact_sensors(model)
    done = np.zeros(N, dtype=np.bool_)
    reason = np.zeros(N, dtype=np.int64)
    VEL = mujoco.mjtStage.mjSTAGE_VEL.value
    live = None  # all runs
    interrupted = False
    announce_compile(batch_control)
    t0 = time.perf_counter()
    try:
        with _gc_paused():
            for k in range(n_steps + 1):
                ended = batch_control(k, n_steps, tab, pl, runs, me, qpos, qvel, ctrl, xfrc, ctrlrange, act,
                                      sensordata, legs, done, reason)  # fmt: skip
                if k == n_steps:
                    break
                if ended:
                    live = np.flatnonzero(~done)
                    if live.size == 0:
                        break
                batch.step(ids=live, stage=VEL)
                if progress is not None and k % 200 == 0:
                    progress(k / n_steps)
    except KeyboardInterrupt:
        interrupted = True
    wall = time.perf_counter() - t0
    if progress is not None and not interrupted:
        progress(1.0)
    return BatchResult(
        acc=me.acc,
        reasons=[END_REASONS[r] for r in reason],
        wall_s=wall,
        done=done,
        interrupted=interrupted,
        setpoint=setpoint,
        period_s=dt,
        duration_s=duration_s,
    )
