"""The campaign command's option checks: each option in its real range, or one line naming it.

Helpers of :mod:`hexfail_mj.campaign` (``python -m hexfail_mj.campaign``): each
function takes the parsed options (:func:`hexfail_mj.campaign.build_parser`),
raises :class:`~hexfail_mj.cli.UsageError` (one line on stderr, exit 2) for
the first option out of its range, and returns what the option means.
"""

from __future__ import annotations

import importlib.util
import math
import re

from .analysis.campaign_sets import set_motors
from .cli import UsageError
from .fly import environment_fields

__all__ = ["failure_options", "run_options", "environment_options", "pair", "is_number"]


def failure_options(args, sets, kill_end_s: float):
    """--detect, --effectiveness-range and --second-failure-window, checked against the sets and the flight:
    (detection models, eta range or None, failure window or None)."""
    b = kill_end_s
    from .analysis.failures import FailureSpecError, parse_detector

    detect = tuple(args.detect or ("oracle",))
    for d in detect:
        try:
            parse_detector(d)
        except FailureSpecError as e:
            raise UsageError(f"--detect {e}") from None
    eta_range = pair(args.effectiveness_range, "--effectiveness-range")
    if eta_range is not None and not (0 <= eta_range[0] <= eta_range[1] < 1):
        raise UsageError(f"--effectiveness-range {args.effectiveness_range}: must be 0 <= A <= B < 1")
    if eta_range is not None and args.kind == "stuck":
        raise UsageError("--effectiveness-range draws partial losses: it contradicts --kind stuck")
    from .analysis.failures import parse_failures

    for spec in (s for s in sets if isinstance(s, str)):
        last = max(f.t_s for f in parse_failures(spec, 0.0))
        if b + last + args.detect_delay >= args.duration:
            raise UsageError(
                f"--fail {spec}: its last failure ({last:g} s after a kill at up to {b:g} s) and its detection "
                f"must lie within the {args.duration:g} s flight"
            )
    window = pair(args.second_failure_window, "--second-failure-window")
    if window is not None:
        longest = max((len(set_motors(s)) for s in sets), default=1)
        if not (0 <= window[0] <= window[1]) or b + (longest - 1) * window[1] + args.detect_delay >= args.duration:
            raise UsageError(
                f"--second-failure-window {args.second_failure_window}: must be 0 <= A <= B, every failure "
                f"(--kill-window end + {max(longest - 1, 1)} x B) within the {args.duration:g} s flight"
            )
    return detect, eta_range, window


def run_options(args) -> dict:
    """--threads, --seed, the cluster's and the controller's options, checked; run_campaign's keywords."""
    if args.threads < 0:
        raise UsageError(f"--threads {args.threads}: must be >= 0 (0: all cores)")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be >= 0")
    if args.shard_size is not None and not 1 <= args.shard_size <= 100_000:
        raise UsageError(f"--shard-size {args.shard_size}: must be between 1 and 100000")
    if not 0 <= args.workers <= 256:
        raise UsageError(f"--workers {args.workers}: must be between 1 and 256 (or 0: no cluster)")
    if args.workers and args.scheduler:
        raise UsageError("--workers and --scheduler: give one (a local cluster, or the scheduler of a running one)")
    if args.scheduler is not None and not re.fullmatch(r"[a-z]+://[^\s/]+:\d+", args.scheduler):
        raise UsageError(f"--scheduler {args.scheduler!r}: expected an address like tcp://HOST:PORT")
    if (args.workers or args.scheduler) and importlib.util.find_spec("distributed") is None:
        option = "--workers" if args.workers else "--scheduler"
        raise UsageError(f"{option} needs Dask, which is not installed: pip install 'hexfail_mj[cluster]'")
    from .controllers import BUILTIN, ControllerError, load_controller

    if args.controller not in BUILTIN:
        try:  # a Python controller, module:function or file.py:function (imported once: see load_controller)
            load_controller(args.controller)
        except ControllerError as e:
            raise UsageError(f"--controller {e}") from None
        if args.scheduler is not None and args.controller.rpartition(":")[0].endswith(".py"):
            raise UsageError(
                f"--controller {args.controller} with --scheduler: the cluster's workers import the controller, "
                "and a file here may not be there; use --workers N (a local cluster), or install it as a module "
                "on every worker and give module:function"
            )
    if args.px4_airmode is not None and args.controller != "px4":
        raise UsageError(f"--px4-airmode {args.px4_airmode} is PX4's MC_AIRMODE: it applies to --controller px4 only")
    args.px4_airmode = 0 if args.px4_airmode is None else args.px4_airmode
    if args.px4_airmode not in (0, 1, 2):
        raise UsageError(f"--px4-airmode {args.px4_airmode}: must be 0, 1 or 2 (PX4's MC_AIRMODE)")
    return {"shard_size": args.shard_size, "workers": args.workers, "scheduler": args.scheduler, "fresh": args.fresh}


def environment_options(args):
    """The landing, wind, yaw-damping and noise options, checked: (FlightConfig-like fields, wind speed range)."""
    env = environment_fields(args)
    try:
        w0, w1 = (float(v) for v in args.wind_speed_range.split(","))
    except ValueError:
        raise UsageError(f"--wind-speed-range {args.wind_speed_range!r}: expected two numbers A,B") from None
    if not (math.isfinite(w0) and math.isfinite(w1) and 0 <= w0 <= w1 <= 30):
        raise UsageError(f"--wind-speed-range {args.wind_speed_range}: must satisfy 0 <= A <= B <= 30 m/s")
    if args.land:
        if not (math.isfinite(args.descent_rate) and 0 < args.descent_rate <= 5):
            raise UsageError(f"--descent-rate {args.descent_rate:g}: must be in (0, 5] m/s")
        if not (math.isfinite(args.land_after) and args.land_after >= 0):
            raise UsageError(f"--land-after {args.land_after:g}: must be a finite number >= 0")
    if args.yaw_damping is not None and not (math.isfinite(args.yaw_damping) and args.yaw_damping >= 0):
        raise UsageError(f"--yaw-damping {args.yaw_damping:g}: must be a finite number >= 0")
    if env["noise"] is not None:
        from .sim.noise import NoiseFileError

        try:
            env["noise"].check(1000.0)
        except NoiseFileError as e:
            raise UsageError(f"--noise {args.noise!r}: {e}") from None
    return env, (w0, w1)


def pair(text: str | None, option: str) -> tuple[float, float] | None:
    """ "A,B" -> (A, B) of finite numbers, or a UsageError naming the option; None stays None."""
    if text is None:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{option} {text!r}: expected two numbers A,B") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise UsageError(f"{option} {text!r}: expected two finite numbers A,B")
    return a, b


def is_number(text: str) -> bool:
    """Whether ``text`` reads as a finite number."""
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False
