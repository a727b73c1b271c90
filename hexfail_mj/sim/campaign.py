"""A campaign's runs, drawn and flown: the configuration, the draw, the shards, the result.

:func:`run_campaign` draws every run of a :class:`CampaignConfig` once from its
seed (:func:`draw_scenarios`: an initial offset around Section 5.1's, a kill
time, a body torque, optionally a plant mass and inertia spread, a wind and
the failures), flies them in shards (:mod:`hexfail_mj.cluster.shards`) in
MuJoCo's batch (:func:`fly_shard`, :mod:`hexfail_mj.sim.batch`: each run by the
same compiled loop as a single ``fly``), here or on a Dask cluster, and
summarises them per failure set
(:func:`~hexfail_mj.results.campaign_summary.summarize`). The command line is
:mod:`hexfail_mj.campaign`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..analysis.airframe import PAPER, Airframe
from ..analysis.airframe_file import load_airframe
from ..analysis.campaign_sets import normalised_set, set_key, set_motors
from ..results.campaign_summary import summarize
from .batch import BatchResult, Conditions, Scenario, run_batch

__all__ = [
    "OFFSET_SIGMA",
    "CampaignConfig",
    "CampaignResult",
    "run_campaign",
    "draw_scenarios",
    "fly_shard",
]

#: One standard deviation of the random initial offset per state, times
#: --offset-scale: the magnitude of Section 5.1's offset (0.02 where it is 0).
OFFSET_SIGMA = np.array([0.02, 0.02, 0.1, 0.05, 0.05, 0.1, 0.01, 0.01, 0.1, 0.02, 0.02, 0.02])


@dataclasses.dataclass(frozen=True)
class CampaignConfig:
    """What a campaign flies: its failure sets, its draws, the vehicle, the controller and the environment.

    Parameters
    ----------
    sets : tuple
        The failure sets, each motor numbers 1..n or a failure spec
        (:func:`~hexfail_mj.analysis.campaign_sets.normalised_set`).
    runs : int
        Runs per set.
    seed : int
        Seed of every draw (:func:`draw_scenarios`).
    duration_s : float
        Flight length [s].
    offset_scale : float
        Spread of the initial offset, in units of :data:`OFFSET_SIGMA`.
    kill_window_s : (float, float)
        The kill time is drawn uniformly in (A, B) [s].
    detect_delay_s : float
        Kill to controller switch [s] of the ``"oracle"`` detector.
    mass_spread, inertia_spread : float
        The plant's mass, and its inertia per axis, times 1 +- f (uniform); the controller keeps the
        nominal model.
    threads : int
        MuJoCo batch threads per shard (0: all cores); not in the campaign's hash.
    torque_spread_nm : float
        A constant body torque per run, N(0, s) per axis [N m].
    airframe : Airframe or str
        The vehicle (a shipped airframe's name or a file is loaded).
    detect, kind, effectiveness_range, second_failure_window_s
        The detection models and the kinds of loss (:meth:`__post_init__`).
    controller : str
        A compiled controller, ``"paper"``, ``"px4"`` or ``"none"``, or a Python one, ``"indi"`` or your
        own ``"module:function"`` / ``"path/file.py:function"`` (per run, or batched;
        :mod:`hexfail_mj.controllers`, :mod:`hexfail_mj.sim.user_batch`): the same draws for each. A
        Python controller's file is in the campaign's hash (:func:`~hexfail_mj.cluster.shards.config_record`).
    px4_airmode : int
        PX4's MC_AIRMODE (0, 1 or 2) for ``controller="px4"``.
    land, descent_rate_m_s, land_after_s, noise, ground_effect
        As :class:`~hexfail_mj.sim.flight.FlightConfig`'s fields of the same names.
    wind_speed_range_m_s : (float, float)
        Mean wind speed drawn uniformly in (A, B) [m/s] per run, horizontal, its heading uniform.
    turbulence : str or None
        Dryden turbulence of MIL-F-8785C at low altitude, ``"light"``, ``"moderate"`` or ``"severe"``
        (None: none), its seed drawn per run.
    """

    sets: tuple[tuple[int, ...], ...]
    runs: int = 100
    seed: int = 0
    duration_s: float = 10.0
    offset_scale: float = 0.5
    kill_window_s: tuple[float, float] = (1.5, 2.5)
    detect_delay_s: float = 0.02
    mass_spread: float = 0.0
    inertia_spread: float = 0.0
    threads: int = 0
    torque_spread_nm: float = 1e-3
    airframe: Airframe = PAPER
    detect: tuple[str, ...] = ("oracle",)
    kind: str = "total"
    effectiveness_range: tuple[float, float] | None = None
    second_failure_window_s: tuple[float, float] | None = None
    controller: str = "paper"
    px4_airmode: int = 0
    land: bool = False
    descent_rate_m_s: float = 0.5
    land_after_s: float = 1.0
    wind_speed_range_m_s: tuple[float, float] = (0.0, 0.0)
    turbulence: str | None = None
    noise: object = None
    ground_effect: bool = False
    lqr: str = "paper"

    def __post_init__(self) -> None:
        """Failure sets as sorted tuples of motor numbers 1..n of the airframe (MotorNumberError otherwise).

        ``detect``: the detection models flown, each over the same drawn runs
        (``"oracle"`` with ``detect_delay_s``, ``"oracle:0.05"``, ``"residual"``,
        ``"none"``). ``kind``: what happens to each motor of a set (total,
        partial or stuck); partial draws each motor's effectiveness uniformly in
        ``effectiveness_range`` (default 0.3-0.9). ``second_failure_window_s``
        (A, B): the motors of a set fail one after another, the first at the
        drawn kill time, each next one A-B s after the previous.
        """
        if not isinstance(self.airframe, Airframe):  # a shipped name or a file (AirframeFileError otherwise)
            object.__setattr__(self, "airframe", load_airframe(self.airframe))
        n = self.airframe.n_rotors
        object.__setattr__(self, "sets", tuple(normalised_set(s, n) for s in self.sets))
        if self.effectiveness_range is not None and self.kind == "total":
            object.__setattr__(self, "kind", "partial")
        if isinstance(self.detect, str):
            object.__setattr__(self, "detect", (self.detect,))

    def detectors(self) -> list[tuple[str, str, float]]:
        """(label, model, delay [s]) of each detection model flown."""
        from ..analysis.failures import parse_detector

        out = []
        for d in self.detect:
            model, delay = parse_detector(d)
            if model == "oracle" and ":" not in d:
                delay = self.detect_delay_s
            out.append((f"oracle:{delay:g}" if model == "oracle" else model, model, delay))
        return out


def draw_scenarios(cfg: CampaignConfig, timestep_s: float = 0.001) -> list[Scenario]:
    """All runs of a campaign, reproducible from ``cfg.seed`` (set by set, run by run).

    Parameters
    ----------
    cfg : CampaignConfig
        The campaign.
    timestep_s : float
        The simulation's time step [s]: kill and failure times are rounded to it.

    Returns
    -------
    list of Scenario
        ``cfg.runs`` runs per set, set after set; with several detection models, the same runs once
        per model, model after model. The offsets, kill times, masses, inertias and torques come
        from one stream of ``cfg.seed``, the drawn failures and the environment (wind, turbulence
        seed) from streams of their own, so that adding either changes none of the other draws.
    """
    from ..analysis.simulate import PAPER_X0

    rng = np.random.default_rng(cfg.seed)
    rng_failures = np.random.default_rng([cfg.seed, 2])  # a stream of its own: the other draws stay today's
    out = []
    for entry in cfg.sets:
        failed = set_motors(entry)
        for _ in range(cfg.runs):
            x0 = PAPER_X0 + cfg.offset_scale * OFFSET_SIGMA * rng.standard_normal(12)
            at = rng.uniform(*cfg.kill_window_s)
            at = round(at / timestep_s) * timestep_s
            m = 1.0 + cfg.mass_spread * rng.uniform(-1, 1)
            inertia = tuple(float(v) for v in 1.0 + cfg.inertia_spread * rng.uniform(-1, 1, 3))
            torque = tuple(float(v) for v in cfg.torque_spread_nm * rng.standard_normal(3))
            if isinstance(entry, str):
                failures = _from_spec(entry, float(at), timestep_s)
            else:
                failures = _draw_failures(cfg, failed, float(at), rng_failures, timestep_s)
            out.append(
                Scenario(
                    tuple(failed), float(at), tuple(float(v) for v in x0), float(m), inertia, torque,
                    failures=failures, spec=entry if isinstance(entry, str) else "",
                )
            )  # fmt: skip
    # the environment from a stream of its own: the draws above do not depend on it
    env = np.random.default_rng([cfg.seed, 1])
    for i, s in enumerate(out):
        speed = env.uniform(*cfg.wind_speed_range_m_s)
        heading = env.uniform(0.0, 2.0 * math.pi)
        wind = (float(speed * math.cos(heading)), float(speed * math.sin(heading)), 0.0)
        seed = int(env.integers(0, 2**62))
        out[i] = dataclasses.replace(s, land=cfg.land, wind_ned_m_s=wind, turbulence=cfg.turbulence, seed=seed)
    if tuple(cfg.detect) != ("oracle",):  # the same draws once per detection model, model after model
        out = [dataclasses.replace(s, detect=label) for label, _, _ in cfg.detectors() for s in out]
    return out


def _from_spec(spec: str, at: float, timestep_s: float) -> tuple:
    """A spec set's failures for a run whose kill is drawn at ``at`` (spec times are relative to it)."""
    from ..analysis.failures import Failure, parse_failures

    return tuple(
        Failure(f.motor, round((at + f.t_s) / timestep_s) * timestep_s, f.kind, f.effectiveness)
        for f in parse_failures(spec, at_s=0.0)
    )


def _draw_failures(cfg: CampaignConfig, failed, at: float, rng, timestep_s: float) -> tuple:
    """A run's failures when the campaign draws kinds or times (() for total losses at ``at``, today's)."""
    from ..analysis.failures import Failure

    if not failed or (cfg.kind == "total" and cfg.second_failure_window_s is None):
        return ()
    out, t = [], at
    for j, motor in enumerate(failed):
        if j > 0 and cfg.second_failure_window_s is not None:
            t = round((t + rng.uniform(*cfg.second_failure_window_s)) / timestep_s) * timestep_s
        if cfg.kind == "partial":
            eta = float(rng.uniform(*(cfg.effectiveness_range or (0.3, 0.9))))
            out.append(Failure(int(motor), float(t), "partial", eta))
        else:
            out.append(Failure(int(motor), float(t), cfg.kind, 1.0 if cfg.kind == "stuck" else 0.0))
    return tuple(out)


def fly_shard(cfg: CampaignConfig, scenarios, threads: int | None = None, progress=None, first_run: int = 0
              ) -> BatchResult:  # fmt: skip
    """Fly some runs of campaign ``cfg`` (a shard; ``threads`` None: ``cfg.threads``): the one place
    where a campaign's configuration becomes :func:`~hexfail_mj.sim.batch.run_batch`'s arguments.
    ``first_run``: the campaign's id of the shard's first run (a Python controller's errors name it)."""
    threads = cfg.threads if threads is None else threads
    return run_batch(
        scenarios,
        cfg.duration_s,
        threads,
        cfg.airframe,
        progress=progress,
        detect_delay_s=cfg.detect_delay_s,
        controller=cfg.controller,
        px4_airmode=cfg.px4_airmode,
        conditions=Conditions(cfg.descent_rate_m_s, cfg.land_after_s, cfg.noise, cfg.ground_effect),
        lqr=cfg.lqr,
        first_run=first_run,
    )


@dataclasses.dataclass
class CampaignResult:
    """What :func:`run_campaign` returns: the runs flown and the per-set summary.

    scenarios, metrics, reasons, verdicts : per run (of the finished sets only when interrupted);
    sets : the per-set summaries (:func:`summarize`); finished : the sets all of whose runs ended;
    batch : the raw :class:`~hexfail_mj.sim.batch.BatchResult` (every run, in run-id order);
    run_ids : each kept run's index in the campaign's draw; shards : how the runs were sharded,
    loaded and flown (:class:`~hexfail_mj.cluster.shards.ShardedRun`); executor : where they flew;
    detectors, detections : per run, the detection model's label and what it reported;
    clipped_commands : per run, a Python controller's rotor commands clipped to [0, omega_max] (control
    steps x rotors; None for a compiled controller).
    """

    scenarios: list
    metrics: list
    reasons: list
    verdicts: list
    sets: list
    finished: list
    batch: BatchResult
    detectors: list = dataclasses.field(default_factory=list)
    detections: list = dataclasses.field(default_factory=list)
    landings: list | None = None
    run_ids: list = dataclasses.field(default_factory=list)
    shards: object = None
    executor: str = "in-process"
    clipped_commands: list | None = None

    @property
    def interrupted(self) -> bool:
        return self.batch.interrupted


def run_campaign(
    cfg: CampaignConfig, progress=None, *, out=None, shard_size=None, workers=0, scheduler=None, fresh=False
) -> CampaignResult:
    """Draw a campaign, fly it in shards and summarise it per failure set.

    Parameters
    ----------
    cfg : what to fly (its hash, all fields but ``threads``, identifies the campaign's shards).
    progress : ``progress(fraction_of_runs)``, called now and then.
    out : folder whose ``shards/`` keeps every finished shard (None: keep nothing); shards already
        there are loaded, not flown again (:class:`~hexfail_mj.cluster.shards.ShardStore`, which
        raises ShardStoreError if they belong to another campaign; ``fresh`` discards them).
    shard_size : runs per shard (None: the stored size, else ~500 simulated seconds).
    workers, scheduler : fly the shards on a local Dask cluster of ``workers`` processes, or on the
        cluster at ``scheduler`` (``tcp://HOST:PORT``); neither: in this process, on MuJoCo's batch threads.
        The LocalCluster runs in a process of its own, in a session of its own (the terminal's Ctrl-C
        reaches only this one); its workers do not import the calling script.

    The results do not depend on where the shards fly. Ctrl-C stops the
    campaign: every finished shard is kept, and the summary covers only the
    sets all of whose runs had ended. Ctrl-C while the cluster starts raises
    KeyboardInterrupt once the cluster is stopped, with nothing written.

    Examples
    --------
    >>> from hexfail_mj import CampaignConfig, run_campaign
    >>> res = run_campaign(CampaignConfig(sets=((1, 3, 5),), runs=8, duration_s=4.0))  # doctest: +SKIP
    >>> res.sets[0]["yaw_sacrificed"]  # doctest: +SKIP
    8
    """
    from ..cluster.shards import InProcess, ShardStore, default_shard_size, fly_shards
    from ..results.metrics import metrics_from_accumulators, verdict_of

    scenarios = draw_scenarios(cfg)
    store = ShardStore.open(out, cfg, len(scenarios), shard_size, fresh) if out is not None else None
    size = store.size if store is not None else (shard_size or default_shard_size(cfg.duration_s))
    if workers or scheduler:
        from ..cluster.on_dask import OnDask

        executor = OnDask(cfg, workers=workers, scheduler=scheduler, threads=cfg.threads or 1)
    else:
        executor = InProcess(lambda scen, prog, first=0: fly_shard(cfg, scen, progress=prog, first_run=first))
    sharded = fly_shards(scenarios, executor, size=size, duration_s=cfg.duration_s, store=store, progress=progress)
    res = sharded.batch
    metrics = [None] * len(scenarios)
    for i in np.flatnonzero(res.done):
        metrics[i] = metrics_from_accumulators(res.acc[i], res.setpoint, res.period_s)
    default = cfg.detectors()[0][0]
    labels = [s.detect or default for s in scenarios]
    finished = [f for f in cfg.sets if all(res.done[i] for i, s in enumerate(scenarios) if set_key(s) == f)]
    keep = [i for i, s in enumerate(scenarios) if set_key(s) in finished]
    scen, mets, reasons = [scenarios[i] for i in keep], [metrics[i] for i in keep], [res.reasons[i] for i in keep]
    dets, labs = [res.detections[i] for i in keep], [labels[i] for i in keep]
    landings = None
    if cfg.land:
        from ..results.landing import landing_metrics, landing_verdict

        landings = []
        for i in keep:
            lm = landing_metrics(res.touchdown[i], res.acc[i])
            landings.append({"verdict": landing_verdict(lm, res.reasons[i]), **lm})
    return CampaignResult(
        scenarios=scen,
        metrics=mets,
        reasons=reasons,
        verdicts=[verdict_of(m, r) for m, r in zip(mets, reasons, strict=True)],
        sets=summarize(scen, mets, reasons, finished, cfg.airframe, labs, dets, landings),
        finished=finished,
        batch=res,
        detectors=labs,
        detections=dets,
        landings=landings,
        run_ids=keep,
        shards=sharded,
        executor=executor.name,
        clipped_commands=None if res.clipped_commands is None else [int(res.clipped_commands[i]) for i in keep],
    )
