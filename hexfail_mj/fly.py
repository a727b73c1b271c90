"""``python -m hexfail_mj.fly``: fly a motor failure in MuJoCo and film it.

Example::

    python -m hexfail_mj.fly --fail 1,3,5            # video in videos/fail-1-3-5.mp4
    python -m hexfail_mj.fly --fail 1 --no-video --json

Exit status 0 whatever the verdict (a lost vehicle is a result, not an
error); 2 for bad input, with a one-line message and nothing written.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

from .cli import ArgumentParser, UsageError, format_set, parse_rotor_set, run

__all__ = ["main", "build_parser", "console"]

PROG = "python -m hexfail_mj.fly"


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="Fly a hexacopter motor failure in MuJoCo.")
    ap.add_argument("--fail", default="", help="motors to kill, e.g. 1,3,5 (1-6; default: none)")
    ap.add_argument("--at", type=float, default=2.0, help="kill time [s] (default 2)")
    ap.add_argument("--duration", type=float, default=10.0, help="flight length [s] (default 10)")
    ap.add_argument("--detect-delay", type=float, default=0.0, help="kill to controller switch [s] (default 0)")
    ap.add_argument("--rate", type=float, default=1000.0, help="controller rate [Hz] (default 1000)")
    ap.add_argument("--altitude", type=float, default=2.0, help="hover altitude [m] (default 2)")
    ap.add_argument(
        "--yaw-policy",
        choices=("release", "fight"),
        default="release",
        help="yaw-released trims with rank-4 W_k: Eq 40 (release, default) or Eq 38 (fight)",
    )
    ap.add_argument(
        "--position-frame",
        choices=("heading", "lvlh"),
        default="heading",
        help="frame of the position error (default heading; lvlh is the literal paper)",
    )
    ap.add_argument(
        "--integrator",
        choices=("euler", "rk4"),
        default="euler",
        help="MuJoCo integrator (default euler; rk4 matches the paper's EOM to 1e-7 m)",
    )
    ap.add_argument("--layout", default="PNPNPN", help="rotor layout: PNPNPN (paper) or PPNNPN")
    ap.add_argument("--video", default=None, help="mp4 path (default videos/fail-<set>.mp4)")
    ap.add_argument("--no-video", action="store_true", help="do not render")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--log", default=None, help="write the record (.npz or .csv)")
    ap.add_argument("--plot", default=None, help="write a PNG of position, attitude, rotor speeds")
    return ap


def _check_output(path: str | None, suffixes: tuple[str, ...], what: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UsageError(f"{what} {path!r}: must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise UsageError(f"{what} {path!r}: {str(parent)!r} is not a folder")
    if not parent.is_dir():
        raise UsageError(f"{what} {path!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"{what} {path!r}: folder {str(parent)!r} is not writable")
    if p.is_dir():
        raise UsageError(f"{what} {path!r} is a folder")
    return p


def _parse(argv):
    args = build_parser().parse_args(argv)
    failed = parse_rotor_set(args.fail)
    for name in ("at", "duration", "detect_delay", "rate", "altitude", "fps"):
        v = getattr(args, name)
        if not math.isfinite(v) or v < 0:
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number >= 0, got {v:g}")
    if args.duration <= 0:
        raise UsageError("--duration must be > 0")
    if args.at > args.duration:
        raise UsageError(f"--at {args.at:g} s is beyond --duration {args.duration:g} s")
    if args.rate <= 0 or args.fps <= 0:
        raise UsageError("--rate and --fps must be > 0")
    from .analysis.layout import LAYOUTS

    if args.layout not in LAYOUTS:
        raise UsageError(f"--layout {args.layout!r}: choose one of {', '.join(LAYOUTS)}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise UsageError("--width and --height must be between 16 and 4096 pixels")
    video = None
    if not args.no_video:
        default = Path("videos") / f"fail-{format_set(failed).replace(',', '-')}.mp4"
        if args.video is None:
            default.parent.mkdir(parents=True, exist_ok=True)
        video = _check_output(args.video or str(default), (".mp4",), "--video")
    log = _check_output(args.log, (".npz", ".csv"), "--log")
    plot = _check_output(args.plot, (".png",), "--plot")
    return args, failed, video, log, plot


def _summary_text(failed, analysis, verdict, metrics, rec, video, log, plot) -> str:
    lines = [
        f"failed motors   : {format_set(failed)}" + (f" (killed at {rec.config.at_s:g} s)" if failed else ""),
        f"analysis        : {analysis.classification} - {analysis.reason}",
        f"flight          : {verdict} ({rec.end_reason} at {rec.t_s[-1]:.2f} s)",
        f"  max / final position error : {metrics['max_position_error_m']:.3f} / "
        f"{metrics['final_position_error_m']:.3f} m",
        f"  max tilt                   : {metrics['max_tilt_deg']:.2f} deg",
        f"  final yaw rate             : {metrics['final_yaw_rate_rad_s']:+.2f} rad/s",
        f"  peak rotor speed           : {metrics['peak_rotor_speed_rad_s']:.0f} rad/s",
        f"  time saturated             : {metrics['saturated_s']:.3f} s",
    ]
    for what, path in (("video", video), ("log", log), ("plot", plot)):
        if path is not None:
            lines.append(f"{what:<16}: {path}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


def _main(argv) -> int:
    args, failed, video, log, plot = _parse(argv)
    if video is not None:
        from .viz.video import GLUnavailableError, ensure_gl

        try:
            ensure_gl()
        except GLUnavailableError as e:
            raise UsageError(str(e)) from None
    from .analysis.classification import analyze_set
    from .analysis.layout import LAYOUTS
    from .results.metrics import flight_metrics, verdict
    from .sim.flight import FlightConfig, FlightConfigError, fly

    cfg = FlightConfig(
        failed=failed,
        at_s=args.at,
        duration_s=args.duration,
        detect_delay_s=args.detect_delay,
        control_rate_hz=args.rate,
        altitude_m=args.altitude,
        yaw_policy=args.yaw_policy,
        position_frame=args.position_frame,
        integrator=args.integrator,
        layout=LAYOUTS[args.layout],
    )
    try:
        cfg.validate()
    except FlightConfigError as e:
        raise UsageError(str(e)) from None
    analysis = analyze_set(failed, cfg.params, cfg.layout, cfg.yaw_policy, subspace=False)
    rec = fly(cfg)
    m = flight_metrics(rec)
    v = verdict(rec, m)
    if video is not None:
        from .viz.video import render_video

        render_video(rec, video, args.width, args.height, args.fps, verdict_text=v)
    if log is not None:
        from .results.record_io import write_log

        write_log(rec, log)
    if plot is not None:
        from .viz.plots import plot_flight

        plot_flight(rec, plot, verdict_text=v)
    if args.json:
        out = {
            "failed": list(failed),
            "classification": analysis.classification,
            "verdict": v,
            "end_reason": rec.end_reason,
            "metrics": m,
            "video": None if video is None else str(video),
            "log": None if log is None else str(log),
            "plot": None if plot is None else str(plot),
        }
        print(json.dumps(out, indent=2))
    else:
        print(_summary_text(failed, analysis, v, m, rec, video, log, plot))
    return 0


def console() -> None:  # pragma: no cover - console-script shim
    sys.exit(main())


if __name__ == "__main__":
    sys.exit(main())
