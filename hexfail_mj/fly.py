"""``python -m hexfail_mj.fly``: fly a motor failure in MuJoCo and film it.

Example::

    python -m hexfail_mj.fly --fail 1,3,5            # video in videos/fail-1-3-5.mp4
    python -m hexfail_mj.fly --airframe octo-x --fail 1,2   # videos/octo-x-fail-1-2.mp4
    python -m hexfail_mj.fly --fail 1 --no-video --json

Exit status 0 whatever the verdict (a lost vehicle is a result, not an
error); 2 for bad input, with a one-line message and nothing written.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from .cli import (  # add_environment_options, environment_fields: also campaign's (imported from here)
    ArgumentParser,
    UsageError,
    add_airframe_option,
    add_environment_options,
    add_lqr_option,
    add_profile_option,
    airframe_option,
    airframe_prefix,
    environment_fields,
    format_set,
    lqr_option,
    output_file,
    parse_vector,
    run,
)

__all__ = ["main", "build_parser", "console"]

PROG = "python -m hexfail_mj.fly"


#: FlightConfig fields and Airframe fields as the options that set them.
FLAGS = {
    "at_s": "--at",
    "duration_s": "--duration",
    "detect_delay_s": "--detect-delay",
    "failures": "--fail",
    "detect": "--detect",
    "control_rate_hz": "--rate",
    "altitude_m": "--altitude",
    "record_rate_hz": "--record-rate",
    "max_record_bytes": "--max-record-mb",
    "motor_tau_s": "--motor-tau",
    "J_r": "--rotor-inertia",
    "controller": "--controller",
    "px4_airmode": "--px4-airmode",
    "yaw_damping": "--yaw-damping",
    "descent_rate_m_s": "--descent-rate",
    "land_after_s": "--land-after",
    "wind_ned_m_s": "--wind",
    "turbulence": "--turbulence",
    "noise": "--noise",
    "seed": "--seed",
    "lqr": "--lqr",
}


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="Fly a multirotor motor failure in MuJoCo.")
    ap.add_argument(
        "--fail",
        action="append",
        default=None,
        help="failures, MOTOR[@TIME_S][:ETA|:stuck],... (motors 1..n of the airframe): 1,3,5 total losses at --at; "
        "2:0.6 motor 2 keeps 60%% of its thrust and torque; 4:stuck holds its speed; 1@2.0,4@5.5 one after the "
        "other; combined 1@2:0.5,3@4",
    )
    ap.add_argument(
        "--at", type=float, default=None, help="kill time [s] (default 2); metrics start here, for a healthy flight too"
    )
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help="flight length [s] (default 10; with --land the limit, by default long enough to land)",
    )
    ap.add_argument(
        "--detect",
        default=None,
        help="what the controller learns: oracle[:DELAY_S] (each failure, DELAY_S later; default oracle:0, the "
        "paper), residual (a detector from body rates, specific force and its commands) or none (never)",
    )
    ap.add_argument(
        "--detect-delay", type=float, default=None, help="the oracle's delay [s] (default 0; = --detect oracle:DELAY)"
    )
    ap.add_argument(
        "--rate", type=float, default=1000.0, help="controller rate [Hz] (default 1000; must divide 1000, >= 333.3)"
    )
    ap.add_argument("--altitude", type=float, default=2.0, help="hover altitude [m] (default 2)")
    add_profile_option(ap)
    ap.add_argument(
        "--motor-tau", type=float, default=None, help="first-order motor time constant [s] (default 0, the paper)"
    )
    ap.add_argument(
        "--rotor-inertia",
        type=float,
        default=None,
        help="rotor inertia J_r [kg m^2] (default 0; Table 1 has none; needs --motor-tau >= 0.02; the healthy yaw "
        "loop needs more, 38 ms for 8e-5: the summary notes it)",
    )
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
    add_airframe_option(ap)
    ap.add_argument(
        "--controller",
        default="paper",
        help="paper (default), paper-actuator (= --lqr actuator), px4, none, indi (compiled INDI), or "
        "module:function / file.py:function (a Python controller: docs/controllers.md)",
    )
    ap.add_argument("--px4-airmode", type=int, default=None, help="PX4's MC_AIRMODE for --controller px4: 0, 1 or 2 "
                    "(default 0)")  # fmt: skip
    add_lqr_option(ap)
    ap.add_argument("--viewer", action="store_true", help="watch the flight in MuJoCo's interactive viewer (real time)")
    add_environment_options(ap)
    ap.add_argument("--record-rate", type=float, default=None, help="record samples per second (default: --rate)")
    ap.add_argument(
        "--max-record-mb",
        type=float,
        default=None,
        help="refuse a flight whose record needs more memory [MB] (default: half of this machine's memory)",
    )
    ap.add_argument("--wind", default="0,0,0", help="constant wind VX,VY,VZ [m/s], NED (default 0,0,0)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the turbulence and sensor noise (default 0)")
    ap.add_argument(
        "--video",
        default=None,
        help="mp4 path (default videos/fail-<set>.mp4, videos/<airframe>-fail-<set>.mp4 for an airframe other than "
        "paper; -land, -realistic for a landing, that profile)",
    )
    ap.add_argument("--no-video", action="store_true", help="do not render")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    ap.add_argument("--log", default=None, help="write the record (.npz or .csv)")
    ap.add_argument("--plot", default=None, help="write a PNG of attitude, yaw rate, position error, rotor speeds")
    return ap


def _as_flag(e: ValueError) -> UsageError:
    """A FlightConfigError (or an Airframe ValueError) in the options' own words."""
    field = getattr(e, "field", None)
    if field is None:
        return UsageError(str(e))
    text = e.requirement
    for name, flag in FLAGS.items():
        text = text.replace(name, flag)
    value = e.value / 1e6 if field == "max_record_bytes" else e.value
    shown = f"{value:g}" if isinstance(value, float) else str(value)
    return UsageError(f"{FLAGS.get(field, field)} {shown}: {text}")


def _parse(argv):
    """Options -> (args, FlightConfig, video, log, plot); every check before anything is written."""
    args = build_parser().parse_args(argv)
    if args.fail is not None and len(args.fail) > 1:
        raise UsageError(f"--fail given {len(args.fail)} times: list every motor in one --fail, e.g. --fail 1,3")
    at_given = args.at is not None  # the default kill time 2 s may lie after a short flight's end; a given one not
    if not at_given:
        args.at = 2.0
    from .analysis.failures import FailureSpecError, parse_detector, parse_failures

    airframe = airframe_option(args)
    lqr = lqr_option(args)
    try:
        at_ok = math.isfinite(args.at) and args.at >= 0  # else FlightConfig names --at
        failures = parse_failures(args.fail[0] if args.fail else "", args.at if at_ok else 0.0, airframe.n_rotors)
    except FailureSpecError as e:
        raise UsageError(f"--fail {e}") from None
    try:
        detect, delay = parse_detector(args.detect or "oracle")
    except FailureSpecError as e:
        raise UsageError(f"--detect {e}") from None
    if args.detect_delay is not None:
        if detect != "oracle" or (args.detect and ":" in args.detect):
            raise UsageError(f"--detect-delay is the oracle's delay: give it as --detect oracle:{args.detect_delay:g}")
        delay = args.detect_delay
    failed = tuple(sorted(f.motor for f in failures))
    last = (10.0 if args.duration is None else args.duration) - 2.0 / args.rate if args.rate > 0 else math.inf
    for f in failures:
        if f.t_s != args.at and math.isfinite(last) and f.t_s > last:  # a time of its own (1@20), not --at's
            raise UsageError(
                f"--fail {f.motor}@{f.t_s:g}: every failure must lie within the flight: time <= {last:g} s "
                "(2 control periods before its end)"
            )
    if args.no_video and args.video is not None:
        raise UsageError("--video and --no-video contradict each other: give one")
    if not (math.isfinite(args.fps) and 1 <= args.fps <= 240):
        raise UsageError(f"--fps {args.fps:g}: must be between 1 and 240 frames per second")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise UsageError("--width and --height must be between 16 and 4096 pixels")
    from .analysis.profiles import profile
    from .sim.flight import FlightConfig, FlightConfigError

    params = {}
    for name, value in (
        ("motor_tau_s", args.motor_tau),
        ("J_r", args.rotor_inertia),
        ("yaw_damping", args.yaw_damping),
    ):
        if value is not None:
            if not (math.isfinite(value) and value >= 0):
                raise UsageError(f"{FLAGS[name]} {value:g}: must be a finite number >= 0")
            params[name] = value
    if args.max_record_mb is not None and not (math.isfinite(args.max_record_mb) and args.max_record_mb > 0):
        raise UsageError(f"--max-record-mb {args.max_record_mb:g}: must be a finite number > 0")
    ap_wind = parse_vector(args.wind, "--wind")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be >= 0")
    cfg = FlightConfig(
        failures=failures if at_ok else (),
        failed=() if at_ok else failed,
        at_s=args.at,
        duration_s=10.0 if args.duration is None else args.duration,
        detect_delay_s=delay,
        detect=detect,
        control_rate_hz=args.rate,
        altitude_m=args.altitude,
        airframe=profile(args.profile, airframe).replace(**params),
        yaw_policy=args.yaw_policy,
        position_frame=args.position_frame,
        integrator=args.integrator,
        record_rate_hz=args.record_rate,
        max_record_bytes=None if args.max_record_mb is None else int(args.max_record_mb * 1e6),
        controller=args.controller,
        px4_airmode=_airmode(args.px4_airmode, [args.controller]),
        lqr=lqr,
        wind_ned_m_s=ap_wind,
        seed=args.seed,
        **environment_fields(args),
    )
    if args.land and args.duration is None:
        import dataclasses

        from .sim.flight import landing_duration_s

        cfg = dataclasses.replace(cfg, duration_s=landing_duration_s(cfg))
    try:
        cfg.validate()
    except FlightConfigError as e:
        if e.field == "noise":
            raise UsageError(f"--noise {args.noise!r}: {e.requirement}") from None
        raise _as_flag(e) from None
    at_last = cfg.duration_s - 2.0 * cfg.steps_per_control * cfg.timestep_s  # reference_time's bound
    if at_given and args.at > at_last:  # the metrics would start at 0 s instead (a healthy flight, or 1@3 --at 20)
        raise UsageError(
            f"--at {args.at:g}: must lie within the flight (--duration {cfg.duration_s:g}): "
            f"0 <= --at <= {at_last:g} s (2 control periods before its end)"
        )
    if ":" in cfg.controller:
        from .controllers import ControllerError, load_controller

        try:
            load_controller(cfg.controller)
        except ControllerError as e:
            raise UsageError(f"--controller {e}") from None
    if args.viewer:
        from .viz.viewer import display_available

        if ":" in cfg.controller:
            raise UsageError("--viewer flies the compiled controllers (paper, px4, none, indi), not a Python one")
        if not display_available():
            raise UsageError(
                "--viewer needs a display and DISPLAY is unset (film the flight with --video, or run under xvfb-run)"
            )
    log = output_file(args.log, (".npz", ".csv"), "--log")
    plot = output_file(args.plot, (".png",), "--plot")
    video = None
    if not args.no_video:  # last: the default folder videos/ is made only once everything else is valid
        default = _default_video(args, cfg, failed)
        video = output_file(args.video or str(default), (".mp4",), "--video", create_default=args.video is None)
    return args, cfg, video, log, plot


def _default_video(args, cfg, failed) -> Path:
    """videos/[AIRFRAME-]fail-SET[-PROFILE][-land][-CONTROLLER].mp4 (the controller unless the paper's); a
    partial, stuck or sequential spec names itself (fail-2_0.6, fail-1at2-4at5)."""
    suffix = ("" if args.profile == "paper" else f"-{args.profile}") + ("-land" if args.land else "")
    if cfg.controller != "paper":  # px4, none, a Python controller: beside the paper's video, not over it
        suffix += "-" + "".join(c if c.isalnum() or c in "._-" else "_" for c in Path(cfg.controller).name)
    spec = args.fail[0].strip() if args.fail else ""
    name = format_set(failed).replace(",", "-")  # a plain set: fail-1-3-5.mp4
    if any(c in spec for c in ":@"):
        name = spec.replace(" ", "").replace(",", "-").replace(":", "_").replace("@", "at")
    return Path("videos") / f"{airframe_prefix(cfg.airframe)}fail-{name}{suffix}.mp4"


def _airmode(value, controllers) -> int:
    """``--px4-airmode``: PX4's MC_AIRMODE, which only the px4 controller has (0 when not given)."""
    if value is not None and "px4" not in controllers:
        raise UsageError(f"--px4-airmode {value} is PX4's MC_AIRMODE: it applies to --controller px4 only")
    return 0 if value is None else value


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


def _main(argv) -> int:
    args, cfg, video, log, plot = _parse(argv)
    if video is not None:
        from .viz.video import GLUnavailableError, ensure_gl

        try:
            ensure_gl()
        except GLUnavailableError as e:
            raise UsageError(str(e)) from None
    from .analysis.classification import analyze_set
    from .controllers import ControllerError
    from .results.flight_report import report_json, summary_text
    from .results.metrics import flight_metrics, verdict
    from .sim.flight import fly

    totals = tuple(f.motor for f in cfg.failure_list if f.kind == "total")  # the paper's analysis: total losses
    analysis = analyze_set(totals, cfg.airframe, cfg.yaw_policy, subspace=False)
    viewer_frames = None
    try:
        if args.viewer:
            from .viz.viewer import ViewerUnavailableError, fly_in_viewer

            try:
                rec, viewer_frames = fly_in_viewer(cfg)
            except ViewerUnavailableError as e:
                raise UsageError(str(e)) from None
        else:
            rec = fly(cfg)
    except ControllerError as e:
        raise UsageError(f"--controller {e}") from None
    m = flight_metrics(rec)
    v = verdict(rec, m)
    lm = lv = None
    if cfg.land:
        from .results.landing import drift_from_kill_m, landing_metrics, landing_verdict

        lm = landing_metrics(rec.touchdown, rec.acc)
        lm["drift_from_kill_m"] = drift_from_kill_m(rec, lm["touchdown_t_s"])
        lv = v = landing_verdict(lm, rec.end_reason)  # a landing flight is judged by its landing
    if video is not None:
        from .viz.video import render_video

        render_video(rec, video, args.width, args.height, args.fps, verdict_text=v)
    if log is not None:
        from .results.record_io import write_log

        write_log(rec, log)
    if plot is not None:
        from .viz.plots import plot_flight

        plot_flight(rec, plot, verdict_text=v)
    outputs = {"video": video, "log": log, "plot": plot}
    if args.json:
        out = report_json(cfg, analysis, v, m, rec, lm, lv, outputs, noise=args.noise, viewer_frames=viewer_frames)
        print(json.dumps(out, indent=2))
    else:
        print(summary_text(cfg, analysis, v, m, rec, outputs, lm, lv))
    return 0


def console() -> None:  # pragma: no cover - console-script shim
    sys.exit(main())


if __name__ == "__main__":
    sys.exit(main())
