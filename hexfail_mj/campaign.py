"""``python -m hexfail_mj.campaign``: Monte Carlo failure campaigns on ``mujoco.batch.Batch``.

Every run of a campaign steps in one Batch (MuJoCo 4's thread pool); one
vectorised copy of the paper's controller serves them all. Each run draws
an initial offset around Section 5.1's, a kill time, and optionally a plant
mass and inertia spread (the controller keeps the nominal model, as a real
one would). Verdicts and metrics come from the same functions as a single
``fly`` (:mod:`hexfail_mj.results.metrics`), reduced step by step.

Example::

    python -m hexfail_mj.campaign --fail all --runs 200
    python -m hexfail_mj.campaign --fail 1,3,5 --fail 1 --runs 50 --mass-spread 0.02 --json

Ctrl-C stops the campaign and keeps the results of the sets all of whose
runs had already ended.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from .cli import ArgumentParser, UsageError, format_set, parse_rotor_set, run

__all__ = [
    "CampaignConfig",
    "Scenario",
    "BatchResult",
    "draw_scenarios",
    "run_batch",
    "RunningMetrics",
    "summarize",
    "main",
]

PROG = "python -m hexfail_mj.campaign"

#: One standard deviation of the random initial offset per state, times
#: --offset-scale: the magnitude of Section 5.1's offset (0.02 where it is 0).
OFFSET_SIGMA = np.array([0.02, 0.02, 0.1, 0.05, 0.05, 0.1, 0.01, 0.01, 0.1, 0.02, 0.02, 0.02])


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One run: failure set (0-based), kill time, initial offset, plant scaling."""

    failed: tuple[int, ...]
    at_s: float
    x0: tuple[float, ...]
    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class CampaignConfig:
    sets: tuple[tuple[int, ...], ...]
    runs: int = 100
    seed: int = 0
    duration_s: float = 10.0
    offset_scale: float = 0.5
    kill_window_s: tuple[float, float] = (1.5, 2.5)
    detect_delay_s: float = 0.02
    mass_spread: float = 0.0
    inertia_spread: float = 0.0
    threads: int = 0
    torque_spread_nm: float = 1e-3


def draw_scenarios(cfg: CampaignConfig, timestep_s: float = 0.001) -> list[Scenario]:
    """All runs of a campaign, reproducible from ``cfg.seed`` (set by set, run by run)."""
    from .analysis.simulate import PAPER_X0

    rng = np.random.default_rng(cfg.seed)
    out = []
    for failed in cfg.sets:
        for _ in range(cfg.runs):
            x0 = PAPER_X0 + cfg.offset_scale * OFFSET_SIGMA * rng.standard_normal(12)
            at = rng.uniform(*cfg.kill_window_s)
            at = round(at / timestep_s) * timestep_s
            m = 1.0 + cfg.mass_spread * rng.uniform(-1, 1)
            inertia = tuple(float(v) for v in 1.0 + cfg.inertia_spread * rng.uniform(-1, 1, 3))
            torque = tuple(float(v) for v in cfg.torque_spread_nm * rng.standard_normal(3))
            out.append(Scenario(tuple(failed), float(at), tuple(float(v) for v in x0), float(m), inertia, torque))
    return out


class RunningMetrics:
    """The reductions of :func:`hexfail_mj.results.metrics.flight_metrics`, over many runs at once.

    Monotone stand-ins are kept per control sample (squared position error;
    cos(tilt) = cos(phi) cos(theta), which is R_33 of the attitude) and turned
    into metres and degrees once, at the end. Per-step arrays are laid out
    run-last (quantity, run), as the campaign loop computes them.
    """

    def __init__(self, n: int, n_rotors: int, setpoint: np.ndarray, period_s: float):
        self.setpoint = setpoint
        self.period_s = period_s
        self.max_err2 = np.zeros(n)
        self.min_cos_tilt = np.ones(n)
        self.peak = np.zeros((n_rotors, n))
        self.sat = np.zeros(n)
        self.last_x = np.zeros((n, 12))

    def update(self, err2, cos_tilt, omega, saturated, mask) -> None:
        """One control sample of every run; only the runs in ``mask`` count.

        err2, cos_tilt, saturated, mask : (n,); omega : (n_rotors, n) produced rotor speeds.
        """
        np.maximum(self.max_err2, err2, out=self.max_err2, where=mask)
        np.minimum(self.min_cos_tilt, cos_tilt, out=self.min_cos_tilt, where=mask)
        np.maximum(self.peak, omega, out=self.peak, where=mask)
        np.add(self.sat, saturated, out=self.sat, where=mask)

    def update_runs(self, idx, x, omega, saturated) -> None:
        """One sample of the runs ``idx`` given as paper states x (m, 12), omega (n_rotors, m)."""
        d = x[:, 0:3] - self.setpoint[0:3]
        self.max_err2[idx] = np.maximum(self.max_err2[idx], np.einsum("ij,ij->i", d, d))
        self.min_cos_tilt[idx] = np.minimum(self.min_cos_tilt[idx], np.cos(x[:, 3]) * np.cos(x[:, 4]))
        self.peak[:, idx] = np.maximum(self.peak[:, idx], omega)
        self.sat[idx] += saturated
        self.last_x[idx] = x

    def metrics(self, i: int) -> dict[str, float]:
        from .results.metrics import heading_error, metrics_dict, position_error, speed

        x = self.last_x[i]
        return metrics_dict(
            np.sqrt(self.max_err2[i]),
            position_error(x, self.setpoint),
            np.degrees(np.arccos(np.clip(self.min_cos_tilt[i], -1.0, 1.0))),
            x[11],
            heading_error(x, self.setpoint),
            self.peak[:, i].max(),
            self.sat[i] * self.period_s,
            speed(x),
        )


#: numpy's clip ufunc, without np.clip's Python wrapper (it costs as much as the work)
_clip = np._core.umath.clip if hasattr(np, "_core") else np.clip


def _paper_states_from_xmat(qpos, qvel, R, out=None):
    """Vectorised paper state from qpos (N, 7), qvel (N, 6) and a current xmat (N, 9).

    The same arithmetic as frames.paper_states, from MuJoCo's rotation matrix;
    ``out`` (N, 12) is filled in place when given.
    """
    X = np.empty((qpos.shape[0], 12)) if out is None else out
    Rm = R.reshape(-1, 3, 3)
    np.negative(qpos[:, 0:3], out=X[:, 0:3])
    X[:, 0] = qpos[:, 0]
    np.arctan2(R[:, 7], R[:, 8], out=X[:, 3])
    np.arcsin(_clip(R[:, 6], -1.0, 1.0), out=X[:, 4])
    np.arctan2(-R[:, 3], R[:, 0], out=X[:, 5])
    np.einsum("nji,nj->ni", Rm, qvel[:, 0:3], out=X[:, 6:9])  # R^T v: body FLU velocity
    X[:, 7:9] *= -1.0
    np.negative(qvel[:, 3:6], out=X[:, 9:12])
    X[:, 9] = qvel[:, 3]
    return X


@dataclasses.dataclass
class BatchResult:
    """metrics and end reason per run; ``done``: runs that ended (crashed or ran
    their full duration); ``interrupted``: Ctrl-C stopped the batch."""

    metrics: list
    reasons: list
    wall_s: float
    done: np.ndarray
    interrupted: bool


def run_batch(
    scenarios, duration_s=10.0, threads=0, p=None, progress=None, altitude_m=2.0, detect_delay_s=0.0
) -> BatchResult:
    """Fly all scenarios together in one ``mujoco.batch.Batch`` on ``threads`` threads (0: all cores).

    The controller is the paper's (healthy LQR gain, re-trim and allocation
    per failure set, heading-frame position error), vectorised over the runs
    and evaluated between Batch steps; the physics is that of
    :func:`hexfail_mj.sim.flight.fly` with Euler at 1 ms and control at 1 kHz.
    ``progress(fraction)`` is called now and then.
    """
    return _fly_group(scenarios, duration_s, threads, p, progress, altitude_m, detect_delay_s)


def _fly_group(scenarios, duration_s, threads, p, progress, altitude_m, detect_delay_s) -> BatchResult:
    """One Batch of scenarios, stepped with the vectorised controller (see run_batch)."""
    import mujoco
    from mujoco.batch import Batch

    from .analysis.controller import make_controller
    from .analysis.lqr import design_lqr
    from .analysis.params import HexParams
    from .sim.frames import mujoco_state
    from .sim.model import load_model, rotor_ids

    p = p or HexParams()
    N = len(scenarios)
    K = design_lqr(p=p).K
    model = load_model(p)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    dt = model.opt.timestep
    setpoint = np.array([0.0, 0.0, -altitude_m, 0.0])
    healthy = make_controller((), p, K=K, setpoint=setpoint)
    per_set = {}
    for s in scenarios:
        if s.failed not in per_set:
            per_set[s.failed] = (
                make_controller(s.failed, p, K=K, setpoint=setpoint, best_effort=True) if s.failed else healthy
            )

    # Omega_r = trim + R_a M (-K dx): K is common, so u_c = -K dx is one product
    # for all runs and only the 6 x 4 allocations R_a M differ per run.
    # Per-step arrays are (quantity, run): contiguous rows for numpy.
    minusK = -np.asarray(K)
    n_rot = healthy.omega_r_bar.size
    A_act = np.repeat(healthy.RaM[:, :, None], N, axis=2)  # (6, 4, N), the controller in use
    A_post = np.stack([per_set[s.failed].RaM for s in scenarios], axis=2)
    wr_bar = np.repeat(healthy.omega_r_bar[:, None], N, axis=1)  # (6, N)
    wr_post = np.stack([per_set[s.failed].omega_r_bar for s in scenarios], axis=1)
    wr_max = healthy.omega_r_max
    n_steps = int(round(duration_s / dt))
    kill = np.array([int(round(s.at_s / dt)) if s.failed else n_steps + 2 for s in scenarios])
    count_from = np.where([bool(s.failed) for s in scenarios], kill, 0)  # metrics after the kill
    switch = kill + int(round(detect_delay_s / dt))
    switch_at = {}
    for i, k in enumerate(switch):
        switch_at.setdefault(int(k), []).append(i)

    batch = Batch(model, N, nthread=threads, persistent=True)
    body = model.body("hexacopter").id
    acts = rotor_ids(model)
    ctrlrange = batch.expand("actuator_ctrlrange")
    if any(s.mass_scale != 1.0 or s.inertia_scale != (1.0, 1.0, 1.0) for s in scenarios):
        mass, inertia = batch.expand("body_mass"), batch.expand("body_inertia")
        mass[:, body] *= np.array([s.mass_scale for s in scenarios])
        inertia[:, body] *= np.array([s.inertia_scale for s in scenarios])
        batch.set_const()
    batch.reset(keyframe=np.full(N, model.key("hover").id), stage=mujoco.mjtStage.mjSTAGE_NONE.value)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    for i, s in enumerate(scenarios):
        x = np.asarray(s.x0, dtype=float).copy()
        x[2] += setpoint[2]
        qpos[i, :7], qvel[i, :6] = mujoco_state(x)
    batch.forward()
    ctrl, xfrc, xmat, ncon = batch.bind("ctrl"), batch.bind("xfrc_applied"), batch.bind("xmat"), batch.bind("ncon")
    dead_masks = {}
    for i, s in enumerate(scenarios):
        dead_masks.setdefault(s.failed, []).append(i)
    kill_at = {}
    for i, k in enumerate(kill):
        kill_at.setdefault(int(k), []).append(i)

    tau_flu = np.array([s.torque_nm for s in scenarios]) * np.array([1.0, -1.0, -1.0])  # FRD -> FLU
    disturbed = bool(np.any(tau_flu))
    tau_flu_T = np.ascontiguousarray(tau_flu.T)
    acc = RunningMetrics(N, n_rot, setpoint, dt)
    alive = np.ones((n_rot, N))
    done = np.zeros(N, dtype=bool)
    counting = count_from == 0  # metrics after the kill (healthy runs: from the start), until the end
    end_reason = np.array(["duration"] * N, dtype=object)
    sat_prev = np.zeros(N, dtype=bool)
    b, KT, KD = p.b, p.K_T, p.K_D
    sx, sy, sz, spsi = setpoint
    sp_mj = np.array([sx, -sy, -sz])[:, None]  # the setpoint in MuJoCo's z-up world
    RT, QT, VT = np.empty((9, N)), np.empty((3, N)), np.empty((6, N))
    DX = np.empty((12, N))
    R3, vw, zb = RT.reshape(3, 3, N), VT[0:3], RT[2::3]  # R[j][i] = R3[j, i]; zb: body z in world
    t0 = time.perf_counter()
    ids = np.arange(N)
    live = ids
    interrupted = False
    VEL = mujoco.mjtStage.mjSTAGE_VEL.value
    two_pi = 2 * np.pi
    gc_was_on = gc.isenabled()
    gc.disable()  # the loop makes no reference cycles; the collector would only rescan
    try:
        for k in range(n_steps + 1):
            if k in kill_at:
                i = np.array(kill_at[k])
                for j in i:
                    failed = list(scenarios[j].failed)
                    ctrlrange[j, acts[failed]] = 0.0
                    alive[failed, j] = 0.0
                counting[i] = True
            if k in switch_at:  # the controller learns of the failure
                i = np.array(switch_at[k])
                A_act[:, :, i], wr_bar[:, i] = A_post[:, :, i], wr_post[:, i]
            if live.size == 0:
                break
            np.copyto(RT, xmat[:, body].T)
            np.copyto(QT, qpos[:, 0:3].T)
            np.copyto(VT, qvel[:, 0:6].T)
            # --- the paper's controller, vectorised (controller.Controller.rotor_speeds):
            # Delta x with the position error in the heading frame, then Figure 4 ---
            psi = np.arctan2(-RT[3], RT[0])
            c, s_ = np.cos(psi), np.sin(psi)
            ex, ey = QT[0] - sx, (-sy) - QT[1]
            np.multiply(c, ex, out=DX[0])
            DX[0] += s_ * ey
            np.multiply(c, ey, out=DX[1])
            DX[1] -= s_ * ex
            np.subtract(-sz, QT[2], out=DX[2])
            np.arctan2(RT[7], RT[8], out=DX[3])
            np.arcsin(_clip(RT[6], -1.0, 1.0), out=DX[4])
            np.subtract(psi, spsi - np.pi, out=DX[5])
            np.remainder(DX[5], two_pi, out=DX[5])
            DX[5] -= np.pi
            np.einsum("jin,jn->in", R3, vw, out=DX[6:9])  # R^T v: body FLU velocity
            DX[7:9] *= -1.0
            DX[9] = VT[3]
            np.negative(VT[4:6], out=DX[10:12])
            wr = wr_bar + np.einsum("ijn,jn->in", A_act, minusK @ DX)
            om = _clip(wr, 0.0, wr_max)
            saturated = (om != wr).any(axis=0)  # clipped at 0 or sqrt(omega_max), as flight.fly counts it
            om *= om
            # --- metrics, on the runs that count ---
            d = QT - sp_mj
            acc.update(np.einsum("in,in->n", d, d), RT[8], om * alive, saturated, counting)
            sat_prev = saturated
            if k == n_steps:
                i = live[counting[live]]
                acc.last_x[i] = _paper_states_from_xmat(qpos[i], qvel[i], xmat[i, body])
                done[live] = True
                break
            om *= om
            om *= b
            ctrl[:] = om.T  # runs that ended are not stepped: their ctrl does not matter
            # --- Eq 8-9 in world coordinates, as in flight.fly ---
            V = np.sqrt(np.einsum("in,in->n", vw, vw))
            vz_b = DX[8] * -KT  # v . z_b: the body-z velocity (FLU), the negated paper w
            V *= KD
            V += KT
            F = zb * vz_b
            F -= vw * V
            xfrc[:, body, 0:3] = F.T
            if disturbed:  # constant body torque, to world
                xfrc[:, body, 3:6] = np.einsum("ijn,jn->ni", R3, tau_flu_T)
            batch.step(ids=None if live is ids else live, stage=VEL)
            # --- end of flight: ground contact or loss of attitude (flight.fly's order) ---
            ended = (ncon > 0) | (xmat[:, body, 8] < 0.0)
            if live is not ids:
                ended &= ~done
            if ended.any():
                crashed = np.flatnonzero(ended)
                upside = xmat[crashed, body, 8] < 0.0
                end_reason[crashed] = np.where(upside, "attitude_lost", "ground_contact")
                done[crashed] = True
                live = ids[~done]
                # the final sample at the end of the flight, as flight.fly records it
                i = crashed[(k + 1 >= count_from[crashed])]
                if i.size:
                    xc = _paper_states_from_xmat(qpos[i], qvel[i], xmat[i, body])
                    omc = np.clip(wr[:, i], 0.0, wr_max) ** 2 * alive[:, i]
                    acc.update_runs(i, xc, omc, sat_prev[i])
                counting[crashed] = False
            if progress is not None and k % 200 == 0:
                progress(k / n_steps)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if gc_was_on:
            gc.enable()
    wall = time.perf_counter() - t0
    if progress is not None and not interrupted:
        progress(1.0)
    return BatchResult([acc.metrics(i) for i in range(N)], list(end_reason), wall, done, interrupted)


def summarize(scenarios, metrics, reasons, sets, p=None) -> list[dict]:
    """The per-set table: counts of each verdict and percentiles of the metrics."""
    from .analysis.classification import analyze_set
    from .results.metrics import verdict_of

    out = []
    for failed in sets:
        rows = [i for i, s in enumerate(scenarios) if s.failed == tuple(failed)]
        if not rows:
            continue
        verdicts = [verdict_of(metrics[i], reasons[i]) for i in rows]
        entry = {
            "failed": [i + 1 for i in failed],
            "classification": analyze_set(failed, p, subspace=False).classification if failed else "full",
            "runs": len(rows),
            "recovered": verdicts.count("recovered"),
            "yaw_sacrificed": verdicts.count("yaw_sacrificed"),
            "lost": verdicts.count("lost"),
        }
        for key in ("max_position_error_m", "max_tilt_deg", "peak_rotor_speed_rad_s", "final_position_error_m"):
            vals = np.array([metrics[i][key] for i in rows])
            entry[key] = {"p50": float(np.percentile(vals, 50)), "p95": float(np.percentile(vals, 95))}
        out.append(entry)
    return out


def _representatives() -> list[tuple[int, ...]]:
    from .analysis.classification import symmetry_classes

    reps: dict[int, tuple[int, ...]] = {}
    for s, c in sorted(symmetry_classes().items(), key=lambda kv: (len(kv[0]), kv[0])):
        if c and c not in reps:
            reps[c] = s
    return [reps[c] for c in sorted(reps)]


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp.{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _table(rows) -> str:
    head = (
        f"{'failed':<12} {'class':<15} {'runs':>5} {'recov':>6} {'yaw':>6} {'lost':>6}   "
        f"{'err p50/p95 [m]':>17}   {'tilt p50/p95 [deg]':>18}   {'peak p50/p95 [rad/s]':>20}"
    )
    lines = [head]
    for r in rows:
        e, t, w = r["max_position_error_m"], r["max_tilt_deg"], r["peak_rotor_speed_rad_s"]
        lines.append(
            f"{format_set([i - 1 for i in r['failed']]):<12} {r['classification']:<15} {r['runs']:>5} "
            f"{r['recovered']:>6} {r['yaw_sacrificed']:>6} {r['lost']:>6}   {e['p50']:>8.3g}/{e['p95']:<8.3g}"
            f"   {t['p50']:>8.3g}/{t['p95']:<9.3g}   {w['p50']:>9.0f}/{w['p95']:<10.0f}"
        )
    return "\n".join(lines)


def _csv(rows) -> str:
    keys = ["max_position_error_m", "max_tilt_deg", "peak_rotor_speed_rad_s", "final_position_error_m"]
    head = ["failed", "classification", "runs", "recovered", "yaw_sacrificed", "lost"] + [
        f"{k}_{q}" for k in keys for q in ("p50", "p95")
    ]
    lines = [",".join(head)]
    for r in rows:
        vals = [
            "-".join(str(i) for i in r["failed"]) or "none",
            r["classification"],
            r["runs"],
            r["recovered"],
            r["yaw_sacrificed"],
            r["lost"],
        ] + [f"{r[k][q]:.6g}" for k in keys for q in ("p50", "p95")]
        lines.append(",".join(str(v) for v in vals))
    return "\n".join(lines) + "\n"


def _plot(scenarios, metrics, reasons, sets, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .results.metrics import verdict_of
    from .viz.plots import save_atomic

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
    labels = [format_set(s) for s in sets]
    for ax, key, unit in zip(
        axes, ("max_position_error_m", "max_tilt_deg", "peak_rotor_speed_rad_s"), ("m", "deg", "rad/s"), strict=True
    ):
        data = [[metrics[i][key] for i, s in enumerate(scenarios) if s.failed == tuple(f)] for f in sets]
        ax.boxplot(data, orientation="horizontal", tick_labels=labels, showfliers=True)
        ax.set_xscale("log" if key == "max_position_error_m" else "linear")
        ax.set_xlabel(f"{key} [{unit}]")
        ax.grid(True, alpha=0.3)
    lost = [
        sum(verdict_of(metrics[i], reasons[i]) == "lost" for i, s in enumerate(scenarios) if s.failed == tuple(f))
        for f in sets
    ]
    axes[0].set_title("lost runs: " + ", ".join(f"{lab}: {n}" for lab, n in zip(labels, lost, strict=True)), fontsize=7)
    fig.tight_layout()
    try:
        save_atomic(fig, path)
    finally:
        plt.close(fig)


def _parse(argv) -> tuple[CampaignConfig, Path, bool]:
    ap = ArgumentParser(prog=PROG, description="Monte Carlo campaign of hexacopter motor failures.")
    ap.add_argument(
        "--fail",
        action="append",
        default=None,
        help="failure set, e.g. 1,3,5 (repeatable); 'all': one per symmetry class; 'none': healthy",
    )
    ap.add_argument("--runs", type=int, default=100, help="runs per set (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=10.0, help="flight length [s] (default 10)")
    ap.add_argument("--offset-scale", type=float, default=0.5, help="spread of the initial offset (default 0.5)")
    ap.add_argument("--kill-window", default="1.5,2.5", help="kill time drawn uniformly in A,B seconds")
    ap.add_argument(
        "--detect-delay",
        type=float,
        default=0.02,
        help="kill to controller switch [s] (default 0.02; fly's default is the paper's 0)",
    )
    ap.add_argument("--mass-spread", type=float, default=0.0, help="plant mass x (1 +- f), uniform (default 0)")
    ap.add_argument("--inertia-spread", type=float, default=0.0, help="plant inertia x (1 +- f) per axis")
    ap.add_argument(
        "--torque-spread",
        type=float,
        default=1e-3,
        help="constant body torque per run, N(0, s) per axis [N m] (default 1e-3: a 0.04 mm CoM offset)",
    )
    ap.add_argument("--threads", type=int, default=0, help="Batch threads (0: all cores)")
    ap.add_argument("--out", default="campaign", help="folder for campaign.csv/.json/.png and runs.csv")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)
    if not args.fail:
        raise UsageError("give at least one --fail (a set like 1,3,5, 'all' or 'none')")
    sets: list[tuple[int, ...]] = []
    for f in args.fail:
        for s in _representatives() if f.strip().lower() == "all" else [parse_rotor_set(f)]:
            if s not in sets:
                sets.append(s)
    if not 1 <= args.runs <= 100_000:
        raise UsageError(f"--runs must be between 1 and 100000, got {args.runs}")
    if not (math.isfinite(args.duration) and 0 < args.duration <= 600):
        raise UsageError("--duration must be in (0, 600] seconds")
    try:
        a, b = (float(v) for v in args.kill_window.split(","))
    except ValueError:
        raise UsageError(f"--kill-window {args.kill_window!r}: expected two numbers A,B") from None
    if not (0 <= a <= b <= args.duration):
        raise UsageError(f"--kill-window {args.kill_window!r}: need 0 <= A <= B <= duration")
    for name in ("offset_scale", "mass_spread", "inertia_spread", "detect_delay", "torque_spread"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise UsageError(f"--{name.replace('_', '-')} must be >= 0")
    if args.mass_spread >= 1 or args.inertia_spread >= 1:
        raise UsageError("--mass-spread and --inertia-spread must be below 1")
    if args.threads < 0:
        raise UsageError("--threads must be >= 0")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out!r} exists and is not a folder")
    if not os.access(out if out.exists() else (out.parent if str(out.parent) else Path(".")), os.W_OK):
        raise UsageError(f"--out {args.out!r} is not writable")
    if b + args.detect_delay > args.duration:
        raise UsageError("--kill-window end plus --detect-delay must not exceed --duration")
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
    )
    return cfg, out, args.json


def _progress_bar():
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


def _main(argv) -> int:
    cfg, out, as_json = _parse(argv)
    scenarios = draw_scenarios(cfg)
    res = run_batch(scenarios, cfg.duration_s, cfg.threads, progress=_progress_bar(), detect_delay_s=cfg.detect_delay_s)
    metrics, reasons, wall, interrupted = res.metrics, res.reasons, res.wall_s, res.interrupted
    # a set is finished when every one of its runs has ended
    finished = [f for f in cfg.sets if all(res.done[i] for i, s in enumerate(scenarios) if s.failed == f)]
    if interrupted:
        print(f"{PROG}: interrupted; {len(finished)} of {len(cfg.sets)} sets had finished", file=sys.stderr)
    keep = [i for i, s in enumerate(scenarios) if s.failed in finished]
    scenarios = [scenarios[i] for i in keep]
    metrics = [metrics[i] for i in keep]
    reasons = [reasons[i] for i in keep]
    rows = summarize(scenarios, metrics, reasons, finished)
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "sets": rows,
        "seed": cfg.seed,
        "runs_per_set": cfg.runs,
        "duration_s": cfg.duration_s,
        "detect_delay_s": cfg.detect_delay_s,
        "torque_spread_nm": cfg.torque_spread_nm,
        "wall_s": wall,
        "sim_s_per_wall_s": len(res.metrics) * cfg.duration_s / wall if wall > 0 and not interrupted else None,
        "interrupted": interrupted,
    }
    _write_atomic(out / "campaign.json", json.dumps(summary, indent=1) + "\n")
    _write_atomic(out / "campaign.csv", _csv(rows))
    from .results.metrics import metrics_dict, verdict_of

    run_lines = ["failed,at_s,mass_scale,end_reason,verdict," + ",".join(metrics_dict(*[0] * 8))]
    for s, m, r in zip(scenarios, metrics, reasons, strict=True):
        run_lines.append(
            ",".join(
                [format_set(s.failed).replace(",", "-"), f"{s.at_s:.3f}", f"{s.mass_scale:.4f}", r, verdict_of(m, r)]
                + [f"{v:.6g}" for v in m.values()]
            )
        )
    _write_atomic(out / "runs.csv", "\n".join(run_lines) + "\n")
    if finished:
        _plot(scenarios, metrics, reasons, finished, out / "campaign.png")
    if as_json:
        print(json.dumps(summary, indent=1))
    else:
        print(_table(rows))
        rate = summary["sim_s_per_wall_s"] or 0.0
        print(
            f"{len(res.metrics)} runs x {cfg.duration_s:g} s in {wall:.1f} s wall "
            f"({rate:.0f} sim-s per wall-s); results in {out}"
        )
    return 130 if interrupted else 0


def main(argv: list[str] | None = None) -> int:
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
