"""What the command-line tools share: rotor-set parsing and the error contract.

Bad input never produces a traceback: :class:`UsageError` carries a one-line
message, :func:`run` prints it as ``<prog>: error: <message>`` and returns 2.
Motors are numbered 1..n (the airframe's rotor count), as everywhere in hexfail_mj's interfaces.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = [
    "UsageError",
    "parse_rotor_set",
    "ArgumentParser",
    "run",
    "format_set",
    "output_folder",
    "add_airframe_option",
    "airframe_option",
    "add_environment_options",
    "environment_fields",
    "parse_vector",
    "airframe_prefix",
    "output_file",
    "add_lqr_option",
    "lqr_option",
]


class UsageError(Exception):
    """Bad command-line input; the message is one line."""


#: A negative number or a comma list starting with one (``-3,0,0``), which argparse would take for an option.
_NEGATIVE = re.compile(r"^-\d*\.?\d+(e[-+]?\d+)?(,[-+]?\d*\.?\d+(e[-+]?\d+)?)*$", re.IGNORECASE)


class ArgumentParser(argparse.ArgumentParser):
    """argparse that raises UsageError instead of printing usage and exiting, and takes a value that
    is a negative number or a comma list of numbers starting with one (``--wind -3,0,0``)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE  # argparse's own: plain numbers only

    def error(self, message: str):  # noqa: D401
        raise UsageError(message)


def add_airframe_option(ap: argparse.ArgumentParser) -> None:
    """``--airframe NAME|PATH`` and its older alias ``--layout PNPNPN|PPNNPN``, the same in every CLI."""
    ap.add_argument(
        "--airframe",
        default="paper",
        help="the vehicle: a shipped airframe (paper = Table 1, default; paper-ppnnpn, quad-x, hexa-x, hexa-plus, "
        "octo-x, coax-y6, coax-x8, hexa-canted) or a file: .toml in PX4's parameter names, or a QGroundControl "
        ".params export",
    )
    ap.add_argument("--layout", default=None, help="PNPNPN|PPNNPN: Table 1's spin layouts, the airframes paper and "
                    "paper-ppnnpn")  # fmt: skip


def airframe_option(args):
    """The :class:`~hexfail_mj.analysis.airframe.Airframe` that ``--airframe`` (or ``--layout``) names."""
    from .analysis.airframe_file import ALIASES, AirframeFileError, load_airframe

    spec = args.airframe
    if args.layout is not None:
        if args.layout not in ALIASES:
            raise UsageError(f"--layout {args.layout!r}: choose one of {', '.join(ALIASES)}")
        if args.airframe != "paper":
            raise UsageError("--layout and --airframe both name the vehicle: give one")
        spec = ALIASES[args.layout]
    try:
        return load_airframe(spec)
    except AirframeFileError as e:
        raise UsageError(f"--airframe: {e}") from None


def add_profile_option(ap: argparse.ArgumentParser, overrides: bool = True) -> None:
    """``--profile paper|realistic`` (:data:`hexfail_mj.analysis.profiles.PROFILES`), the same in every CLI;
    ``overrides``: the CLI has --motor-tau, --rotor-inertia and --yaw-damping too."""
    ap.add_argument(
        "--profile",
        choices=("paper", "realistic"),
        default="paper",
        help="vehicle parameters: paper (the airframe as its file gives it; Table 1 for the default) or realistic "
        "(with rotor inertia, motor lag and yaw damping estimated for its rotors; docs/method.md)"
        + ("; --motor-tau, --rotor-inertia, --yaw-damping override it" if overrides else ""),
    )


def add_lqr_option(ap: argparse.ArgumentParser) -> None:
    """``--lqr paper|actuator`` (:data:`hexfail_mj.analysis.actuator_lqr.LQR_DESIGNS`), the same in every CLI."""
    ap.add_argument(
        "--lqr",
        default="paper",
        help="the LQR gain's design: paper (Section 5.1, default) or actuator (designed with the motor lag and "
        "Eq 16's J_r dOmega/dt at the control rate, fed back the ESCs' rotor speeds; docs/method.md)",
    )


def lqr_option(args) -> str:
    """The ``--lqr`` design, checked: UsageError naming the choices. A ``--controller`` alias
    (:data:`hexfail_mj.controllers.ALIASES`, ``paper-actuator``) is resolved into ``args.controller`` and
    the design; ``indi`` takes no design."""
    from .analysis.actuator_lqr import LQR_DESIGNS

    if args.lqr not in LQR_DESIGNS:
        raise UsageError(f"--lqr {args.lqr!r}: choose one of {', '.join(LQR_DESIGNS)}")
    controller = getattr(args, "controller", None)
    if controller == "indi" and args.lqr != "paper":
        raise UsageError(f"--lqr {args.lqr}: the LQR's design; --controller indi has no LQR")
    from .controllers import ALIASES

    if controller in ALIASES:  # paper-actuator: the paper's management with the actuator-aware gain
        if args.lqr != "paper":
            raise UsageError(f"--lqr {args.lqr}: --controller {controller} sets the design itself")
        args.controller, args.lqr = ALIASES[controller]
    return args.lqr


def parse_rotor_set(text: str, n: int) -> tuple[int, ...]:
    """``"1,3,5"`` -> (1, 3, 5), sorted. ``""`` or ``"none"`` -> ().

    Raises UsageError for a bad number, a repeat, an empty item, or a motor
    outside 1..n.
    """
    text = text.strip()
    if text.lower() in ("", "none"):
        return ()
    if any(c in text for c in ":@"):  # the grammar of partial, stuck and sequential failures
        raise UsageError(f"--fail {text!r}: this command takes total losses at one time (a set such as 1,3,5); "
                         "partial, stuck and sequential failures are fly's and campaign's")  # fmt: skip
    out = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise UsageError(f"--fail {text!r}: empty motor number between commas")
        try:
            k = int(item)
        except ValueError:
            raise UsageError(f"--fail {text!r}: {item!r} is not a motor number (1-{n})") from None
        if not 1 <= k <= n:
            raise UsageError(f"--fail {text!r}: motor {k} does not exist (motors are 1-{n})")
        if k in out:
            raise UsageError(f"--fail {text!r}: motor {k} given twice")
        out.append(k)
    if len(out) > n:
        raise UsageError(f"--fail {text!r}: more than {n} motors")
    return tuple(sorted(out))


def format_set(failed: Sequence[int]) -> str:
    """Motor numbers (1, 3, 5) -> "1,3,5"; () -> "none"."""
    return ",".join(str(i) for i in failed) or "none"


def run(prog: str, body: Callable[[], int]) -> int:
    """Run a CLI body: UsageError -> one line on stderr and exit 2; Ctrl-C -> exit 130; a closed pipe -> 0."""
    try:
        return body()
    except UsageError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. | head): no traceback; silence the final flush
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as e:  # an error raised by clean-up code while Ctrl-C unwound (a video writer's, say)
        if not _interrupted(e):
            raise
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder``: tried, since permissions alone do not tell (root
    passes ``os.access`` on a read-only file system or /proc)."""
    import tempfile

    if not os.access(folder, os.W_OK):
        return False
    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _interrupted(e: BaseException) -> bool:
    """Whether Ctrl-C is behind exception ``e`` (an error raised while a KeyboardInterrupt unwound)."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ if e.__cause__ is not None else (None if e.__suppress_context__ else e.__context__)
    return False


def output_folder(path: str, option: str = "--out") -> Path:
    """The folder ``path``, made if missing (with its parents) and checked writable, or a UsageError."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{option} {path!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{option} {path!r}: cannot make the folder ({e.strerror or e})") from None
    if not writable(out):
        raise UsageError(f"{option} {path!r} is not writable")
    return out


def progress_bar():
    """A progress bar on stderr, ``show(fraction)``, when stderr is a terminal (else None)."""
    if not sys.stderr.isatty():
        return None
    start = time.perf_counter()

    def show(frac: float) -> None:
        n = int(frac * 40)
        sys.stderr.write(f"\r[{'#' * n}{'.' * (40 - n)}] {100 * frac:5.1f}%  {time.perf_counter() - start:6.1f} s")
        if frac >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def add_environment_options(ap) -> None:
    """The landing, yaw damping, wind, turbulence, noise and seed options (fly and campaign)."""
    ap.add_argument(
        "--yaw-damping",
        type=float,
        default=None,
        help="aerodynamic yaw damping C [N m s] (default 0, the paper; physical estimate 0.016)",
    )
    ap.add_argument("--land", action="store_true", help="fly the emergency landing after the failure")
    ap.add_argument("--descent-rate", type=float, default=0.5, help="landing descent rate [m/s] (default 0.5)")
    ap.add_argument(
        "--land-after", type=float, default=1.0, help="start of the descent after the detection [s] (default 1)"
    )
    ap.add_argument(
        "--ground-effect", action="store_true", help="thrust gain near the floor (Cheeseman-Bennett; default off)"
    )
    ap.add_argument(
        "--turbulence",
        choices=("none", "light", "moderate", "severe"),
        default="none",
        help="Dryden turbulence of MIL-F-8785C at low altitude (default none)",
    )
    ap.add_argument(
        "--noise",
        default="none",
        help="sensor noise: none (default, the true state), default (documented sensors) or a JSON file",
    )


def parse_vector(text: str, option: str) -> tuple[float, float, float]:
    """``"VX,VY,VZ"`` -> three finite floats, or a UsageError naming the option."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise UsageError(f"{option} {text!r}: expected three numbers VX,VY,VZ (m/s, NED: north, east, down)")
    return v


def environment_fields(args) -> dict:
    """FlightConfig fields of the landing, wind, turbulence and noise options (UsageError on a bad one)."""
    from .sim.noise import NoiseFileError, load_noise

    try:
        noise = load_noise(args.noise)
    except NoiseFileError as e:
        raise UsageError(f"--noise {e}") from None
    return {
        "land": args.land,
        "descent_rate_m_s": args.descent_rate,
        "land_after_s": args.land_after,
        "ground_effect": args.ground_effect,
        "turbulence": None if args.turbulence == "none" else args.turbulence,
        "noise": noise,
    }


def airframe_prefix(airframe) -> str:
    """The default video name's prefix: ``""`` for Table 1's vehicle (``paper``), else the airframe's name and a
    dash (``octo-x-fail-1-2.mp4``), characters other than letters, digits, ``.``, ``_`` and ``-`` as ``_``."""
    if airframe.name == "paper":
        return ""
    return "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "_" for c in airframe.name) + "-"


def output_file(path: str | None, suffixes: tuple[str, ...], what: str, create_default: bool = False) -> Path | None:
    """The output path, checked writable; ``create_default``: the default folder (videos/) may be made."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UsageError(f"{what} {path!r}: must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if create_default and not parent.exists():
        parent.mkdir(parents=True, exist_ok=True)
    if parent.exists() and not parent.is_dir():
        raise UsageError(f"{what} {path!r}: {str(parent)!r} is not a folder")
    if not parent.is_dir():
        raise UsageError(f"{what} {path!r}: folder {str(parent)!r} does not exist")
    if not writable(parent):
        raise UsageError(f"{what} {path!r}: folder {str(parent)!r} is not writable")
    if p.is_dir():
        raise UsageError(f"{what} {path!r} is a folder")
    return p
