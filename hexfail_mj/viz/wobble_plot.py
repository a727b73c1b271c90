"""The spin-and-wobble sweep as one figure per case (:func:`hexfail_mj.results.wobble.wobble_sweep`)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

__all__ = ["plot_wobble", "wobble_figure", "FIGSIZE", "DPI", "FONT_PT"]

PANELS = (
    ("peak_tilt_deg", "peak tilt [deg]", "symlog"),
    ("rms_tilt_deg", "RMS tilt [deg]", "symlog"),
    ("altitude_offset_m", "mean altitude offset, up + [m]", "symlog"),
    ("final_yaw_rate_rad_s", "|final yaw rate| [rad/s]", "linear"),
)
#: The figure's size [in] and resolution [dpi]: 1300 x 820 pixels, its text at FONT_PT or more at 100 %.
FIGSIZE, DPI, FONT_PT = (13.0, 8.2), 100, 10.0
#: MuJoCo solid, the EOM dashed.
MODEL_STYLES = (("mujoco", "-", "MuJoCo"), ("eom", "--", "EOM (A1-A12 with motors)"))


def _inertia(J: float) -> str:
    return "J_r = 0" if J == 0 else f"J_r = {J * 1e4:g}e-4 kg m²"


def wobble_figure(sweep: dict, case: str, title: str):
    """The four metrics of one case against the motor time constant and the healthy-hover map.

    Two rows of three axes: peak tilt, RMS tilt, altitude offset; the final yaw rate (with the attitude
    loop's critical spin rate dotted), the healthy hover per grid point, and the legends. One colour per
    rotor inertia J_r, MuJoCo solid and the EOM dashed; runs that were lost are crosses (their metrics
    cover the flight up to the loss), MuJoCo runs refused by ``FlightConfig.validate`` (J_r > 0 with a lag
    under the sampled yaw loop's limit) hollow squares (flown anyway). Zero is drawn at zero (symmetric-log
    axes where a metric spans decades). Every text is at least :data:`FONT_PT` points.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    runs = [r for r in sweep["runs"] if r.case == case]
    Js = sorted({r.J_r for r in runs})
    taus = sorted({r.motor_tau_s for r in runs})
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(Js)))
    with plt.rc_context({"font.size": FONT_PT + 1, "axes.titlesize": FONT_PT + 1, "legend.fontsize": FONT_PT + 1,
                         "xtick.labelsize": FONT_PT, "ytick.labelsize": FONT_PT}):  # fmt: skip
        fig, grid = plt.subplots(2, 3, figsize=FIGSIZE, dpi=DPI)
        axes = [grid[0, 0], grid[0, 1], grid[0, 2], grid[1, 0]]
        for ax, (key, label, scale) in zip(axes, PANELS, strict=True):
            for J, colour in zip(Js, colours, strict=True):
                for model, style, _ in MODEL_STYLES:
                    sel = sorted((r for r in runs if r.J_r == J and r.model == model), key=lambda r: r.motor_tau_s)
                    if not sel:
                        continue
                    tau_ms = np.array([r.motor_tau_s * 1e3 for r in sel])
                    v = np.array([getattr(r, key) for r in sel])
                    v = np.abs(v) if key == "final_yaw_rate_rad_s" else v
                    ax.plot(tau_ms, v, style, color=colour, lw=2.0)
                    lost = np.array([r.lost_s is not None for r in sel])
                    ax.plot(tau_ms[lost], v[lost], "x", color=colour, ms=10, mew=2.5)
                    refused = np.array([r.refused for r in sel])
                    ax.plot(tau_ms[refused], v[refused], "s", mfc="none", color=colour, ms=10, mew=1.5)
                if key == "final_yaw_rate_rad_s":
                    crit = [(t * 1e3, sweep["critical_spin_rad_s"].get((case, J, t), math.inf)) for t in taus if t > 0]
                    ax.plot([c[0] for c in crit], [c[1] for c in crit], ":", marker=".", color=colour, lw=2)
            ax.set_xlabel("motor time constant [ms]")
            ax.set_ylabel(label)
            if scale == "symlog":  # decades, and a zero at zero (a log axis has none)
                ax.set_yscale("symlog", linthresh=1e-2 if key != "altitude_offset_m" else 1e-3)
                if key != "altitude_offset_m":
                    ax.set_ylim(bottom=0.0)
            ax.grid(True, alpha=0.3)
        axes[3].set_ylim(0, 400)
        axes[3].set_title("dotted: critical spin rate of the attitude loop\n(frozen-r linearisation)")
        _healthy_panel(grid[1, 1], sweep["healthy_held"], Js, taus)
        leg = grid[1, 2]
        leg.axis("off")
        inertia = [Line2D([], [], color=c, lw=3, label=_inertia(J)) for J, c in zip(Js, colours, strict=True)]
        first = leg.legend(handles=inertia, title="rotor inertia", loc="upper left", frameon=False)
        leg.add_artist(first)
        marks = [Line2D([], [], color="k", ls=style, lw=2, label=name) for _, style, name in MODEL_STYLES] + [
            Line2D([], [], color="k", ls="none", marker="x", ms=10, mew=2.5, label="lost"),
            Line2D([], [], color="k", ls="none", marker="s", mfc="none", ms=10, label="refused by validate()"),
        ]
        leg.legend(handles=marks, title="model and marks", loc="lower left", frameon=False)
        fig.suptitle(title, fontsize=FONT_PT + 2)
        fig.tight_layout()
    return fig


def plot_wobble(sweep: dict, case: str, path, title: str) -> Path:
    """Save :func:`wobble_figure` as a PNG; returns the path."""
    import matplotlib.pyplot as plt

    from .plots import save_atomic

    fig = wobble_figure(sweep, case, title)
    try:
        return save_atomic(fig, path, dpi=DPI)
    finally:
        plt.close(fig)


def _healthy_panel(ax, held: dict, Js, taus) -> None:
    """Whether the healthy vehicle holds its hover at each grid point, with the counter-torque limit."""
    for J in Js:
        for t in taus:
            ok = held.get((J, t))
            if ok is not None:
                ax.plot(t * 1e3, J * 1e4, "o" if ok else "x", color="#2a9d3f" if ok else "#c0392b", ms=10, mew=2.5)
    J_fine = np.linspace(0.0, max(Js) if Js else 3e-4, 50)
    ax.plot(_yaw_loop_limit_ms(float(J_fine[-1])), J_fine * 1e4, "k:", lw=2)
    ax.set_xlim(-3, max(taus) * 1e3 + 5 if taus else 55)
    ax.set_xlabel("motor time constant [ms]")
    ax.set_ylabel("J_r [1e-4 kg m²]")
    ax.set_title("healthy hover (MuJoCo): o held, x not;\ndotted: sampled yaw-loop limit (Eq 16)")
    ax.grid(True, alpha=0.3)


@functools.lru_cache(maxsize=8)
def _yaw_loop_limit_ms(J_max: float) -> list:
    """The sampled yaw-loop limit (:func:`~hexfail_mj.analysis.rotor_dynamics.min_motor_tau_s`, Eq 16) [ms] at
    50 rotor inertias from 0 to ``J_max``: the same curve on every case's figure, solved once (an LQR each)."""
    from ..analysis.profiles import PAPER
    from ..analysis.rotor_dynamics import min_motor_tau_s

    return [min_motor_tau_s(PAPER.replace(J_r=float(J))) * 1e3 for J in np.linspace(0.0, J_max, 50)]
