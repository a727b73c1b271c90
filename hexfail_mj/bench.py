"""``python -m hexfail_mj.bench``: speed figures (printed, ``--json`` too), checked against nothing.

1. Closed-loop step cost (:mod:`hexfail_mj.bench_loop`): a 10 s flight at 1 kHz (``--quick``: 2 s)
   with the paper's controller (``fly``'s compiled loop,
   ``FlightRecord.loop_wall_s``), next to MuJoCo's own C loop
   ``mj_step(model, data, nstep=N)`` on the same model (the speed limit) and a
   Python ``mj_step`` loop; repeats interleaved, ratios per repeat. The
   flight's set-up (re-trim, allocation, model load, record) is reported
   apart. Each compiled controller's loop (paper, paper-actuator, px4, none,
   indi; realistic rotors for paper-actuator and indi) against the same C loop.
2. Start-up: a whole ``fly --duration 1`` process with numba's cache warm
   and with an empty one, and the compile time of each entry point (the
   flight loop, a re-planning flight, a campaign).
3. Campaign throughput: ``run_batch`` (every run in MuJoCo's batch, flown by
   the compiled core on the batch's threads) for N = 256 and 1024, next to
   ``Batch.step`` with no controller on the same model (persistent, stage
   VEL): a call per step from the hover (the ceiling of the first benches),
   ``nstep`` steps per call from the hover, and ``nstep`` from a flying state.
4. Video: a 10 s flight rendered to 640x480 at 30 fps, split into physics,
   rendering and encoding.
5. Analysis: all 63 failure sets classified, in process and as the
   ``analyze --all --json`` command (interpreter start and imports included).
6. A user controller's campaign, per-run and batched, against the compiled one
   (:mod:`hexfail_mj.bench_user`).

Targets (docs/development.md): closed loop <= 1.3x the C loop, campaign >= 90 % of the
ceiling, video <= 6 s, analysis < 1 s, a first fly with an empty cache <= 6x
a warm one. Machines are noisy: medians of
repeats, every ratio within one run.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time

from .bench_loop import closed_loop, controller_loops, vehicle
from .bench_user import describe, user_campaign
from .cli import ArgumentParser, UsageError, run

__all__ = ["main", "build_parser"]

PROG = "python -m hexfail_mj.bench"


def compile_and_startup(cache_dir=None, stderr: list | None = None, entry_points: bool = True) -> dict:
    """The core's compile time (a cold numba cache, in fresh processes) and a warm start.

    ``startup_s``: a whole ``fly --duration 1`` process with the cache warm, as
    a user runs it (interpreter, imports, set-up and the 1 s flight);
    ``cold_fly_s``: the same process with an empty cache, and
    ``cold_vs_warm`` their ratio. ``compile_s``: per entry point, what an empty
    cache adds: ``fly`` (the flight loop, ``run_span``: the cold process less the
    warm one: the loop of the paper's flight, :mod:`hexfail_mj.core.features`),
    then in that cache every other entry point of ``python -m
    hexfail_mj.precompile`` (``replan``: a re-planning flight with the residual
    detector, the loop with every feature; ``python_controller`` and
    ``python_controller_noise``: ``span_start`` of both loops; ``eom_command``;
    ``campaign`` and ``campaign_every_feature``: ``batch_span`` of each), each
    its time there less the same with the cache warm.

    ``cache_dir``: the empty folder to use as numba's cache (default: a temporary one, removed after);
    ``stderr``: a list that receives the cold and then the warm ``fly`` process's stderr;
    ``entry_points=False`` (``bench --quick``): ``fly``'s alone, without the precompile runs (they
    compile both loops and both campaign kernels: most of a minute).
    """
    import subprocess

    cmd = [sys.executable, "-m", "hexfail_mj.fly", "--fail", "1,3,5", "--no-video", "--duration", "1", "--at", "0.5"]

    def timed(env) -> float:
        t = time.perf_counter()
        p = subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, text=True)
        if stderr is not None:
            stderr.append(p.stderr)
        return time.perf_counter() - t

    def precompiled(env) -> dict:
        p = subprocess.run([sys.executable, "-m", "hexfail_mj.precompile", "--json"], check=True, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)  # fmt: skip
        return json.loads(p.stdout)

    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir) if cache_dir is not None else tmp}
        cold = timed(env)
        warm = timed(env)
        first, again = (precompiled(env), precompiled(env)) if entry_points else ({}, {})
    compile_s = {"fly": cold - warm}
    compile_s.update({k: first[k]["compile_s"] - again[k]["compile_s"] for k in first if k != "fly"})
    return {"compile_s": compile_s, "startup_s": warm, "cold_fly_s": cold, "cold_vs_warm": cold / warm}


def _hover_batch_rate(model, n: int, steps: int, duration_s: float, nstep: int) -> float:
    """sim-s per wall-s of Batch.step alone (persistent, stage VEL) from the hover keyframe, ``nstep``
    steps per call (1: a call per step; CHUNK_STEPS: MuJoCo's C loop inside the batch)."""
    import mujoco
    from mujoco.batch import Batch

    batch = Batch(model, n, nthread=0, persistent=True)
    batch.reset(keyframe=[model.key("hover").id] * n)
    vel = mujoco.mjtStage.mjSTAGE_VEL.value
    t = time.perf_counter()
    for _ in range(steps // nstep):
        batch.step(nstep=nstep, stage=vel)
    return n * duration_s / (time.perf_counter() - t)


def _flying_state(duration_s: float, airframe: str = "paper", failed=(1, 3, 5)):
    """MuJoCo's model and integration state of the ``failed`` flight after ``duration_s``: tilted,
    spinning and commanded as the campaign's vehicles are (the dead motors' ranges closed)."""
    import mujoco
    import numpy as np

    from .core.loops import fly_loop
    from .sim.flight import FlightConfig, prepare_flight

    fs = prepare_flight(FlightConfig(failed=failed, duration_s=duration_s, at_s=0.5, airframe=vehicle(airframe)))
    fly_loop(fs.model._address, fs.data._address, fs.split, fs.n_steps, *fs.tail)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(fs.model, spec))
    mujoco.mj_getState(fs.model, fs.data, state, spec)
    return fs.model, state


def _flying_batch_rate(model, state, n: int, steps: int, duration_s: float, nstep: int) -> float:
    """sim-s per wall-s of Batch.step(nstep) on ``n`` copies of a flying ``state``, its controls held;
    each call starts again from that state (outside the timing), so the vehicles stay in the air."""
    import mujoco
    from mujoco.batch import Batch

    batch = Batch(model, n, nthread=0, persistent=True)
    vel = mujoco.mjtStage.mjSTAGE_VEL.value
    wall = 0.0
    for _ in range(steps // nstep):
        batch.state[:] = state
        t = time.perf_counter()
        batch.step(nstep=nstep, stage=vel)
        wall += time.perf_counter() - t
    return n * duration_s / wall


def campaign(sizes, repeats: int, duration_s: float = 2.0, airframe: str = "paper", failed=(1, 3, 5)) -> list[dict]:
    """Campaign throughput (``run_batch``, ``failed`` on ``airframe``) against three ceilings of MuJoCo's batch
    on the same model, all with MuJoCo's profiling timers off as in the campaign: ``ceiling``, a
    ``Batch.step`` call per step from the hover keyframe (the reference since the first bench);
    ``ceiling_nstep``, ``Batch.step(nstep=CHUNK_STEPS)`` from the hover (MuJoCo's C loop in the batch);
    ``ceiling_flying``, the same from a flying 1,3,5 state with its controls held (MuJoCo's own cost
    of these flights, without the controller)."""
    import mujoco

    from .core.libmujoco import timers_off
    from .sim.batch import CHUNK_STEPS, run_batch
    from .sim.campaign import CampaignConfig, draw_scenarios
    from .sim.model import load_model

    out = []
    af = vehicle(airframe)
    flying_model, flying = _flying_state(duration_s, airframe, failed)
    for n in sizes:
        cfg = CampaignConfig(sets=(tuple(failed),), runs=n, seed=0, duration_s=duration_s, kill_window_s=(0.5, 1.0),
                             airframe=af)  # fmt: skip
        scen = draw_scenarios(cfg)
        run_batch(scen[:2], duration_s=0.01, p=af)  # warm: compiled code loaded
        steps = int(round(duration_s / 0.001))
        model = load_model(af)
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        rows = []
        for _ in range(repeats):
            with timers_off():
                per_step = _hover_batch_rate(model, n, steps, duration_s, 1)
                nstep = _hover_batch_rate(model, n, steps, duration_s, CHUNK_STEPS)
                fly_c = _flying_batch_rate(flying_model, flying, n, steps, duration_s, CHUNK_STEPS)
            res = run_batch(scen, duration_s=duration_s, p=af, detect_delay_s=cfg.detect_delay_s)
            rate = n * duration_s / res.wall_s
            rows.append((rate, per_step, nstep, fly_c, rate / per_step, rate / nstep, rate / fly_c, res.physics_share))
        med = [statistics.median(col) for col in zip(*rows, strict=True)]
        out.append(
            dict(
                zip(
                    ("sim_s_per_wall_s", "ceiling_sim_s_per_wall_s", "ceiling_nstep_sim_s_per_wall_s",
                     "ceiling_flying_sim_s_per_wall_s", "ratio", "ratio_nstep", "ratio_flying", "physics_share"),
                    med,
                    strict=True,
                ),
                n_sims=n,
                airframe=airframe,
            )
        )  # fmt: skip
    return out


def video(duration_s: float = 10.0) -> dict:
    """A ``duration_s`` flight of Table 1's 1,3,5 (the default's 10 s: the target's), rendered at 640x480, 30 fps."""
    from .sim.flight import FlightConfig, fly
    from .viz.video import render_video

    t = time.perf_counter()
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=min(2.0, duration_s / 3), duration_s=duration_s))  # no held frame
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


def analysis(repeats: int, airframe: str = "paper") -> float:
    """Wall time of classifying every one of the airframe's 2^n - 1 failure sets, in process [s]."""
    from .analysis.classification import analyze_all

    af = vehicle(airframe)
    analyze_all(af)  # imports and caches warm
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        analyze_all(af)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def analysis_dodecacopter() -> dict:
    """The 4095 failure sets of a flat 12-rotor airframe (alternating spins), classified one by one, and the
    same counted per symmetry class (:func:`~hexfail_mj.analysis.classification.failure_summary`) [s]."""
    from .analysis.airframe import planar_airframe
    from .analysis.classification import analyze_all, failure_summary, symmetry_classes

    af = planar_airframe("dodeca", [15.0 + 30.0 * i for i in range(12)], [(-1) ** i for i in range(12)], arm_m=0.6,
                         b=2e-5, d=4e-7, m=4.0, Ixx=0.1, Iyy=0.1, Izz=0.18)  # fmt: skip
    t = time.perf_counter()
    classes = len(set(symmetry_classes(af).values())) - 1
    summary = failure_summary(af, tuple(range(1, 13)))
    by_class = time.perf_counter() - t
    t = time.perf_counter()
    n = len(analyze_all(af))
    return {"sets": n, "classes": classes, "all_s": time.perf_counter() - t, "by_class_s": by_class,
            "full_single": summary[1]["full"]}  # fmt: skip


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


def build_parser() -> ArgumentParser:
    """The command line of ``bench`` (also the source of the documentation's CLI reference)."""
    ap = ArgumentParser(prog=PROG, description="Speed figures of hexfail_mj.")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per figure (median; default 5)")
    ap.add_argument("--quick", action="store_true",
                    help="one repeat, 2-s flights, smaller campaigns, a 3-s video; of the cold start, fly's "
                         "alone")  # fmt: skip
    return ap


def _main(argv) -> int:
    args = build_parser().parse_args(argv)
    if args.repeats < 1:
        raise UsageError("--repeats must be >= 1")
    from .viz.video import GLUnavailableError, ensure_gl

    try:
        ensure_gl()
    except GLUnavailableError as e:
        raise UsageError(str(e)) from None
    reps = 1 if args.quick else args.repeats
    flight_s = 2.0 if args.quick else 10.0
    res = closed_loop(reps, duration_s=flight_s)
    res["closed_loop_octo"] = closed_loop(reps, "octo-x", (1, 2), duration_s=flight_s)
    res["closed_loop_controllers"] = controller_loops(reps, flight_s)
    res.update(compile_and_startup(entry_points=not args.quick))
    res["campaign"] = campaign((32, 64) if args.quick else (256, 1024), max(1, reps // 2 + 1))
    res["campaign_octo"] = campaign((32,) if args.quick else (256,), max(1, reps // 2 + 1), 2.0, "octo-x", (1, 2))
    res["user_campaign"] = user_campaign(16 if args.quick else 256, max(1, reps // 2 + 1))
    res["video"] = video(3.0 if args.quick else 10.0)
    res["analysis_all_s"] = analysis(reps)
    if not args.quick:  # seconds for octo-x's 255 sets, minutes for the 4095 of 12 rotors
        res["analysis_all_octo_s"] = analysis(1, "octo-x")
        res["analysis_dodeca"] = analysis_dodecacopter()
    res["analysis_cli_s"] = analysis_cli(reps)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    v = res["video"]
    print(
        f"closed loop : {res['closed_loop_step_us']:.2f} us/step vs MuJoCo's C loop {res['c_step_us']:.2f} us "
        f"-> {res['closed_loop_vs_c']:.2f}x (target <= 1.3x); {res['real_time_factor']:.0f}x real time; "
        f"the C loop with MuJoCo's profiling timers on: {res['c_step_timers_us']:.2f} us"
    )
    o = res["closed_loop_octo"]
    print(
        f"octocopter  : {o['closed_loop_step_us']:.2f} us/step vs its C loop {o['c_step_us']:.2f} us "
        f"-> {o['closed_loop_vs_c']:.2f}x (target <= 1.3x), octo-x losing motors 1,2"
    )
    print("per controller: " + ", ".join(f"{k} {v['closed_loop_vs_c']:.2f}x ({v['closed_loop_step_us']:.2f} us)"
                                         for k, v in res["closed_loop_controllers"].items())
          + " of the C loop (target <= 1.3x each)")  # fmt: skip
    print(
        f"              a Python mj_step loop: {res['bare_step_us']:.2f} us/step; "
        f"+ {res['flight_setup_ms']:.1f} ms set-up per flight (re-trim, allocation, model, record)"
    )
    cs = res["compile_s"]
    more = (
        f", then a re-planning flight {cs['replan']:.1f} s (every feature), a campaign {cs['campaign']:.1f} s and one "
        f"with every feature {cs['campaign_every_feature']:.1f} s"
        if "replan" in cs
        else ""
    )
    print(
        f"start-up    : fly --duration 1 in {res['startup_s']:.2f} s with numba's cache warm, "
        f"{res['cold_fly_s']:.1f} s with an empty one ({res['cold_vs_warm']:.1f}x; target <= 6x); compiling adds: "
        f"fly {cs['fly']:.1f} s{more} (make install compiles them all)"
    )
    for c in res["campaign"] + res["campaign_octo"]:
        print(
            f"campaign    : {c['airframe']:<8} N={c['n_sims']:>5}: {c['sim_s_per_wall_s']:.0f} sim-s/wall-s -> "
            f"{100 * c['ratio']:.0f}% of Batch.step per step ({c['ceiling_sim_s_per_wall_s']:.0f}; target >= 90%), "
            f"{100 * c['ratio_nstep']:.0f}% of Batch.step(nstep) ({c['ceiling_nstep_sim_s_per_wall_s']:.0f}), "
            f"{100 * c['ratio_flying']:.0f}% of Batch.step(nstep) flying ({c['ceiling_flying_sim_s_per_wall_s']:.0f}); "
            f"{100 * c['physics_share']:.0f}% of the time inside MuJoCo's batch calls"
        )
    print(describe(res["user_campaign"]))
    print(
        f"video       : {v['total_s']:.2f} s = physics {v['physics_s']:.2f} + render {v['render_s']:.2f} "
        f"+ encode {v['encode_s']:.2f} ({v['frames']} frames 640x480; target <= 6 s for 301 frames, a 10-s flight)"
    )
    print(
        f"analysis    : all 63 sets in {res['analysis_all_s']:.3f} s (target < 1 s); "
        f"'analyze --all --json' whole, imports included: {res['analysis_cli_s']:.2f} s"
    )
    if "analysis_dodeca" in res:
        print(f"              octo-x's 255 sets in {res['analysis_all_octo_s']:.2f} s (target: a few seconds)")
        d = res["analysis_dodeca"]
        print(f"              12 rotors: {d['sets']} sets one by one in {d['all_s']:.0f} s; per symmetry class "
              f"({d['classes']} classes) in {d['by_class_s']:.1f} s")  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
