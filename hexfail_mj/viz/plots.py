"""PNG plots: a flight record, and the paper's figure set (matplotlib, Agg)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["plot_flight", "plot_eom", "save_atomic"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_atomic(fig, path: str | Path) -> Path:
    """Save a figure through a temporary file and rename it."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}{path.suffix}")
    try:
        fig.savefig(tmp, dpi=110, format="png")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def plot_flight(rec, path, verdict_text: str | None = None) -> Path:
    """Position, attitude and rotor speeds against time, with the kill marked."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t = rec.t_s
    alt = -rec.x[:, 2]
    for j, name in enumerate(("x (north)", "y (east)")):
        axes[0].plot(t, rec.x[:, j], label=name)
    axes[0].plot(t, alt, label="altitude")
    axes[0].set_ylabel("position [m]")
    for j, name in zip((3, 4, 5), ("roll", "pitch", "yaw"), strict=True):
        axes[1].plot(t, np.degrees(np.unwrap(rec.x[:, j])) if j == 5 else np.degrees(rec.x[:, j]), label=name)
    axes[1].set_ylabel("attitude [deg]")
    for i in range(rec.omega.shape[1]):
        axes[2].plot(t, rec.omega[:, i], label=f"rotor {i + 1}")
    axes[2].set_ylabel("rotor speed [rad/s]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        if rec.config.failed:
            ax.axvline(rec.config.at_s, color="red", ls="--", lw=1)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    failed = ",".join(str(i + 1) for i in rec.config.failed) or "none"
    axes[0].set_title(
        f"motors {failed} killed at {rec.config.at_s:g} s" + (f" - {verdict_text}" if verdict_text else "")
    )
    fig.tight_layout()
    try:
        return save_atomic(fig, path)
    finally:
        plt.close(fig)


def plot_eom(rec, path, title: str) -> Path:
    """States, control inputs and rotor speeds of a paper-equation simulation."""
    from ..analysis.linear_model import INPUT_NAMES, STATE_NAMES

    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    t = rec.t_s
    groups = [
        ("position [m]", (0, 1, 2)),
        ("attitude [rad]", (3, 4, 5)),
        ("velocity [m/s]", (6, 7, 8)),
        ("rates [rad/s]", (9, 10, 11)),
    ]
    for ax, (label, idx) in zip(axes.flat[:4], groups, strict=True):
        for j in idx:
            ax.plot(t, rec.x[:, j], label=STATE_NAMES[j])
        ax.set_ylabel(label)
    ax = axes.flat[4]
    for j in range(4):
        ax.plot(t, rec.du_c[:, j], label=f"d{INPUT_NAMES[j]}_c")
        ax.plot(t, rec.du[:, j], ls="--", label=f"d{INPUT_NAMES[j]}")
    ax.set_ylabel("control inputs [N, N m]")
    ax = axes.flat[5]
    for i in range(rec.omega.shape[1]):
        ax.plot(t, rec.omega[:, i], label=f"rotor {i + 1}")
    ax.set_ylabel("rotor speed [rad/s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    try:
        return save_atomic(fig, path)
    finally:
        plt.close(fig)
