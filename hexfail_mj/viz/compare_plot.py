"""Overlay plot of several controllers flying the same scenario (``python -m hexfail_mj.compare``).

Three overlay axes over time, one colour and one line style per controller:
position error about the setpoint [m], tilt [deg], yaw rate r [rad/s]. A
controller drawn after one whose series it repeats says so in that axis's
legend ("identical to ..."), and its dashes, narrower than the earlier line,
let both show. Below them, one rotor-speed axis per controller, a colour per
motor (as in ``fly --plot``), dead motors dashed from the kill on. The kill is
marked on every axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..results.metrics import position_error, tilt_deg
from .plots import KILL_STYLE, _legend_outside, _plt, _rotor_lines, save_atomic

__all__ = ["compare_figure", "plot_compare", "CONTROLLER_COLOURS", "CONTROLLER_STYLES", "same_series"]

#: One colour per controller, in the order given.
CONTROLLER_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
#: One line style per controller, in the order given: later ones dashed, so that a line drawn over an
#: earlier one leaves it visible between its dashes.
CONTROLLER_STYLES = ("-", "--", "-.", ":", (0, (6, 2, 1, 2, 1, 2)), (0, (2, 2)))


def _width(k: int) -> float:
    """Line width of controller k: narrower for later ones, so that an earlier line shows around a later one."""
    return max(3.2 - 0.6 * k, 1.0)


def same_series(t_a, y_a, t_b, y_b) -> bool:
    """Whether two series are the same curve: the same samples and values equal to 1e-9 of their scale."""
    if len(t_a) != len(t_b) or not np.array_equal(t_a, t_b):
        return False
    scale = max(float(np.nanmax(np.abs(y_a), initial=0.0)), 1e-12)
    return bool(np.allclose(y_a, y_b, rtol=0.0, atol=1e-9 * scale, equal_nan=True))


def compare_figure(records, names, title: str = ""):
    """The matplotlib Figure of ``records`` (FlightRecord each) labelled ``names``.

    Returns a Figure with 3 + len(records) axes sharing time: position error, tilt, yaw rate (one line per
    controller, its legend entry "name (identical to other)" where it repeats an earlier controller's series),
    then each controller's rotor speeds (one colour per motor; failed motors dashed from the kill on).
    """
    plt = _plt()
    n = len(records)
    fig, axes = plt.subplots(3 + n, 1, figsize=(10, 7.2 + 1.9 * n), sharex=True,
                             gridspec_kw={"height_ratios": [1.0] * 3 + [0.8] * n})  # fmt: skip
    labels = ("position error [m]", "tilt [deg]", "yaw rate r [rad/s]")
    series = (
        lambda rec: position_error(rec.x, rec.setpoint),
        lambda rec: tilt_deg(rec.x),
        lambda rec: rec.x[:, 11],
    )
    for ax, label, of in zip(axes[:3], labels, series, strict=True):
        drawn = []
        for k, (rec, name) in enumerate(zip(records, names, strict=True)):
            y = of(rec)
            twin = next((other for t, v, other in drawn if same_series(t, v, rec.t_s, y)), None)
            ax.plot(rec.t_s, y, color=CONTROLLER_COLOURS[k % len(CONTROLLER_COLOURS)], lw=_width(k),
                    ls=CONTROLLER_STYLES[k % len(CONTROLLER_STYLES)],
                    label=name if twin is None else f"{name} (identical to {twin})")  # fmt: skip
            drawn.append((rec.t_s, y, name))
        ax.set_ylabel(label)
    for ax, rec, name in zip(axes[3:], records, names, strict=True):
        dead = rec.config.rotor_indices
        active = np.asarray(getattr(rec, "active_rotors_after", np.ones(rec.omega.shape[1])), bool)
        off = [i for i, on in enumerate(active) if not on and i not in dead]
        switch = next((e[0] for e in rec.events if e[1] == "switch"), None)
        kill = next((e[0] for e in rec.events if e[1] == "kill"), None)
        _rotor_lines(ax, rec.t_s, rec.omega, dead, off, kill, switch)
        ax.set_ylabel(f"{name}:\nrotor speed\nΩ [rad/s]")
        ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    top = max(ax.get_ylim()[1] for ax in axes[3:])
    for ax in axes[3:]:
        ax.set_ylim(top=top)  # the controllers' rotor axes on one scale
    kill = records[0].kill_s if records[0].config.failed else None
    for j, ax in enumerate(axes):
        ax.grid(alpha=0.3)
        if kill is not None:
            ax.axvline(kill, **KILL_STYLE, label="kill" if j == 0 else None, gid="kill")
        if j < 4:  # the motors' legend once, on the first rotor axis (the colours are the same below)
            _legend_outside(ax, fontsize=9)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_compare(records, names, path: str | Path, title: str = "") -> Path:
    """Write the overlay plot as a PNG (atomically)."""
    plt = _plt()
    fig = compare_figure(records, names, title)
    try:
        return save_atomic(fig, path)
    finally:
        plt.close(fig)
