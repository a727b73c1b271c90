r"""How the commanded wrench reaches the rotors: one compiled dispatch on the controller's kind.

Every controller shares the paper's outer loop, the healthy LQR
:math:`\Delta u_c = -K \Delta x` about the hover
(:func:`~.paper_controller.lqr_wrench`), and differs in the allocation, chosen
by ``tab.kind`` of the :class:`~.paper_controller.PaperTables`:

* ``PAPER``: re-trim and allocation of the configuration, Figure 4
  (:func:`~.paper_controller.paper_command_at`);
* ``PX4``: PX4's multicopter allocation (:func:`px4_command_at`);
* ``INDI``: incremental nonlinear dynamic inversion with its own outer loop
  (:func:`~.indi.indi_command_at`; its filters and actuator model in the run's
  ``Runs.ctl`` row, the ``st`` argument);
* ``EXTERNAL``: the command was written into ``wr`` from Python (a user's
  controller, the Gymnasium environment); only its saturation is checked.

Each fills ``wr`` with :math:`\Omega_r = \sqrt{\Omega}` per rotor (negative for
a command below zero), which the step clips to [0, sqrt(omega_max)].
"""

from __future__ import annotations

import math

from .features import when
from .indi import indi_command_at
from .jit import kernel
from .paper_controller import lqr_wrench, paper_command_at
from .px4_mixer import px4_mix

__all__ = ["PAPER", "PX4", "EXTERNAL", "INDI", "KINDS", "command_at", "px4_command_at", "external_command"]

#: Controller kinds (PaperTables.kind).
PAPER, PX4, EXTERNAL, INDI = 0, 1, 2, 3
KINDS = {"paper": PAPER, "px4": PX4, "external": EXTERNAL, "indi": INDI}


@kernel
def px4_command_at(tab, c, x, sp, cos_psi, sin_psi, wr, om):
    """PX4's allocation of the LQR wrench: thrust fractions u through the sequential desaturation of
    configuration c, then Omega_r = sqrt(omega_max) u^(1/4) (thrust u b omega_max^2). Returns True when
    a fraction lies outside [0, 1]."""
    u0, u1, u2, u3 = lqr_wrench(tab, c, x, sp, cos_psi, sin_psi, om)
    p4 = tab.px4
    s = p4.scale
    # FRD: torques as the paper's moments, thrust along -z
    ctl = (u1 * s[0], u2 * s[1], u3 * s[2], 0.0, 0.0, -(p4.weight_n + u0) * s[5])
    px4_mix(p4.mix[c], ctl, p4.airmode, p4.lo, p4.hi, wr)
    wmax = tab.omega_r_max
    saturated = False
    for i in range(wr.shape[0]):
        u = wr[i]
        if u < p4.lo[i] or u > p4.hi[i]:
            saturated = True
        wr[i] = wmax * math.sqrt(math.sqrt(u)) if u > 0.0 else u
    return saturated


@kernel(python=True)
def external_command(omega, wr):
    """Omega_r of rotor speed commands omega [rad/s] set from Python (kind EXTERNAL): sqrt(omega), -1 below 0."""
    for i in range(wr.shape[0]):
        w = omega[i]
        wr[i] = math.sqrt(w) if w >= 0.0 else -1.0


_indi = when("indi", indi_command_at, False)
_px4 = when("px4", px4_command_at, False)


@kernel(inline=True)
def command_at(features, tab, c, x, sp, cos_psi, sin_psi, wr, om, st):
    """The controller's unclipped Omega_r of configuration c about the setpoint sp (4,) into wr; True
    when it will be clipped. om (n,): the produced rotor speeds [rad/s] (the actuator-aware gain's input);
    st: the run's controller state (``Runs.ctl[i]``; INDI's filters); features: the parts the loop is
    compiled with (``Plant.features``, :mod:`.features`: INDI's and PX4's commands only where compiled in)."""
    if tab.kind == INDI:
        return _indi(features, tab, c, x, sp, cos_psi, sin_psi, wr, om, st)
    if tab.kind == PX4:
        return _px4(features, tab, c, x, sp, cos_psi, sin_psi, wr, om)
    if tab.kind == EXTERNAL:
        wmax = tab.omega_r_max
        saturated = False
        for i in range(wr.shape[0]):
            if wr[i] < 0.0 or wr[i] > wmax:
                saturated = True
        return saturated
    return paper_command_at(tab, c, x, sp, cos_psi, sin_psi, wr, om)
