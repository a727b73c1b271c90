r"""The controller interface: what flies a multirotor in hexfail_mj, built in or your own.

Every built-in controller shares the paper's outer loop, the healthy LQR gain
:math:`\Delta u_c = -K \Delta x` about the healthy hover (Section 5.1, never
redesigned), and differs in how that wrench reaches the rotors:

``paper`` (default)
    The paper's management: at detection, the re-trim of the failure set and
    its allocation :math:`R_a M` (Eq 24-29, 36-41; Figure 4).
``px4``
    PX4's multicopter control allocation (``control_allocator``, CA_METHOD
    sequential desaturation): the wrench (thrust m g + Delta T, moments) as
    PX4's normalised control setpoint, through the pseudo-inverse of the
    remaining motors' effectiveness, desaturated as MC_AIRMODE says
    (:mod:`hexfail_mj.allocators.px4`, :mod:`hexfail_mj.core.px4_mixer`). At
    detection the failed motors' columns are removed and the pseudo-inverse
    recomputed, the healthy normalisation kept: PX4's CA_FAILURE_MODE = 1
    generalised to every failed motor (stock PX4 removes a motor only when it
    is the first and only one reported, so a set of two or more is left to
    the healthy allocation: that is ``none`` below). Units: PX4's actuator
    setpoint u in [0, 1] is taken as the thrust fraction of one motor,
    T = u b omega_max^2 (PX4's THR_MDL_FAC linearising the motors exactly), so
    Omega = omega_max sqrt(u); the effectiveness is in N and N m per unit u
    (CA_ROTORn_CT = b omega_max^2, CA_ROTORn_KM = +-d/b).
``none``
    The healthy allocation forever: the paper's controller that never learns
    of the failure (no switch).
``indi``
    Incremental nonlinear dynamic inversion of the attitude (Smeur et al.
    2016) with its own position loop, and the reduced attitude of Sun et al.
    (2021) once yaw is given up: at detection the reported motors leave its
    effectiveness, and where the paper's analysis releases yaw (Eq 29) so does
    INDI (:mod:`hexfail_mj.core.indi`, tables from :mod:`hexfail_mj.allocators.indi`).
    It shares no gain with the others (``lqr`` does not apply).

Each is a :class:`~hexfail_mj.core.paper_controller.PaperTables` (arrays, one
row per configuration: healthy, then the failure set) plus the compiled
command of its kind (:mod:`hexfail_mj.core.controllers`), flown by the one
compiled flight loop; a flight switches rows when the controller learns of the
failure (``detect_delay_s`` after the kill). A new compiled controller is a new
kind: its arrays as a field of the tables (as ``px4``), its command as a kernel
with the signature of :func:`~hexfail_mj.core.paper_controller.paper_command_at`
(fill Omega_r per rotor, return whether it will be clipped) plus the run's state row ``st``
(``Runs.ctl[i]``, sized by :func:`~hexfail_mj.core.indi.state_size` today: INDI's), one branch in
:func:`~hexfail_mj.core.controllers.command_at`, and its name here.

Your own controller (Python)
----------------------------
``fly --controller mypkg.mymodule:make`` (or ``FlightConfig(controller=...)``)
imports ``make`` and calls it once per failure set the controller learns of,
first the healthy one::

    def make(failed, airframe):
        # failed: tuple of motor numbers 1..n (() at the start); airframe: the Airframe flown
        # (airframe.n_rotors, .positions, .mixer(), .m, .omega_max, ...)
        def command(x, setpoint, t_s):
            # x: the paper state (12,) (NED position, Euler angles, body velocity, rates);
            # setpoint: (4,) hover position NED [m] and heading [rad]; t_s: time [s]
            return omega  # (n,) rotor speed commands [rad/s], clipped to [0, omega_max]
        return command

``command`` runs at the control rate; between its calls the same compiled
plant, motors and metrics fly as for the built-in controllers, one control
period at a time (:func:`hexfail_mj.core.loops.fly_span`). Cost, measured at
1 kHz on this project's 2-core machine: about 7 us per control step for the
span's entry and the call (a controller returning a constant flies at 10 us per
step, the compiled paper controller at 2.8 us), plus the controller's own time
(the numpy paper law of ``tests/user_controller.py``: 18 us per step in all).
``tests/test_controllers.py`` flies that one from its file.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

from .allocators.indi import indi_tables
from .allocators.px4 import AIRMODES, mix_matrix, rotor_effectiveness
from .core.controllers import EXTERNAL, INDI, PX4
from .core.paper_controller import PaperTables, paper_tables
from .core.px4_mixer import Px4Tables

__all__ = [
    "BUILTIN",
    "PYTHON_BUILTIN",
    "AIRMODES",
    "controller_tables",
    "switches",
    "px4_effectiveness",
    "px4_tables",
    "load_controller",
    "is_builtin",
    "ControllerError",
    "ALIASES",
    "resolve",
]

#: The built-in controllers, by name.
BUILTIN = ("paper", "px4", "none", "indi")
#: Built-in controllers written in Python, flown as a user's are (none today: INDI is compiled).
PYTHON_BUILTIN: tuple[str, ...] = ()
#: Names that are a built-in controller with the other LQR design (``compare``, ``campaign``, the Gym env):
#: ``paper-actuator`` is the paper's management with the actuator-aware gain (``lqr="actuator"``).
ALIASES = {"paper-actuator": ("paper", "actuator")}


def resolve(name: str, lqr: str = "paper") -> tuple[str, str]:
    """(controller, lqr design) of a controller name: an alias's own; ``indi``'s ``"paper"`` whatever
    ``lqr`` says (INDI has no LQR); otherwise ``lqr``."""
    if name in ALIASES:
        return ALIASES[name]
    return name, ("paper" if name == "indi" else lqr)


class ControllerError(ValueError):
    """A controller name that is neither built in nor an importable ``module:function``."""


def is_builtin(name: str) -> bool:
    return name in BUILTIN


def switches(name: str) -> bool:
    """Whether the controller changes configuration when it learns of the failure (``none`` never does)."""
    return name != "none"


def px4_effectiveness(p) -> np.ndarray:
    """PX4's 6 x n effectiveness of airframe ``p`` (N and N m per unit thrust fraction, FRD), as PX4 computes it
    (float epsilon rule included): CA_ROTORn_CT = b_i omega_max^2, CA_ROTORn_KM, the thrust axes. For a flat
    airframe the paper's mixer W-bar (Eq 24) times omega_max^2, rows reordered."""
    return rotor_effectiveness(p.positions, p.ct, p.km, p.axes)


def _weak_rows_zeroed(B) -> np.ndarray:
    """PX4's ControlAllocator: a row whose entries are all at most 0.05 is set to zero."""
    B = B.copy()
    B[np.all(np.abs(B) <= 0.05, axis=1)] = 0.0
    return B


def px4_tables(failed_sets, p, airmode: int = 0) -> Px4Tables:
    """PX4's allocation for each configuration: ``failed_sets`` (0-based rotor index tuples, () healthy).

    The mix of a set is that of the effectiveness with the set's columns
    zeroed, normalised with the healthy scale (CA_FAILURE_MODE = 1; roll,
    pitch and yaw normalised as PX4's multirotor does).
    """
    if airmode not in AIRMODES:
        raise ControllerError(f"airmode must be 0, 1 or 2 (PX4's MC_AIRMODE), got {airmode!r}")
    B = px4_effectiveness(p)
    _, scale = mix_matrix(_weak_rows_zeroed(B), normalize_rpy=True)
    mixes = []
    for failed in failed_sets:
        Bf = B.copy()
        Bf[:, list(failed)] = 0.0
        mixes.append(mix_matrix(_weak_rows_zeroed(Bf), scale=scale)[0])
    n = p.n_rotors
    return Px4Tables(
        mix=np.ascontiguousarray(np.stack(mixes)),
        scale=scale,
        weight_n=float(p.weight),
        airmode=int(airmode),
        lo=np.zeros(n),
        hi=np.ones(n),
    )


def controller_tables(name: str, controllers, p, airmode: int = 0, K_omega=None,
                      control_rate_hz: float = 1000.0) -> PaperTables:  # fmt: skip
    """The compiled core's tables of controller ``name`` for configurations ``controllers``
    (:class:`~hexfail_mj.analysis.controller.Controller` of each failure set, healthy first).

    ``K_omega`` (4 x n): the actuator-aware design's gain on the measured rotor speeds
    (:mod:`hexfail_mj.analysis.actuator_lqr`); None: the paper's law, -K Delta x alone."""
    tab = paper_tables(controllers)
    if K_omega is not None:
        tab = tab._replace(minus_K_omega=np.ascontiguousarray(-np.asarray(K_omega, dtype=float)), rotor_feedback=True)
    if name == "px4":
        return tab._replace(kind=PX4, px4=px4_tables([c.trim.failed for c in controllers], p, airmode))
    if name == "indi":
        return tab._replace(kind=INDI, indi=indi_tables(controllers, p, control_rate_hz))
    if name in ("paper", "none"):
        return tab
    return tab._replace(kind=EXTERNAL)


def load_controller(spec: str):
    """The factory ``make`` named by ``"package.module:make"`` or ``"path/to/file.py:make"``."""
    if ":" not in spec:
        raise ControllerError(f"{spec!r}: not a built-in controller ({', '.join(BUILTIN)}) nor module:function")
    mod_name, _, attr = spec.rpartition(":")
    try:
        if mod_name.endswith(".py"):
            path = Path(mod_name)
            if not path.is_file():
                raise ControllerError(f"{spec!r}: file {mod_name!r} does not exist")
            module_spec = importlib.util.spec_from_file_location(f"hexfail_user_{path.stem}", path)
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[module_spec.name] = module
            module_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(mod_name)
    except ControllerError:
        raise
    except Exception as e:  # noqa: BLE001 - a user's module may fail in any way; report it in one line
        raise ControllerError(f"{spec!r}: cannot import {mod_name!r} ({type(e).__name__}: {e})") from None
    make = getattr(module, attr, None)
    if not callable(make):
        raise ControllerError(f"{spec!r}: {mod_name!r} has no function {attr!r}")
    return make
