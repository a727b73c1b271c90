"""``python -m hexfail_mj.bench``: speed figures (printed, ``--json`` too), checked against nothing.

1. Closed-loop step cost: a 10 s flight at 1 kHz with the paper's controller
   (``flight.fly``), next to a bare ``mj_step`` loop on the same model,
   repeats interleaved; the ratio is taken per repeat. The flight's set-up
   (re-trim, allocation, model load) is measured on its own and reported
   beside the per-step figure, which is the stepping loop alone.
2. Campaign throughput: ``campaign.run_batch`` (one Batch, the vectorised
   controller) for N = 256 and 1024, next to ``Batch.step`` with no controller
   on the same model and stepping (persistent, stage VEL): the engine's ceiling.
3. Video: a 10 s flight rendered to 640x480 at 30 fps, split into physics,
   rendering and encoding.
4. Analysis: all 63 failure sets classified, in process and as the
   ``analyze --all --json`` command (interpreter start and imports included).

Targets (README): closed loop <= 3x the bare step, campaign >= 70 % of the
ceiling, video <= 6 s, analysis < 1 s. Machines are noisy: medians of
repeats, every ratio within one run.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time

from .cli import ArgumentParser, UsageError, run

__all__ = ["main"]

PROG = "python -m hexfail_mj.bench"


def _bare_step_us(model, n: int) -> float:
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    step = mujoco.mj_step
    t = time.perf_counter()
    for _ in range(n):
        step(model, data)
    return (time.perf_counter() - t) / n * 1e6


def _setup_s(cfg, K) -> float:
    """What fly() does before its first step: model, data, both controllers and their laws."""
    import mujoco

    from .sim.flight import _controllers
    from .sim.model import load_model

    t = time.perf_counter()
    mujoco.MjData(load_model(cfg.params))
    _controllers(cfg, K)
    return time.perf_counter() - t


def closed_loop(repeats: int) -> dict:
    """Step cost of flight.fly (the 1,3,5 failure, 10 s at 1 kHz) against a bare mj_step loop.

    ``closed_loop_step_us`` is the stepping loop: fly()'s wall time less its
    set-up (re-trim LP and tie-break, allocation, model load: ~10 ms per
    flight, measured on its own and reported as ``flight_setup_ms``);
    ``flight_us_per_step`` is fly() whole.
    """
    from .analysis.lqr import design_lqr
    from .sim.flight import FlightConfig, fly
    from .sim.model import load_model

    cfg = FlightConfig(failed=(0, 2, 4))
    K = design_lqr(p=cfg.params).K
    steps = int(round(cfg.duration_s / cfg.timestep_s))
    fly(cfg, K=K)  # warm: imports, first-call caches
    bare, loop, whole, setup, ratios = [], [], [], [], []
    for _ in range(repeats):
        model = load_model(cfg.params)
        b = _bare_step_us(model, steps)
        su = _setup_s(cfg, K)
        t = time.perf_counter()
        fly(cfg, K=K)
        total = time.perf_counter() - t
        c = (total - su) / steps * 1e6
        bare.append(b)
        loop.append(c)
        whole.append(total / steps * 1e6)
        setup.append(su)
        ratios.append(c / b)
    us = statistics.median(loop)
    return {
        "bare_step_us": statistics.median(bare),
        "closed_loop_step_us": us,
        "closed_loop_ratio": statistics.median(ratios),
        "real_time_factor": 1e6 / us / 1000.0,
        "flight_setup_ms": 1e3 * statistics.median(setup),
        "flight_us_per_step": statistics.median(whole),
    }


def campaign(sizes, repeats: int, duration_s: float = 2.0) -> list[dict]:
    import mujoco
    from mujoco.batch import Batch

    from .campaign import CampaignConfig, draw_scenarios, run_batch
    from .sim.model import load_model

    out = []
    for n in sizes:
        cfg = CampaignConfig(sets=((0, 2, 4),), runs=n, seed=0, duration_s=duration_s, kill_window_s=(0.5, 1.0))
        scen = draw_scenarios(cfg)
        steps = int(round(duration_s / 0.001))
        rates, ceilings, ratios = [], [], []
        for _ in range(repeats):
            model = load_model()
            model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
            batch = Batch(model, n, nthread=0, persistent=True)
            batch.reset(keyframe=[model.key("hover").id] * n)
            vel = mujoco.mjtStage.mjSTAGE_VEL.value
            t = time.perf_counter()
            for _ in range(steps):
                batch.step(stage=vel)
            ceiling = n * duration_s / (time.perf_counter() - t)
            res = run_batch(scen, duration_s=duration_s, detect_delay_s=cfg.detect_delay_s)
            rate = n * duration_s / res.wall_s
            rates.append(rate)
            ceilings.append(ceiling)
            ratios.append(rate / ceiling)
        out.append(
            {
                "n_sims": n,
                "sim_s_per_wall_s": statistics.median(rates),
                "ceiling_sim_s_per_wall_s": statistics.median(ceilings),
                "ratio": statistics.median(ratios),
            }
        )
    return out


def video() -> dict:
    from .sim.flight import FlightConfig, fly
    from .viz.video import render_video

    t = time.perf_counter()
    rec = fly(FlightConfig(failed=(0, 2, 4)))
    physics = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        info = render_video(rec, os.path.join(d, "bench.mp4"), 640, 480, 30.0, verdict_text="yaw_sacrificed")
    return {
        "physics_s": physics,
        "render_s": info["render_s"],
        "encode_s": info["encode_s"],
        "total_s": physics + info["render_s"] + info["encode_s"],
        "frames": info["frames"],
    }


def analysis(repeats: int) -> float:
    from .analysis.classification import analyze_all

    analyze_all()  # imports and caches warm
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        analyze_all()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def analysis_cli(repeats: int) -> float:
    """Wall time of ``python -m hexfail_mj.analyze --all --json`` as a user runs it (imports included)."""
    import subprocess

    cmd = [sys.executable, "-m", "hexfail_mj.analyze", "--all", "--json"]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _main(argv) -> int:
    ap = ArgumentParser(prog=PROG, description="Speed figures of hexfail_mj.")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per figure (median; default 5)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller campaigns")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        raise UsageError("--repeats must be >= 1")
    from .viz.video import GLUnavailableError, ensure_gl

    try:
        ensure_gl()
    except GLUnavailableError as e:
        raise UsageError(str(e)) from None
    reps = 1 if args.quick else args.repeats
    res = closed_loop(reps)
    res["campaign"] = campaign((32, 64) if args.quick else (256, 1024), max(1, reps // 2 + 1))
    res["video"] = video()
    res["analysis_all_s"] = analysis(reps)
    res["analysis_cli_s"] = analysis_cli(reps)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    v = res["video"]
    print(
        f"closed loop : {res['closed_loop_step_us']:.2f} us/step vs bare mj_step {res['bare_step_us']:.2f} us "
        f"-> {res['closed_loop_ratio']:.2f}x (target <= 3x); {res['real_time_factor']:.0f}x real time"
    )
    print(
        f"              + {res['flight_setup_ms']:.1f} ms set-up per flight (re-trim, allocation, model): "
        f"{res['flight_us_per_step']:.2f} us/step for the whole fly() call"
    )
    for c in res["campaign"]:
        print(
            f"campaign    : N={c['n_sims']:>5}: {c['sim_s_per_wall_s']:.0f} sim-s/wall-s vs ceiling "
            f"{c['ceiling_sim_s_per_wall_s']:.0f} -> {100 * c['ratio']:.0f}% (target >= 70%)"
        )
    print(
        f"video       : {v['total_s']:.2f} s = physics {v['physics_s']:.2f} + render {v['render_s']:.2f} "
        f"+ encode {v['encode_s']:.2f} ({v['frames']} frames 640x480; target <= 6 s)"
    )
    print(
        f"analysis    : all 63 sets in {res['analysis_all_s']:.3f} s (target < 1 s); "
        f"'analyze --all --json' whole, imports included: {res['analysis_cli_s']:.2f} s"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
