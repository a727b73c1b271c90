"""``python -m hexfail_mj.precompile``: compile the flight core into numba's cache (``make install`` runs it).

The first command that flies would otherwise compile the core itself
(:mod:`hexfail_mj.core`, tens of seconds). This flies what the README's
first commands fly, briefly, in both loops :mod:`hexfail_mj.core.features`
compiles: the paper controller's flight (the paper's flight), a re-planning
flight with the residual detector (a partial then a total failure: every
feature; :func:`~hexfail_mj.core.loops.run_span`), a Python controller's
flight without and with sensor noise (:func:`~hexfail_mj.core.loops.span_start`),
the paper controller's command from Python for the equations of motion
(``reproduce``'s, :func:`~hexfail_mj.core.paper_controller.rotor_command`),
and a campaign of two runs of each loop
(:func:`~hexfail_mj.core.batch_span.batch_span`), each with the argument types
those commands pass, so that they load the machine code from
:data:`~hexfail_mj.core.jit.CACHE_DIR` and compile nothing. With the cache
already warm it only loads it (a few seconds). One line on stderr says what
it does; ``--json`` prints the seconds each entry point took.
"""

from __future__ import annotations

import json
import sys
import time

from .cli import ArgumentParser, run

__all__ = ["precompile", "hover", "main"]

PROG = "python -m hexfail_mj.precompile"


def hover(failed, airframe):
    """A Python controller (:mod:`hexfail_mj.controllers`'s interface) that commands every rotor's share of
    the weight, for the precompiled Python controller's flight."""
    import numpy as np

    omega = np.full(airframe.n_rotors, airframe.hover_speed())
    return lambda x, setpoint, t_s: omega


def precompile() -> dict:
    """Fly the commands' entry points once, compiling what the cache lacks; returns, per entry point,
    the seconds it took (``compile_s``) and whether it was compiled rather than loaded (``compiled``)."""
    import numpy as np

    from .analysis.controller import make_controller
    from .analysis.failures import parse_failures
    from .core import jit
    from .core.batch_span import batch_span
    from .core.features import EVERY_FEATURE, PAPER_FLIGHT
    from .core.loops import run_span, span_start
    from .core.paper_controller import paper_command, paper_tables, rotor_command
    from .sim.batch import run_batch
    from .sim.campaign import CampaignConfig, draw_scenarios
    from .sim.flight import FlightConfig, fly
    from .sim.noise import load_noise

    jit._announced = True  # this command says it once, below
    out = {}

    def timed(name, dispatcher, body):
        misses = sum(dispatcher.stats.cache_misses.values())
        t = time.perf_counter()
        body()
        out[name] = {
            "compile_s": time.perf_counter() - t,
            "compiled": sum(dispatcher.stats.cache_misses.values()) > misses,
        }

    timed("fly", run_span, lambda: fly(FlightConfig(failed=(1, 3, 5), at_s=0.1, duration_s=0.2)))
    timed(
        "replan",
        run_span,
        lambda: fly(FlightConfig(failures=parse_failures("1@0.05:0.5,3@0.1"), duration_s=0.2, detect="residual")),
    )
    python = f"{__name__}:hover"
    timed("python_controller", span_start, lambda: fly(FlightConfig(controller=python, duration_s=0.1)))
    timed(
        "python_controller_noise",
        span_start,
        lambda: fly(FlightConfig(controller=python, duration_s=0.1, noise=load_noise("default"))),
    )
    eom = paper_tables([make_controller()])
    timed("eom_command", paper_command, lambda: rotor_command(eom, 0, np.zeros(12)))
    cfg = CampaignConfig(sets=((1, 3, 5),), runs=2, seed=0, duration_s=0.3, kill_window_s=(0.1, 0.2))
    timed("campaign", batch_span(PAPER_FLIGHT), lambda: run_batch(draw_scenarios(cfg), duration_s=cfg.duration_s))
    timed(
        "campaign_every_feature",
        batch_span(EVERY_FEATURE),
        lambda: run_batch(draw_scenarios(cfg), duration_s=cfg.duration_s, detect="residual"),
    )
    return out


def _main(argv) -> int:
    ap = ArgumentParser(prog=PROG, description="Compile hexfail_mj's flight core into numba's cache.")
    ap.add_argument("--json", action="store_true", help="print the seconds per entry point as JSON")
    args = ap.parse_args(argv)
    from .core.batch_span import batch_spans
    from .core.jit import CACHE_DIR, _cached_on_disk
    from .core.loops import run_span
    from .sim.flight import FlightConfig, prepare_flight

    plants = [prepare_flight(FlightConfig(detect=d, duration_s=0.1)).tail[1] for d in ("oracle", "residual")]
    if all(_cached_on_disk(run_span, pl) for pl in plants) and all(_cached_on_disk(d) for d in batch_spans()):
        print(f"hexfail_mj: loading the flight core from numba's cache ({CACHE_DIR})", file=sys.stderr)
    else:
        print(
            f"hexfail_mj: compiling the flight core into numba's cache ({CACHE_DIR}) for fly, re-planning flights "
            "and campaigns: once, under a minute",
            file=sys.stderr,
        )
    res = precompile()
    if args.json:
        print(json.dumps(res, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
