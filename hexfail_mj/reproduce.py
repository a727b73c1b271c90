"""``python -m hexfail_mj.reproduce --out figures/``: the paper's figure set.

Linear simulations (Eq 35) of Cases 0, 1/2, 3, 4, 5, with the Section 5.1
initial offset and, for Cases 1 and 5, the controllable initial condition of
Sections 5.3.2 and 5.6.2; nonlinear simulations (A1-A12) of Cases 2 and 3
(Section 5.7). One PNG per scenario: states, control inputs, rotor speeds
(see :func:`hexfail_mj.viz.plots.eom_figure`), and a caption where the
commanded yaw moment saw-tooths (:func:`caption`).
A short text summary of each final state is printed, to compare with the
paper's text (docs/findings/paper.md, "Reproducing the paper").

``--sweep`` adds the spin-and-wobble sweep (:mod:`hexfail_mj.results.wobble`):
Cases 3 and 5 against rotor inertia and motor lag, EOM and MuJoCo, one figure
per case and a CSV (docs/method.md, "Spin and wobble").
"""

from __future__ import annotations

import sys

import numpy as np

from .cli import ArgumentParser, UsageError, output_folder, run

__all__ = ["main", "build_parser", "scenarios", "run_scenario", "caption"]

PROG = "python -m hexfail_mj.reproduce"


def scenarios():
    """(name, paper figures, failed motors (1..6), model, controllable_ic)."""
    return [
        ("case0_linear", "Figures 6-8", (), "linear", False),
        ("case1_linear", "Figures 9-11", (1,), "linear", False),
        ("case1_controllable_linear", "Figures 12-14", (1,), "linear", True),
        ("case3_linear", "Figures 15-17", (1, 3), "linear", False),
        ("case4_linear", "Figure 18", (1, 2), "linear", False),
        ("case5_linear", "Figures 19-21", (1, 3, 5), "linear", False),
        ("case5_controllable_linear", "Figures 22-24", (1, 3, 5), "linear", True),
        ("case2_nonlinear", "Figures 26-28", (1, 4), "nonlinear", False),
        ("case3_nonlinear", "Figures 29-31", (1, 3), "nonlinear", False),
    ]


def run_scenario(failed, model: str, controllable_ic: bool, t_end_s: float = 10.0, p=None):
    """Simulate one scenario (``failed``: motor numbers 1..6); returns (record, x0)."""
    from .analysis.airframe import PAPER
    from .analysis.controllability import controllable_initial_condition
    from .analysis.controller import make_controller
    from .analysis.linear_model import input_matrix, state_matrix
    from .analysis.motors import rotor_indices
    from .analysis.simulate import PAPER_X0, simulate_linear, simulate_nonlinear

    p = p or PAPER
    ctrl = make_controller(rotor_indices(failed, p.n_rotors), p, best_effort=True)
    x0 = PAPER_X0.copy()
    if controllable_ic:
        Bc = input_matrix(p) @ ctrl.allocation.realised
        x0 = controllable_initial_condition(x0, state_matrix(p), Bc)
    if model == "linear":
        return simulate_linear(ctrl, p, x0, t_end_s), x0
    return simulate_nonlinear(ctrl, p, x0, t_end_s, rtol=1e-8, atol=1e-10), x0


def caption(rec) -> str | None:
    """A note for a figure whose commanded yaw moment saw-tooths, else None.

    The controller feeds back the heading error wrapped to [-pi, pi)
    (:meth:`hexfail_mj.analysis.controller.Controller.state_error`), so while
    psi runs away (a yaw-released trim spinning up) the commanded
    Delta M_psi = -K Delta x jumps at every half turn of the wrapped error:
    each tooth is one turn of the vehicle. That is the law as specified, not
    a numerical artefact; what the vehicle gets is the realised Delta M_psi.
    """
    psi = rec.x[:, 5]
    turns = float(np.max(np.abs(psi - psi[0]))) / (2 * np.pi)
    if turns < 1.0:
        return None
    realised = float(np.max(np.abs(rec.du[:, 3])))
    commanded = float(np.max(np.abs(rec.du_c[:, 3])))
    return (
        f"ΔM_ψ commanded (-K Δx, up to {commanded:.3g} N m) saw-tooths because the heading error in Δx is wrapped "
        f"to (-π, π]: ψ turns {turns:.0f} times here, and each tooth is one turn; the ramp under the teeth is the "
        f"yaw-rate feedback. The yaw-released allocation cannot produce it: the realised ΔM_ψ stays within "
        f"{realised:.2g} N m."
    )


def build_parser() -> ArgumentParser:
    """The command line of ``reproduce`` (also the source of the documentation's CLI reference)."""
    ap = ArgumentParser(prog=PROG, description="Regenerate the paper's figure set as PNG files.")
    ap.add_argument("--out", default="figures", help="output folder (created if missing)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    ap.add_argument(
        "--sweep",
        action="store_true",
        help="also the spin-and-wobble sweep: Cases 3 and 5 against J_r and motor lag, EOM and MuJoCo, 30 s "
        "(wobble_case3.png, wobble_case5.png, wobble.csv; a few minutes)",
    )
    return ap


def _main(argv) -> int:
    args = build_parser().parse_args(argv)
    if not (args.duration > 0 and np.isfinite(args.duration)):
        raise UsageError("--duration must be a positive number")
    out = output_folder(args.out)
    from .viz.plots import plot_eom

    for name, figs, failed, model, cic in scenarios():
        rec, x0 = run_scenario(failed, model, cic, args.duration)
        motors = ",".join(str(i) for i in failed) or "none"
        title = f"{name.replace('_', ' ')} (failed {motors}; paper {figs})"
        path = plot_eom(rec, out / f"{name}.png", title, caption(rec), failed)
        xf = rec.x[-1]
        print(
            f"{name:<27} {figs:<14} final |pos| {np.linalg.norm(xf[0:3]):9.3g} m  "
            f"psi {xf[5]:+9.3f} rad  r {xf[11]:+8.3f} rad/s  -> {path}"
        )
    if args.sweep:  # last: the paper's figures take seconds, the sweep minutes
        _sweep(out)
    return 0


def _sweep(out, **kw) -> None:
    """The wobble sweep (:func:`hexfail_mj.results.wobble.wobble_sweep`): two figures, a CSV, a summary."""
    import dataclasses

    from .results.wobble import CASES, J_R_GRID, TAU_GRID, wobble_sweep
    from .viz.wobble_plot import plot_wobble

    points = len(kw.get("J_r_grid", J_R_GRID)) * len(kw.get("tau_grid", TAU_GRID))
    sweep = wobble_sweep(progress=_progress_lines(points, len(kw.get("cases", CASES)), kw.get("duration_s", 30.0)),
                         **kw)  # fmt: skip
    for case in sorted({r.case for r in sweep["runs"]}):
        path = plot_wobble(sweep, case, out / f"wobble_{case}.png", f"{case}: spin and wobble vs rotor inertia and "
                           "motor lag (failure at t = 0 from the Section 5.1 offset, window from 3 s)")  # fmt: skip
        print(f"wobble sweep {case:<14} -> {path}")
    names = [f.name for f in dataclasses.fields(sweep["runs"][0])]
    lines = [",".join(names + ["healthy_hover_held", "critical_spin_rad_s"])]
    for r in sweep["runs"]:
        extra = [
            sweep["healthy_held"][(r.J_r, r.motor_tau_s)],
            sweep["critical_spin_rad_s"][(r.case, r.J_r, r.motor_tau_s)],
        ]
        lines.append(",".join("" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)
                              for v in [getattr(r, n) for n in names] + extra))  # fmt: skip
    (out / "wobble.csv").write_text("\n".join(lines) + "\n")
    print(f"wobble sweep table           -> {out / 'wobble.csv'}")


def _progress_lines(points: int, cases: int, duration_s: float, stream=None):
    """The sweep's progress, a line on stderr per grid point (it takes minutes; a bar only showed on a
    terminal): a line before the first, then ``show(fraction)`` after each point."""
    import time

    stream = stream or sys.stderr
    start = time.perf_counter()
    print(f"{PROG}: wobble sweep: {points} grid points (J_r x motor lag), each {cases} cases in MuJoCo and the "
          f"EOM, {duration_s:g} s flights, and the healthy hover", file=stream, flush=True)  # fmt: skip

    def show(fraction: float) -> None:
        done = int(round(fraction * points))
        wall = time.perf_counter() - start
        left = wall / done * (points - done) if done else float("nan")
        print(f"{PROG}: wobble sweep: {done} of {points} grid points done in {wall:.0f} s (about {left:.0f} s left)",
              file=stream, flush=True)  # fmt: skip

    return show


def main(argv: list[str] | None = None) -> int:
    return run(PROG, lambda: _main(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
