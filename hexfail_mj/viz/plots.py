"""PNG plots of a flight record and of the paper's figure set (matplotlib, Agg).

The figures are built by :func:`flight_figure` and :func:`eom_figure`, which
return the matplotlib Figure (so that tests and notebooks can look at its
axes), and saved by :func:`plot_flight` and :func:`plot_eom`.

Each quantity with its own scale has its own axis: roll and pitch (small
angles) apart from the yaw rate (which a spin makes large), position error
apart from attitude, N apart from N m. Legends sit to the right of the axes,
never on the data. Motors are numbered 1..n of the airframe.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np

__all__ = ["flight_figure", "plot_flight", "eom_figure", "plot_eom", "save_atomic", "ROTOR_COLOURS", "ROTOR_MARKERS",
           "rotor_colour"]  # fmt: skip

#: One colour per motor 1..10 (matplotlib's tab10, which keeps them apart; a hexacopter uses the first six).
ROTOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                 "tab:gray", "tab:olive", "tab:cyan")  # fmt: skip


def rotor_colour(i: int, n: int):
    """The colour of rotor ``i`` (0-based) of ``n``: :data:`ROTOR_COLOURS` up to ten rotors, matplotlib's
    tab20 beyond (16 at most), so that no two motors of one airframe share a colour."""
    if n <= len(ROTOR_COLOURS):
        return ROTOR_COLOURS[i]
    from matplotlib import colormaps

    return colormaps["tab20"](i % 20)


KILL_STYLE = {"color": "red", "lw": 4.0, "alpha": 0.3}
SWITCH_STYLE = {"color": "black", "lw": 1.0, "ls": "--"}
END_STYLE = {"color": "dimgray", "lw": 1.5, "ls": ":"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_atomic(fig, path: str | Path, dpi: float = 110) -> Path:
    """Save a figure through a temporary file and rename it."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}{path.suffix}")
    try:
        fig.savefig(tmp, dpi=dpi, format="png")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _legend_outside(ax, fontsize: float = 9, **kw) -> None:
    """The legend to the right of the axes, outside the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=fontsize, frameon=False, **kw)


def _legend_above(ax) -> None:
    """A one-row legend just above the axes, outside the data."""
    n = len(ax.get_legend_handles_labels()[0])
    ncol = n if n <= 3 else 2
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), borderaxespad=0.2, fontsize=9, frameon=False, ncol=ncol)


#: One marker per motor 1..10, so that motors at the same speed (a hover, a symmetric pair) stay apart.
ROTOR_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*", "<", ">")


def _rotor_lines(ax, t, omega, dead=(), off=(), kill_s=None, switch_s=None, markers: int = 10) -> None:
    """Rotor speeds, one colour and one marker per motor: failed motors dashed from the kill on, and motors
    that the failure trim turns off dotted from the controller switch on.

    Motors at the same speed (a hover, a symmetric pair, several dead ones at 0 rad/s) stay apart: each
    motor's ``markers`` markers sit at times of its own (staggered by motor, so that coinciding lines show
    every motor's marker in turn), and the dashes of the failed motors are staggered (several at 0 rad/s
    alternate colours along the line).
    """
    n = omega.shape[1]
    dead = [i for i in range(n) if i in dead]
    on = 4.0
    every = max(len(t) // max(markers, 1), 1)
    for i in range(n):
        colour = rotor_colour(i, n)
        lw = 1.8
        mark = {"marker": ROTOR_MARKERS[i % len(ROTOR_MARKERS)], "ms": 6.5, "mec": "white", "mew": 0.6}
        label = f"motor {i + 1}"
        if i in dead:
            k = dead.index(i)
            since = kill_s.get(i) if isinstance(kill_s, dict) else kill_s  # sequential: each its own time
            style = {"lw": 2.0, "ls": (k * on, (on, on * (len(dead) - 1) or on))}
            label += " (failed)"
        elif i in off:
            since, style = switch_s, {"lw": 2.0, "ls": ":"}
            label += " (off: trim)"
        else:
            since, style = None, {"lw": lw, "ls": "-"}
        offset = (i * every) // n  # this motor's markers between the others'
        start = 0 if since is None else int(np.searchsorted(t, since - 1e-9))
        if start > 0:  # as the others until the event, joined to the styled rest
            ax.plot(t[: start + 1], omega[: start + 1, i], color=colour, lw=lw, markevery=(offset, every), **mark)
        if start < len(t):
            rest = (offset - start) % every
            ax.plot(t[start:], omega[start:, i], color=colour, label=label if i not in dead else None,
                    markevery=(rest, every), **mark, **style)  # fmt: skip
        if i in dead:  # legend entry without the stagger, which could leave a short handle blank
            ax.plot([], [], color=colour, lw=2.0, ls="--", label=label, **mark)
    ax.set_ylabel("rotor speed\nΩ [rad/s]")


def flight_figure(rec, verdict_text: str | None = None):
    """Roll and pitch, heading, yaw rate, position error and rotor speeds of a flight, events marked.

    Parameters
    ----------
    rec : FlightRecord
    verdict_text : str, optional
        Shown in the title.

    Returns
    -------
    matplotlib.figure.Figure
        Five axes sharing time: roll and pitch [deg]; the heading error about
        the setpoint's heading, wrapped to (-180, 180] deg, with the band
        within which the verdict calls the heading held
        (:data:`~hexfail_mj.results.metrics.HEADING_HELD`); yaw rate r
        [rad/s]; position error x, y, z about the setpoint (NED) [m]; rotor
        speeds [rad/s] (failed motors dashed). The kill (a wide red band), the
        controller switch (a black dashed line) and an early end (a grey
        dotted line) are marked on every axis.
    """
    from ..results.metrics import HEADING_HELD

    plt = _plt()
    fig, axes = plt.subplots(5, 1, figsize=(10, 11.5), sharex=True)
    t = rec.t_s
    sp = rec.setpoint_at(t) if hasattr(rec, "setpoint_at") else np.broadcast_to(rec.setpoint, (len(t), 4))
    ax = axes[0]
    for j, name in ((3, "roll φ"), (4, "pitch θ")):
        ax.plot(t, np.degrees(rec.x[:, j]), label=name)
    ax.set_ylabel("attitude [deg]")
    ax = axes[1]
    held = np.degrees(HEADING_HELD)
    ax.axhspan(-held, held, color="tab:green", alpha=0.15, lw=0, label=f"heading held (±{held:g}°)")
    err = np.degrees((rec.x[:, 5] - sp[:, 3] + np.pi) % (2 * np.pi) - np.pi)
    err[1:][np.abs(np.diff(err)) > 180.0] = np.nan  # no vertical line where the error wraps
    ax.plot(t, err, color="tab:purple", label="heading error ψ - ψ_sp")
    ax.set_ylabel("heading error\n[deg]")
    ax = axes[2]
    ax.plot(t, rec.x[:, 11], color="tab:green", label="yaw rate r")
    ax.set_ylabel("yaw rate\nr [rad/s]")
    ax = axes[3]
    for j, name in ((0, "x (north)"), (1, "y (east)"), (2, "z (down)")):
        ax.plot(t, rec.x[:, j] - sp[:, j], label=name)  # about the setpoint flown (a landing's descends)
    ax.set_ylabel("position error\nabout setpoint [m]")
    failed = rec.config.rotor_indices  # 0-based, for the rotor arrays
    off = [i for i, on in enumerate(np.asarray(rec.active_rotors_after, bool)) if not on and i not in failed]
    kill = next((e[0] for e in rec.events if e[1] == "kill"), None)
    if len({f.t_s for f in rec.failures}) > 1:
        kill = {f.index: f.t_s for f in rec.failures}
    switch = next((e[0] for e in rec.events if e[1] == "switch"), None)
    _rotor_lines(axes[4], t, rec.omega, failed, off, kill, switch)
    axes[4].set_xlabel("time [s]")
    for k, ax in enumerate(axes):
        _mark_events(ax, rec, labels=k == 0)
        ax.grid(True, alpha=0.3)
        _legend_outside(ax)
    title = f"{_motors(rec.config.failed)} killed at {rec.config.at_s:g} s" if failed else "no motor failure"
    if any(f.kind != "total" or f.t_s != rec.config.at_s for f in rec.failures):
        from ..analysis.failures import format_failures

        title = f"failures {format_failures(rec.failures)}, detection {rec.config.detect}"
    axes[0].set_title(title + (f" - {verdict_text}" if verdict_text else ""))
    fig.tight_layout()
    return fig


def _motors(failed) -> str:
    """Motor numbers -> 'motor 1' or 'motors 1,3,5'."""
    return ("motor " if len(failed) == 1 else "motors ") + ",".join(str(i) for i in failed)


def _mark_events(ax, rec, labels: bool = True) -> None:
    """Vertical lines at the kill, the controller switch and an early end (in the legend if ``labels``)."""
    kills = sum(1 for e in rec.events if e[1] == "kill")
    for t, name, detail in rec.events:
        if name == "kill":
            what = _motors(rec.config.failed) if kills == 1 and ":" not in detail else f"{detail} at {t:g} s"
            style, label = KILL_STYLE, f"kill ({what})"
        elif name == "switch":
            first = next(e[0] for e in rec.events if e[1] == "switch") == t
            style, label = SWITCH_STYLE, "controller switch" if first else None
        else:
            style, label = END_STYLE, f"end: {name.replace('_', ' ')}"
        ax.axvline(t, label=label if labels else None, gid=name, **style)


def plot_flight(rec, path, verdict_text: str | None = None) -> Path:
    """Save :func:`flight_figure` as a PNG; returns the path."""
    plt = _plt()
    fig = flight_figure(rec, verdict_text)
    try:
        return save_atomic(fig, path)
    finally:
        plt.close(fig)


def eom_figure(rec, title: str, caption: str | None = None, failed=()):
    """States, control inputs and rotor speeds of a paper-equation simulation.

    Parameters
    ----------
    rec : EOMRecord
        From :mod:`hexfail_mj.analysis.simulate` (states are Δx for the linear model).
    title : str
    caption : str, optional
        A note printed under the axes.
    failed : tuple of int
        Failed motors, numbered 1..n (drawn dashed).

    Returns
    -------
    matplotlib.figure.Figure
        Columns by motion: translation (position, velocity, ΔT [N]), roll and
        pitch (φ θ, p q, ΔM_φ ΔM_θ [N m]), yaw (ψ, r, ΔM_ψ [N m]); so that a
        diverging ψ or r (a yaw-released case) does not flatten φ and θ, and
        N and N m never share an axis. Below the first column, on its time
        axis, the rotor speeds (one colour and marker per motor).
        Commanded inputs are solid, realised ones dashed.
    """
    from ..analysis.linear_model import STATE_NAMES

    plt = _plt()
    fig = plt.figure(figsize=(15, 11.5 if caption else 10.5))
    grid = fig.add_gridspec(4, 3, height_ratios=(1, 1, 1, 1.1))
    t = rec.t_s
    sym = {"phi": "φ", "theta": "θ", "psi": "ψ"}

    def states(ax, idx, label):
        for j in idx:
            ax.plot(t, rec.x[:, j], label=sym.get(STATE_NAMES[j], STATE_NAMES[j]))
        ax.set_ylabel(label)

    def inputs(ax, j, name, unit):
        ax.plot(t, rec.du_c[:, j], label=f"Δ{name} commanded")
        ax.plot(t, rec.du[:, j], ls="--", label=f"Δ{name} realised")
        ax.set_ylabel(f"Δ{name} [{unit}]")

    axes = [[fig.add_subplot(grid[r, c]) for c in range(3)] for r in range(3)]
    states(axes[0][0], (0, 1, 2), "position [m]")
    states(axes[1][0], (6, 7, 8), "velocity [m/s]")
    inputs(axes[2][0], 0, "T", "N")
    states(axes[0][1], (3, 4), "roll, pitch [rad]")
    states(axes[1][1], (9, 10), "roll, pitch rates [rad/s]")
    ax = axes[2][1]
    for j, name in ((1, "M_φ"), (2, "M_θ")):
        ax.plot(t, rec.du_c[:, j], label=f"Δ{name} commanded")
        ax.plot(t, rec.du[:, j], ls="--", label=f"Δ{name} realised")
    ax.set_ylabel("ΔM_φ, ΔM_θ [N m]")
    states(axes[0][2], (5,), "yaw ψ [rad]")
    states(axes[1][2], (11,), "yaw rate r [rad/s]")
    inputs(axes[2][2], 3, "M_ψ", "N m")
    # under the translation column, on its time axis (a strip across the three columns had a time axis of
    # its own); its legend in the cell beside it
    rot = fig.add_subplot(grid[3, 0], sharex=axes[2][0])
    _rotor_lines(rot, t, rec.omega, tuple(i - 1 for i in failed))
    rot.set_xlabel("time [s]")
    for ax in [a for row in axes for a in row]:
        ax.grid(True, alpha=0.3)
        _legend_above(ax)
        ax.set_xlabel("time [s]")
    rot.grid(True, alpha=0.3)
    _legend_outside(rot)
    fig.suptitle(title)
    rect = (0, 0.06, 1, 0.97) if caption else (0, 0, 1, 0.97)
    fig.tight_layout(rect=rect)
    if caption:
        fig.text(0.01, 0.01, textwrap.fill(caption, 190), fontsize=9, va="bottom", ha="left")
    return fig


def plot_eom(rec, path, title: str, caption: str | None = None, failed=()) -> Path:
    """Save :func:`eom_figure` as a PNG; returns the path."""
    plt = _plt()
    fig = eom_figure(rec, title, caption, failed)
    try:
        return save_atomic(fig, path)
    finally:
        plt.close(fig)
