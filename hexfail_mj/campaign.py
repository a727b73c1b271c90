"""``python -m hexfail_mj.campaign``: Monte Carlo failure campaigns in MuJoCo's batch.

The runs fly in MuJoCo's batch (one simulation per run, on the batch's threads), each run
flown by the same compiled loop as a single ``fly``
(:mod:`hexfail_mj.sim.batch`). Each run draws an initial offset around
Section 5.1's, a kill time, a body torque, and optionally a plant mass and
inertia spread (the controller keeps the nominal model, as a real one
would). Metrics are reduced while the runs fly, by the same compiled
reduction as a single flight's; verdicts come from the same functions
(:mod:`hexfail_mj.results.metrics`).

Example::

    python -m hexfail_mj.campaign --fail all --runs 200
    python -m hexfail_mj.campaign --fail 1,3,5 --fail 1 --runs 50 --mass-spread 0.02 --json

    python -m hexfail_mj.campaign --fail all --runs 10000 --workers 2 --out big/   # resumable
    python -m hexfail_mj.campaign --fail all --runs 10000 --scheduler tcp://scheduler:8786 --out big/
    python -m hexfail_mj.campaign --fail 1 --fail 2:0.5 --runs 200 --controller examples/pd_batched.py:make_batch

``--controller`` may be a Python controller of your own (``module:function``,
``file.py:function``; per run, or batched: :mod:`hexfail_mj.controllers`,
docs/controllers.md): each run then flies as ``fly`` flies its scenario, one
control period per call of MuJoCo's batch (:mod:`hexfail_mj.sim.user_batch`);
an error in it stops the campaign with one line naming its file and line, the
run and the flight time (exit 2).

The runs are drawn once from ``--seed`` and flown in shards of
``--shard-size`` runs (:mod:`hexfail_mj.cluster.shards`): in this process, on
a local Dask cluster (``--workers``) or an existing one (``--scheduler``,
:mod:`hexfail_mj.cluster.on_dask`), with the same results bit for bit. Each
finished shard is written to ``<out>/shards`` as it returns; the same command
run again flies only the shards missing. Ctrl-C keeps every finished shard;
the summary then covers the sets all of whose runs had ended.

The library: :mod:`hexfail_mj.sim.campaign` (the configuration, the draw, the
shards flown), :mod:`hexfail_mj.analysis.campaign_sets` (the failure sets),
:mod:`hexfail_mj.results.campaign_summary` (the per-set summary) and
:mod:`hexfail_mj.results.campaign_report` (the files and the table); this
module parses the options (checked by :mod:`hexfail_mj.campaign_options`) into
a :class:`~hexfail_mj.sim.campaign.CampaignConfig`.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from . import campaign_options as options
from .analysis.campaign_sets import normalised_set, representatives
from .cli import (
    ArgumentParser,
    UsageError,
    add_airframe_option,
    add_lqr_option,
    add_profile_option,
    airframe_option,
    lqr_option,
    output_folder,
    progress_bar,
    run,
)
from .fly import add_environment_options
from .results import campaign_report as report
from .sim.campaign import CampaignConfig, run_campaign

__all__ = ["build_parser", "main"]

PROG = "python -m hexfail_mj.campaign"


def build_parser() -> ArgumentParser:
    """The campaign's options."""
    ap = ArgumentParser(prog=PROG, description="Monte Carlo campaign of multirotor motor failures.")
    ap.add_argument(
        "--fail",
        action="append",
        default=None,
        help="failure set, e.g. 1,3,5 (repeatable); 'all': one per symmetry class; 'none': healthy; or a spec "
        "as fly's, 2:0.6, 4:stuck, 1,4@1.5 (times after the drawn kill time)",
    )
    ap.add_argument("--runs", type=int, default=100, help="runs per set (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help="flight length [s] (default 10; with --land the limit, by default long enough to land)",
    )
    ap.add_argument("--offset-scale", type=float, default=0.5, help="spread of the initial offset (default 0.5)")
    ap.add_argument("--kill-window", default="1.5,2.5", help="kill time drawn uniformly in A,B seconds")
    ap.add_argument(
        "--detect-delay",
        type=float,
        default=0.02,
        help="kill to controller switch [s] (default 0.02; fly's default is the paper's 0)",
    )
    ap.add_argument(
        "--detect",
        action="append",
        default=None,
        help="detection model, repeatable (each flies the same runs): oracle[:DELAY_S] (default, with "
        "--detect-delay), residual, none",
    )
    ap.add_argument(
        "--kind", choices=("total", "partial", "stuck"), default="total", help="what each failed motor does"
    )
    ap.add_argument(
        "--effectiveness-range",
        default=None,
        help="partial losses: each motor keeps eta drawn uniformly in A,B (0 <= A <= B < 1; implies --kind partial)",
    )
    ap.add_argument(
        "--second-failure-window",
        default=None,
        help="the set's motors fail one after another, each A-B s after the previous (uniform)",
    )
    ap.add_argument("--mass-spread", type=float, default=0.0, help="plant mass x (1 +- f), uniform (default 0)")
    ap.add_argument("--inertia-spread", type=float, default=0.0, help="plant inertia x (1 +- f) per axis")
    ap.add_argument(
        "--torque-spread",
        type=float,
        default=1e-3,
        help="constant body torque per run, N(0, s) per axis [N m] (default 1e-3: a 0.04 mm CoM offset)",
    )
    add_airframe_option(ap)
    add_profile_option(ap)
    add_lqr_option(ap)
    ap.add_argument(
        "--motor-tau", type=float, default=None, help="first-order motor time constant [s] (default 0, the paper)"
    )
    ap.add_argument(
        "--rotor-inertia", type=float, default=None, help="rotor inertia J_r [kg m^2] (default 0; needs --motor-tau)"
    )
    ap.add_argument("--controller", default="paper",
                    help="paper (default), paper-actuator (= --lqr actuator), px4, none, indi, or your own, "
                    "module:function or file.py:function (per run, or batched: hexfail_mj.controllers): the same "
                    "draws for each")  # fmt: skip
    ap.add_argument("--px4-airmode", type=int, default=None,
                    help="PX4's MC_AIRMODE for --controller px4: 0, 1 or 2 (default 0)")  # fmt: skip
    add_environment_options(ap)
    ap.add_argument(
        "--wind-speed-range",
        default="0,0",
        help="mean wind speed drawn uniformly in A,B m/s per run, horizontal, uniform direction (default 0,0)",
    )
    ap.add_argument("--threads", type=int, default=0, help="Batch threads per shard (0: all cores; on Dask 1)")
    ap.add_argument("--out", default="campaign", help="folder for campaign.csv/.json/.png, runs.csv and shards/")
    ap.add_argument("--shard-size", type=int, default=None, help="runs per shard (default: ~500 simulated s)")
    ap.add_argument("--workers", type=int, default=0, help="fly the shards on a local Dask cluster of N processes")
    ap.add_argument("--scheduler", default=None, help="fly the shards on the Dask cluster at tcp://HOST:PORT")
    ap.add_argument("--fresh", action="store_true", help="discard the shards already in --out and fly all runs")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    return ap


def _parse(argv) -> tuple[CampaignConfig, Path, bool, dict]:
    ap = build_parser()
    args = ap.parse_args(argv)
    if not args.fail:
        raise UsageError("give at least one --fail (a set like 1,3,5, 'all' or 'none')")
    sets: list[tuple[int, ...]] = []
    from .analysis.failures import FailureSpecError

    airframe = airframe_option(args)
    lqr = lqr_option(args)  # resolves --controller paper-actuator
    for f in args.fail:
        try:
            all_sets = f.strip().lower() == "all"
            chosen = representatives(airframe) if all_sets else [normalised_set(f, airframe.n_rotors)]
        except FailureSpecError as e:
            raise UsageError(f"--fail {e}") from None
        for s in chosen:
            if s not in sets:
                sets.append(s)
    if not 1 <= args.runs <= 100_000:
        raise UsageError(f"--runs {args.runs}: must be between 1 and 100000")
    env, wind_range = options.environment_options(args)
    if args.duration is None:
        last_kill = max((float(v) for v in args.kill_window.split(",") if options.is_number(v)), default=2.5)
        args.duration = (
            last_kill + args.detect_delay + args.land_after + 2 * 2.0 / args.descent_rate + 3.0 if args.land else 10.0
        )
    if not (math.isfinite(args.duration) and 0 < args.duration <= 600):
        raise UsageError(f"--duration {args.duration:g}: must be in (0, 600] seconds")
    for name in ("offset_scale", "detect_delay", "torque_spread", "motor_tau", "rotor_inertia"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise UsageError(f"--{name.replace('_', '-')} {v:g}: must be a finite number >= 0")
    for name in ("mass_spread", "inertia_spread"):
        v = getattr(args, name)
        if not (math.isfinite(v) and 0 <= v < 1):
            raise UsageError(f"--{name.replace('_', '-')} {v:g}: must be in [0, 1)")
    try:
        a, b = (float(v) for v in args.kill_window.split(","))
    except ValueError:
        raise UsageError(f"--kill-window {args.kill_window!r}: expected two numbers A,B") from None
    given = any(x == "--kill-window" or x.startswith("--kill-window=") for x in argv)
    if args.land and b + args.detect_delay + args.land_after >= args.duration:
        raise UsageError(
            f"--duration {args.duration:g}: the last landing starts at {b + args.detect_delay + args.land_after:g} s "
            "(kill window end + --detect-delay + --land-after): fly longer"
        )
    if any(sets) or given:  # a default that does not apply (a healthy campaign) is not checked
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a <= b and b + args.detect_delay < args.duration):
            raise UsageError(
                f"--kill-window {args.kill_window}: the kills and their detection (--detect-delay "
                f"{args.detect_delay:g} s) must lie within the flight: 0 <= A <= B, B + delay < {args.duration:g} s"
            )
    detect, eta_range, window = options.failure_options(args, sets, b)
    run_opts = options.run_options(args)
    from .analysis.profiles import profile

    rotors = {
        k: v
        for k, v in (("motor_tau_s", args.motor_tau), ("J_r", args.rotor_inertia), ("yaw_damping", args.yaw_damping))
        if v is not None
    }
    out = output_folder(args.out)  # last: every other option is valid by now

    cfg = CampaignConfig(
        tuple(sets),
        args.runs,
        args.seed,
        args.duration,
        args.offset_scale,
        (a, b),
        args.detect_delay,
        args.mass_spread,
        args.inertia_spread,
        args.threads,
        args.torque_spread,
        profile(args.profile, airframe).replace(**rotors),
        detect,
        "partial" if eta_range is not None else args.kind,
        eta_range,
        window,
        args.controller,
        args.px4_airmode,
        land=env["land"],
        descent_rate_m_s=env["descent_rate_m_s"],
        land_after_s=env["land_after_s"],
        wind_speed_range_m_s=wind_range,
        turbulence=env["turbulence"],
        noise=env["noise"],
        ground_effect=env["ground_effect"],
        lqr=lqr,
    )
    return cfg, out, args.json, run_opts


#: The terminal progress bar (cli.progress_bar); a name of this module so that tests can replace it.
_progress_bar = progress_bar


def _main(argv) -> int:
    from .cluster.on_dask import ClusterError, SchedulerUnreachable
    from .cluster.shards import ShardStoreError
    from .controllers import ControllerError

    cfg, out, as_json, run_opts = _parse(argv)
    try:
        result = run_campaign(cfg, progress=_progress_bar(), out=out, **run_opts)
    except (ShardStoreError, SchedulerUnreachable) as e:
        raise UsageError(str(e)) from None
    except ControllerError as e:  # a Python controller raised, or returned what is not a command, in a run
        kept = out / "shards"
        more = f"; the shards finished before it are kept in {kept}" if any(kept.glob("shard-*.jsonl")) else ""
        raise UsageError(f"--controller {e}{more}") from None
    except ClusterError as e:
        print(f"{PROG}: error: {e}; the finished shards are kept in {out / 'shards'}", file=sys.stderr)
        return 1
    res, rows, finished, sh = result.batch, result.sets, result.finished, result.shards
    scenarios = result.scenarios
    wall, interrupted = res.wall_s, res.interrupted
    for w in sh.warnings:
        print(f"{PROG}: {w}", file=sys.stderr)
    if sh.loaded:
        print(f"{PROG}: resuming: {sh.loaded} of {sh.total} shards already flown in {sh.folder}", file=sys.stderr)
    if interrupted:
        print(
            f"{PROG}: interrupted; {len(finished)} of {len(cfg.sets)} sets had finished; "
            f"{sh.loaded + sh.flown} of {sh.total} shards kept in {sh.folder} (the same command flies the rest)",
            file=sys.stderr,
        )
    # the rate of the runs flown now; when none were (every shard on disk), the one recorded when they flew
    rate, rate_of = (sh.flown_sim_s / wall if wall > 0 else None), "now"
    if sh.flown_sim_s == 0:
        rate, rate_of = report.earlier_rate(out / "campaign.json")
    summary = report.summary_record(cfg, result, rate, rate_of)
    report.write_atomic(out / "campaign.json", json.dumps(summary, indent=1) + "\n")
    report.write_atomic(out / "campaign.csv", report.sets_csv(rows))
    report.write_atomic(out / "runs.csv", report.runs_csv(cfg, result))
    if finished:
        from .viz.campaign_plot import plot_campaign

        plot_campaign(rows, report.runs_by_row(result), report.plot_title(cfg), out / "campaign.png")
    if as_json:
        print(json.dumps(summary, indent=1))
    else:
        print(report.table(rows))
        rate_text = (
            f"{rate or 0.0:.0f} sim-s per wall-s"
            if rate_of == "now"
            else (f"{rate:.0f} sim-s per wall-s when flown" if rate is not None else "nothing flown now")
        )
        flown = (
            f"{len(scenarios)} runs of {len(res.reasons)} kept (interrupted)"
            if interrupted
            else f"{len(scenarios)} runs"
        )
        print(
            f"{flown} x {cfg.duration_s:g} s in {wall:.1f} s wall "
            f"({sh.flown_sim_s:.0f} sim-s flown, {rate_text}, {result.executor}, "
            f"{sh.flown} of {sh.total} shards of {sh.size} runs flown now); results in {out}"
        )
    return 130 if interrupted else 0


def main(argv: list[str] | None = None) -> int:
    """The command: ``argv`` (default ``sys.argv[1:]``) -> exit status (0; 1: a shard failed on the
    cluster; 2: bad options; 130: interrupted)."""
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
