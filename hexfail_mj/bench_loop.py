"""The closed-loop measurements of :mod:`hexfail_mj.bench`: a flight's compiled loop against MuJoCo's C loop.

Every figure is a median of interleaved repeats, each ratio taken within one
repeat (machines are noisy); MuJoCo's profiling timers are off as in fly()'s
loop (:func:`~hexfail_mj.core.libmujoco.timers_off`).
"""

from __future__ import annotations

import statistics
import time

__all__ = ["closed_loop", "controller_loops", "vehicle", "CONTROLLERS"]

#: The compiled controllers the bench times: name -> (controller, lqr design, profile).
CONTROLLERS = {
    "paper": ("paper", "paper", "paper"),
    "paper-actuator": ("paper", "actuator", "realistic"),
    "px4": ("px4", "paper", "paper"),
    "none": ("none", "paper", "paper"),
    "indi": ("indi", "paper", "paper"),
    "indi-realistic": ("indi", "paper", "realistic"),
}


def _bare_step_us(model, n: int) -> float:
    """A Python loop of mj_step calls, per step [us]."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    step = mujoco.mj_step
    t = time.perf_counter()
    for _ in range(n):
        step(model, data)
    return (time.perf_counter() - t) / n * 1e6


def _c_step_us(model, n: int) -> float:
    """MuJoCo's own C loop, mj_step(model, data, nstep=n), per step [us]: the speed limit."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    t = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n)
    return (time.perf_counter() - t) / n * 1e6


def vehicle(name: str, profile_name: str = "paper"):
    """A shipped airframe under a profile (the paper's: the CLIs' default)."""
    from .analysis.airframe_file import load_airframe
    from .analysis.profiles import profile

    return profile(profile_name, load_airframe(name))


def closed_loop(repeats: int, airframe: str = "paper", failed=(1, 3, 5), controller: str = "paper",
                lqr: str = "paper", profile_name: str = "paper", duration_s: float = 10.0) -> dict:  # fmt: skip
    """Step cost of flight.fly (``failed`` on ``airframe``, ``duration_s`` at 1 kHz, the kill at 2 s) against
    MuJoCo's C loop on the same model (Table 1's 1,3,5 by default; the octocopter's 1,2 beside it).

    ``closed_loop_step_us`` is fly()'s stepping loop alone
    (``FlightRecord.loop_wall_s``: the compiled loop, controller and plant
    terms included); ``flight_setup_ms`` is the rest of fly() (re-trim LP and
    tie-break, allocation, model load, the record); ``c_step_us`` is
    ``mj_step(model, data, nstep=N)`` on the same model, ``bare_step_us`` a
    Python loop of ``mj_step``, both with MuJoCo's profiling timers off as in
    fly()'s loop (:func:`~hexfail_mj.core.libmujoco.timers_off`);
    ``c_step_timers_us`` is the C loop with the timers the Python bindings
    install. Repeats are interleaved and every ratio is taken within a repeat.
    ``controller``, ``lqr``, ``profile_name``: the flight's (the gain is designed once, outside the timing,
    for the paper's LQR).
    """
    from .analysis.lqr import design_lqr
    from .core.libmujoco import timers_off
    from .sim.flight import FlightConfig, fly
    from .sim.model import load_model

    cfg = FlightConfig(failed=failed, airframe=vehicle(airframe, profile_name), controller=controller, lqr=lqr,
                       duration_s=duration_s, at_s=min(2.0, duration_s / 2))  # fmt: skip
    K = design_lqr(p=cfg.airframe).K if lqr == "paper" else None
    steps = int(round(cfg.duration_s / cfg.timestep_s))
    fly(cfg, K=K)  # warm: imports, compiled code loaded
    rows = []
    for _ in range(repeats):
        model = load_model(cfg.airframe)
        with_timers = _c_step_us(model, steps)
        with timers_off():
            c = _c_step_us(model, steps)
            bare = _bare_step_us(model, steps)
        t = time.perf_counter()
        rec = fly(cfg, K=K)
        total = time.perf_counter() - t
        flown = int(round(rec.t_s[-1] / cfg.timestep_s)) if rec.end_reason != "duration" else steps
        loop = rec.loop_wall_s / flown * 1e6  # per step flown (a lost flight ends early)
        rows.append((c, bare, with_timers, loop, total, loop / c, loop / bare))
    med = [statistics.median(col) for col in zip(*rows, strict=True)]
    c, bare, with_timers, loop, total, vs_c, vs_bare = med
    return {
        "c_step_us": c,
        "c_step_timers_us": with_timers,
        "bare_step_us": bare,
        "closed_loop_step_us": loop,
        "closed_loop_vs_c": vs_c,
        "closed_loop_ratio": vs_bare,
        "real_time_factor": 1e6 / loop / 1000.0,
        "flight_setup_ms": 1e3 * (total - loop * steps / 1e6),
        "flight_us_per_step": total / steps * 1e6,
    }


def controller_loops(repeats: int, duration_s: float = 10.0) -> dict:
    """:func:`closed_loop` of Table 1's 1,3,5 for each of :data:`CONTROLLERS`: its step cost and its ratio to
    MuJoCo's C loop (``closed_loop_vs_c``; target <= 1.3x each)."""
    out = {}
    for name, (controller, lqr, prof) in CONTROLLERS.items():
        r = closed_loop(repeats, controller=controller, lqr=lqr, profile_name=prof, duration_s=duration_s)
        out[name] = {k: r[k] for k in ("closed_loop_step_us", "c_step_us", "closed_loop_vs_c")}
    return out
