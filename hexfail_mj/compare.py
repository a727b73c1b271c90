"""``python -m hexfail_mj.compare``: several controllers on the same failure, side by side.

Example::

    python -m hexfail_mj.compare --fail 1,3,5 --controllers paper,px4,none
    python -m hexfail_mj.compare --fail 1 --no-video --json

Flies each controller (:mod:`hexfail_mj.controllers`: ``paper``,
``paper-actuator`` (the paper's management with ``--lqr actuator``'s gain),
``px4``, ``none``, ``indi`` or ``module:function``; ``--lqr`` applies to the
LQR controllers, paper, px4 and none) on the same scenario (failure set, kill
time, detection delay, start offset), prints one table (verdict and fly's
metrics per controller), writes an overlay plot (position error, tilt, yaw
rate, rotor speeds; one colour per controller) to ``--out``, and, unless
``--no-video``, one video with the flights side by side, synchronised, each
labelled. Exit status 0 whatever the verdicts; 2 for bad input, with a
one-line message and nothing written.
"""

from __future__ import annotations

import json
import math
import sys

from .cli import (
    ArgumentParser,
    UsageError,
    add_airframe_option,
    add_lqr_option,
    add_profile_option,
    airframe_option,
    airframe_prefix,
    format_set,
    lqr_option,
    output_folder,
    parse_rotor_set,
    run,
)

__all__ = ["main", "build_parser", "compare"]

PROG = "python -m hexfail_mj.compare"


def build_parser() -> ArgumentParser:
    """The command line of ``compare`` (also the source of the documentation's CLI reference)."""
    ap = ArgumentParser(prog=PROG, description="Fly several controllers on the same motor failure.")
    ap.add_argument("--fail", default="", help="motors to kill, e.g. 1,3,5 (numbered 1..n; default none)")
    ap.add_argument("--controllers", default="paper,px4,none",
                    help="comma-separated: paper, paper-actuator (--lqr actuator's gain), px4, none, indi or "
                    "module:function (default paper,px4,none)")  # fmt: skip
    ap.add_argument("--at", type=float, default=2.0, help="kill time [s] (default 2)")
    ap.add_argument("--duration", type=float, default=10.0, help="flight length [s] (default 10)")
    ap.add_argument("--detect-delay", type=float, default=0.0, help="kill to controller switch [s] (default 0)")
    ap.add_argument("--px4-airmode", type=int, default=None, help="PX4's MC_AIRMODE for px4: 0, 1 or 2 (default 0)")
    add_profile_option(ap, overrides=False)
    ap.add_argument("--out", default="compare", help="folder for the plot and the video (default compare/)")
    ap.add_argument("--no-video", action="store_true", help="do not render the video grid")
    ap.add_argument("--width", type=int, default=480, help="width of each flight's tile [px] (default 480)")
    ap.add_argument("--height", type=int, default=360, help="height of each tile [px] (default 360)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--json", action="store_true", help="print the comparison as JSON")
    add_airframe_option(ap)
    add_lqr_option(ap)
    return ap


def _parse(argv):
    args = build_parser().parse_args(argv)
    airframe = airframe_option(args)
    lqr = lqr_option(args)
    failed = parse_rotor_set(args.fail, airframe.n_rotors)
    names = [c.strip() for c in args.controllers.split(",")]
    if not names or any(not c for c in names):
        raise UsageError(f"--controllers {args.controllers!r}: empty name between commas")
    if len(set(names)) != len(names):
        raise UsageError(f"--controllers {args.controllers!r}: a controller given twice")
    if not (math.isfinite(args.fps) and 1 <= args.fps <= 240):
        raise UsageError(f"--fps {args.fps:g}: must be between 1 and 240 frames per second")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise UsageError("--width and --height must be between 16 and 4096 pixels")
    from .analysis.profiles import profile
    from .controllers import ControllerError, load_controller, resolve
    from .fly import _airmode, _as_flag
    from .sim.flight import FlightConfig, FlightConfigError

    configs = []
    for name in names:
        controller, lqr_of = resolve(name, lqr)
        cfg = FlightConfig(
            failed=failed,
            at_s=args.at,
            duration_s=args.duration,
            detect_delay_s=args.detect_delay,
            controller=controller,
            px4_airmode=_airmode(args.px4_airmode, names),
            airframe=profile(args.profile, airframe),
            lqr=lqr_of,
        )
        try:
            cfg.validate()
        except FlightConfigError as e:
            if e.field == "controller":
                raise UsageError(f"--controllers {name}: {e.requirement}") from None
            raise _as_flag(e) from None
        if ":" in name:
            try:
                load_controller(name)
            except ControllerError as e:
                raise UsageError(f"--controllers {e}") from None
        configs.append(cfg)
    if not args.no_video:
        from .viz.video import GLUnavailableError, ensure_gl

        try:
            ensure_gl()
        except GLUnavailableError as e:
            raise UsageError(str(e)) from None
    out = output_folder(args.out)  # last: every other option is valid by now
    return args, failed, names, configs, out


def compare(configs):
    """Fly each FlightConfig; returns (records, metrics, verdicts)."""
    from .results.metrics import flight_metrics, verdict
    from .sim.flight import fly

    records = [fly(c) for c in configs]
    metrics = [flight_metrics(r) for r in records]
    return records, metrics, [verdict(r, m) for r, m in zip(records, metrics, strict=True)]


def _table(scenario: str, names, verdicts, metrics, records) -> str:
    """One row per controller; the name column as wide as the longest name, and "n/a" for the metrics of a
    flight that ended before the kill (nothing was measured after it)."""
    w = max(14, *(len(n) for n in names))
    head = (
        f"{'controller':<{w}} {'verdict':<15} {'end':<15} {'max dev [m]':>11} {'final err [m]':>13} "
        f"{'max tilt [deg]':>14} {'final r [rad/s]':>15} {'peak [rad/s]':>12} {'saturated [s]':>13}"
    )
    lines = [scenario, head]
    for name, v, m, rec in zip(names, verdicts, metrics, records, strict=True):
        start = f"{name:<{w}} {v:<15} {rec.end_reason:<15} "
        if rec.end_reason != "duration" and rec.t_s[-1] < rec.config.reference_s:
            lines.append(start + " ".join(f"{'n/a':>{k}}" for k in (11, 13, 14, 15, 12, 13)))
            continue
        lines.append(
            start + f"{m['max_position_error_m']:>11.4f} "
            f"{m['final_position_error_m']:>13.4f} {m['max_tilt_deg']:>14.2f} {m['final_yaw_rate_rad_s']:>+15.2f} "
            f"{m['peak_rotor_speed_rad_s']:>12.0f} {m['saturated_s']:>13.3f}"
        )
    return "\n".join(lines)


def _main(argv) -> int:
    args, failed, names, configs, out = _parse(argv)
    from .analysis.classification import analyze_set
    from .controllers import ControllerError
    from .results.flight_report import controller_label
    from .results.metrics import profile_json
    from .viz.compare_plot import plot_compare

    try:
        records, metrics, verdicts = compare(configs)
    except ControllerError as e:  # a Python controller failed in flight: one line, nothing written
        raise UsageError(f"--controllers {e}") from None
    suffix = "" if args.profile == "paper" else f"-{args.profile}"  # the two profiles' outputs side by side
    stem = f"{airframe_prefix(configs[0].airframe)}fail-{format_set(failed).replace(',', '-')}{suffix}"
    cfg0 = configs[0]
    analysis = analyze_set(cfg0.failed, cfg0.airframe, cfg0.yaw_policy, subspace=False)
    when = f"killed at {cfg0.at_s:g} s, detected {cfg0.detect_delay_s:g} s later" if failed else "no failure"
    scenario = (
        f"motors {format_set(failed)} {when}; {cfg0.duration_s:g} s flights; {args.profile} profile; "
        f"analysis: {analysis.classification}"
    )
    plot = plot_compare(records, names, out / f"{stem}.png", title=scenario)
    video = None
    if not args.no_video:
        from .viz.grid import render_grid

        video = out / f"{stem}.mp4"
        render_grid(records, names, video, args.width, args.height, args.fps, verdicts=verdicts)
    if args.json:
        doc = {
            "scenario": {
                "failed": list(failed),
                "at_s": cfg0.at_s,
                "duration_s": cfg0.duration_s,
                "detect_delay_s": cfg0.detect_delay_s,
                "px4_airmode": cfg0.px4_airmode if "px4" in names else None,
                "classification": analysis.classification,
                **profile_json(cfg0.airframe),
            },
            "controllers": [
                {
                    "name": name,
                    "label": controller_label(cfg),
                    "verdict": v,
                    "end_reason": rec.end_reason,
                    "horizon_s": m["horizon_s"],
                    "metrics": m,
                    "events": [{"t_s": t, "event": e, "detail": d} for t, e, d in rec.events],
                    "controller_input": rec.controller_input,
                    "clipped_commands": rec.clipped_commands,
                }
                for name, cfg, v, m, rec in zip(names, configs, verdicts, metrics, records, strict=True)
            ],
            "plot": str(plot),
            "video": None if video is None else str(video),
        }
        print(json.dumps(doc, indent=2))
    else:
        print(_table(scenario, names, verdicts, metrics, records))
        print(f"plot            : {plot}")
        if video is not None:
            print(f"video           : {video}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
