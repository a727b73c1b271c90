r"""The paper's controller (Figure 4) as arrays and one compiled function.

.. math::

    \Delta u_c = -K \Delta x, \qquad
    \Omega_r = \bar\Omega_r + R_a M \Delta u_c, \qquad
    0 \le \Omega_r \le \sqrt{\Omega_{max}}, \qquad \Omega = \Omega_r^2,

with the healthy LQR gain K (Section 5.1, never redesigned) and, per failure
configuration c, the trim :math:`\bar\Omega_r` (Eq 24-29) and the allocation
:math:`R_a M` (Eq 36-41). A configuration is a row of :class:`PaperTables`;
a flight switches rows when its controller learns of a failure.

The state error is :math:`\Delta x = x - \bar x` with the position error in
the heading frame (LVLH rotated by psi; the paper's at psi = 0) or in LVLH,
and psi wrapped to [-pi, pi) (see :class:`hexfail_mj.analysis.controller.Controller`,
the readable numpy reference that tests hold this equal to).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .indi import IndiTables, empty_indi
from .jit import kernel
from .px4_mixer import Px4Tables, empty_px4
from .state import wrap_angle

__all__ = ["PaperTables", "paper_tables", "paper_command", "rotor_command"]


class PaperTables(NamedTuple):
    """The paper's controller for C configurations (n rotors).

    Attributes
    ----------
    minus_K : (4, 12)
        -K, the healthy LQR gain negated.
    RaM : (C, n, 4)
        R_a M per configuration [rad^(1/2)/s per N or N m].
    omega_r_bar : (C, n)
        trims in Omega_r = sqrt(Omega) [rad^(1/2)/s^(1/2)].
    omega_r_max : float
        sqrt(omega_max).
    setpoint : (4,)
        hover position NED [m] and heading [rad].
    heading : bool
        position error in the heading frame (else LVLH).
    kind : int
        how Delta u_c reaches the rotors (:mod:`hexfail_mj.core.controllers`:
        PAPER, the arrays above; PX4, the ``px4`` tables; EXTERNAL, set from Python).
    px4 : Px4Tables
        PX4's allocation per configuration (empty unless kind is PX4).
    minus_K_omega : (4, n)
        -K_Omega, the actuator-aware design's gain on the measured rotor speeds
        (:mod:`hexfail_mj.analysis.actuator_lqr`); zeros for the paper's.
    omega_bar : (C, n)
        each configuration's trim rotor speeds [rad/s], about which K_Omega acts.
    rotor_feedback : bool
        Delta u_c includes -K_Omega (Omega - omega_bar[c]) (the actuator-aware design); False: the
        paper's -K Delta x alone.
    indi : IndiTables
        INDI's configurations (:mod:`hexfail_mj.core.indi`; empty unless kind is INDI).
    residual : (n,) or (0,)
        a thrust fraction added to each rotor's command after the controller's, whatever its kind
        (:func:`add_residual`: the Gymnasium environment's residual action on a built-in controller,
        written from Python between control steps); empty (every other flight): nothing added.
    """

    minus_K: np.ndarray
    RaM: np.ndarray
    omega_r_bar: np.ndarray
    omega_r_max: float
    setpoint: np.ndarray
    heading: bool
    kind: int = 0
    px4: Px4Tables | None = None
    minus_K_omega: np.ndarray | None = None
    omega_bar: np.ndarray | None = None
    rotor_feedback: bool = False
    indi: IndiTables | None = None
    residual: np.ndarray | None = None


def paper_tables(controllers) -> PaperTables:
    """Tables of a sequence of :class:`~hexfail_mj.analysis.controller.Controller` sharing K and setpoint."""
    c0 = controllers[0]
    return PaperTables(
        minus_K=np.ascontiguousarray(-np.asarray(c0.K, dtype=float)),
        RaM=np.ascontiguousarray(np.stack([c.RaM for c in controllers]).astype(float)),
        omega_r_bar=np.ascontiguousarray(np.stack([c.omega_r_bar for c in controllers]).astype(float)),
        omega_r_max=float(c0.omega_r_max),
        setpoint=np.asarray(c0.setpoint, dtype=float).copy(),
        heading=c0.position_frame == "heading",
        kind=0,
        px4=empty_px4(len(c0.omega_r_bar)),
        minus_K_omega=np.zeros((4, len(c0.omega_r_bar))),
        omega_bar=np.ascontiguousarray(np.stack([c.trim.omega for c in controllers]).astype(float)),
        rotor_feedback=False,
        indi=empty_indi(len(c0.omega_r_bar)),
        residual=np.zeros(0),
    )


@kernel(python=True)  # rotor_command calls it from Python
def paper_command(tab, c, x, wr, om):
    """Fill wr (n,) with the unclipped Omega_r of configuration c for the paper state x and the
    produced rotor speeds om (n,) [rad/s] (read by the actuator-aware design only).

    Returns True when a command lies outside [0, sqrt(omega_max)] (it will be clipped).
    """
    return paper_command_at(tab, c, x, tab.setpoint, math.cos(x[5]), math.sin(x[5]), wr, om)


@kernel(inline=True)
def lqr_wrench(tab, c, x, sp, cos_psi, sin_psi, om):
    """Delta u_c = -K Delta x (Section 3.1) about the setpoint ``sp`` (4,) (NED position, heading; a
    run's own, e.g. a landing's descending one): (thrust, roll, pitch, yaw moment) [N, N m].

    With ``tab.rotor_feedback`` (the actuator-aware design) also -K_Omega (om - omega_bar[c]), om (n,)
    the produced rotor speeds [rad/s] (the ESCs' measurement)."""
    ex, ey, ez = x[0] - sp[0], x[1] - sp[1], x[2] - sp[2]
    if tab.heading:
        cs, sn = cos_psi, sin_psi
        ex, ey = cs * ex + sn * ey, cs * ey - sn * ex
    dpsi = wrap_angle(x[5] - sp[3])
    mk = tab.minus_K
    u0 = u1 = u2 = u3 = 0.0
    for j in range(12):
        if j == 0:
            e = ex
        elif j == 1:
            e = ey
        elif j == 2:
            e = ez
        elif j == 5:
            e = dpsi
        else:
            e = x[j]
        u0 += mk[0, j] * e
        u1 += mk[1, j] * e
        u2 += mk[2, j] * e
        u3 += mk[3, j] * e
    if tab.rotor_feedback:
        mw, wbar = tab.minus_K_omega, tab.omega_bar[c]
        for j in range(om.shape[0]):
            e = om[j] - wbar[j]
            u0 += mw[0, j] * e
            u1 += mw[1, j] * e
            u2 += mw[2, j] * e
            u3 += mw[3, j] * e
    return u0, u1, u2, u3


@kernel(inline=True)
def paper_command_at(tab, c, x, sp, cos_psi, sin_psi, wr, om):
    """:func:`paper_command` about the setpoint ``sp`` with cos(psi) and sin(psi) given (the flight
    loop has them from R)."""
    u0, u1, u2, u3 = lqr_wrench(tab, c, x, sp, cos_psi, sin_psi, om)
    A = tab.RaM[c]
    wbar = tab.omega_r_bar[c]
    wmax = tab.omega_r_max
    saturated = False
    for i in range(wr.shape[0]):
        w = wbar[i] + A[i, 0] * u0 + A[i, 1] * u1 + A[i, 2] * u2 + A[i, 3] * u3
        wr[i] = w
        if w < 0.0 or w > wmax:
            saturated = True
    return saturated


@kernel(inline=True)
def add_residual(wr, du, wmax) -> bool:
    """Add the thrust fraction du_i to rotor i's command Omega_r (in place); returns whether a command
    left [0, omega_max].

    A command omega = wr^2 is the thrust fraction u = (omega / omega_max)^2 = (wr / wmax)^4 of
    T = u b omega_max^2 (a negative wr commands nothing: u = 0); the new one is u + du_i, so
    wr = wmax (u + du_i)^(1/4), or 0 where u + du_i < 0; a rotor with du_i = 0 keeps its command.
    """
    out = False
    for j in range(du.shape[0]):
        if du[j] == 0.0:  # nothing added: the controller's own command, bit for bit
            continue
        r = wr[j] / wmax if wr[j] > 0.0 else 0.0
        u = r * r * r * r + du[j]
        if u > 0.0:
            wr[j] = wmax * math.sqrt(math.sqrt(u))
            out = out or u > 1.0
        else:
            wr[j] = 0.0
            out = out or u < 0.0
    return out


@kernel(inline=True)
def clipped_speeds(wr, wmax, omega):
    """omega = clip(wr, 0, wmax)^2: rotor speed commands [rad/s] from Omega_r."""
    for i in range(wr.shape[0]):
        w = wr[i]
        w = w if 0.0 < w < wmax else (0.0 if w <= 0.0 else wmax)
        omega[i] = w * w


def rotor_command(tab: PaperTables, c: int, x, om=None) -> np.ndarray:
    """Rotor speed commands Omega [rad/s] of configuration c for the paper state x (from Python); ``om``
    (n,): the produced rotor speeds the actuator-aware design reads (default: the trim's). Both are passed
    contiguous, so that every caller's arrays (a row of a record, a slice of a state) get the one compiled
    signature that ``python -m hexfail_mj.precompile`` builds (a strided row would compile another)."""
    n = tab.omega_r_bar.shape[1]
    wr, omega = np.empty(n), np.empty(n)
    om = tab.omega_bar[c] if om is None else np.ascontiguousarray(om, dtype=float)
    paper_command(tab, c, np.ascontiguousarray(x, dtype=float), wr, om)
    clipped_speeds(wr, tab.omega_r_max, omega)
    return omega
