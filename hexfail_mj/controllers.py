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
``fly --controller mypkg.mymodule:make`` (or ``path/to/file.py:make``,
``FlightConfig(controller=...)``, ``compare --controllers paper,file.py:make``,
the Gymnasium environment as an agent's baseline) imports ``make`` once and flies
it with every failure kind and detector. The full page, with an example: the
manual's "Your own controller" (docs/controllers.md; examples/pd_controller.py)::

    def make(failed, airframe):
        # failed: a Report (below), () at the start; airframe: the Airframe flown
        # (airframe.n_rotors, .positions, .mixer(), .m, .omega_max, ...)
        def command(x, setpoint, t_s):          # or command(x, setpoint, t_s, imu)
            return omega  # (n,) rotor speed commands [rad/s]
        return command

``make(failed, airframe)`` -> ``command``
    Called at t = 0 with the empty report, then again each time what the
    flight's detector reports changes (``--detect oracle[:D]``: each failure D
    after it happens; ``residual``: the residual detector's findings;
    ``none``: never, so ``make`` is called once). ``failed`` is a
    :class:`Report`: a tuple of the reported motor numbers 1..n (sorted,
    cumulative: every motor reported so far), with ``.effectiveness`` (the
    detector's estimated eta per motor: 0 a total loss, 0 < eta < 1 a partial
    one, 1 a stuck motor), ``.kinds`` ("total", "partial", "stuck"),
    ``.t_s`` (when the latest change was reported [s]; None at the start) and
    ``.held_rad_s`` (a stuck motor's held speed [rad/s], else None). Never the
    truth the detector has not found.
``command(x, setpoint, t_s[, imu])`` -> omega (n,) [rad/s]
    Called every control period (zero-order hold between calls). ``x`` (12,)
    is the state the built-in controllers read: the estimator's under
    ``--noise`` (:mod:`hexfail_mj.core.sensors`), the true state with
    ``--noise none``; the paper's state, in order: position x_N, y_E, z_D of
    the centre of mass, NED [m]; roll phi, pitch theta, yaw psi (3-2-1 Euler
    angles of body FRD to NED, psi in [-pi, pi)) [rad]; velocity u, v, w in
    body FRD [m/s]; body rates p, q, r, FRD [rad/s] (the gyro's under
    ``--noise``). ``setpoint`` (4,): the position to hold, NED [m] (the hover,
    or a landing's descent), and the heading [rad]. ``t_s``: flight time [s].
    A ``command`` with a parameter named ``imu`` also gets the raw IMU sample
    of that control step, (6,): gyro p, q, r [rad/s] and specific force
    f_x, f_y, f_z [m/s^2] (the acceleration minus gravity, -9.81 on z in a
    hover), body FRD; noisy under ``--noise``, exact otherwise. A controller
    that detects failures itself flies ``--detect none`` and reads ``imu``.
    The arrays are copies: keep them.
Return
    n finite rotor speeds [rad/s] for motors 1..n. Commands outside [0,
    omega_max] are clipped, and counted: ``clipped_commands`` of the record and
    of fly's JSON (control steps x rotors clipped). A command to a dead or stuck
    motor is ignored by that motor.
Errors
    An exception in ``make`` or ``command``, or a return that is not a function
    / n finite speeds: one line (:class:`ControllerError`) naming the user's
    file and line, the flight time and the exception; ``fly`` and ``compare``
    exit 2 and write nothing.

Between the calls the same compiled plant, motors, sensors, estimator, detector
and metrics fly as for the built-in controllers (:class:`hexfail_mj.sim.external.Spans`:
:func:`hexfail_mj.core.loops.span_start`, then :func:`hexfail_mj.core.loops.run_span`
for one control period). What it costs per control step: the manual's page (a few tens of
microseconds for the call and its checks, against 5 us for the compiled paper controller).

Campaigns, and the batched form
-------------------------------
``campaign --controller file.py:make`` flies every run with its own ``make``
and ``command`` objects, exactly as ``fly`` flies that run's scenario (the same
state, reports, errors and counts, run for run: :mod:`hexfail_mj.sim.user_batch`).
MuJoCo's batch still steps all runs on its threads, one control period per
call; Python then computes every live run's command. That is one Python call
per run and control step; a controller may instead offer one factory for the
whole campaign whose ``command`` takes every run's state at once, so that a
campaign of hundreds of runs costs one Python call per control step::

    from hexfail_mj.controllers import batched

    @batched
    def make_batch(airframe, n_runs):
        return MyBatch(airframe, n_runs)      # an object with report() and command()

    class MyBatch:
        def report(self, runs, failed):
            # runs: (M,) int run indices 0..n_runs-1; failed: list of M Reports (as make's failed)
            ...
        def command(self, X, setpoints, t_s, runs):   # or command(X, setpoints, t_s, runs, imu)
            # X (M, 12), setpoints (M, 4), imu (M, 6): command's x, setpoint, imu, a row per run in runs
            return omega  # (M, n) rotor speeds [rad/s], a row per run

``make_batch(airframe, n_runs)`` is called once, for a shard of the campaign
(``n_runs`` its runs, numbered 0..n_runs-1 in the shard); ``report`` at t = 0
with every run and the empty reports, then, before a control step's
``command``, with the runs whose detector's report changed (the moments the
per-run form calls ``make`` again); ``command`` once per control step with the
runs still flying (a run that ended is no longer passed; ``t_s`` is the same
for all). Rows are checked and clipped commands counted per run as the per-run
form's. ``fly --controller file.py:make_batch`` flies it as one run (``n_runs``
1), the same flight as that run of a campaign. ``@batched`` only marks the
factory (``make_batch.batched = True`` does the same without importing
hexfail_mj). examples/pd_batched.py is examples/pd_controller.py batched.

For the code that flies one (a campaign's runs): :class:`hexfail_mj.sim.external.UserController`
(the calls, checks and counts of one run), :func:`hexfail_mj.sim.replan.take_detection` and
:func:`hexfail_mj.sim.reports.report_of` (the report from the core's detection data, where a
run's loop stopped for a plan), ``runs.xhat`` / ``runs.x`` and ``runs.imu`` (what ``command``
reads, after :func:`~hexfail_mj.core.loops.control_start`).
"""

from __future__ import annotations

import hashlib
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
from .sim.reports import Report

__all__ = [
    "BUILTIN",
    "AIRMODES",
    "controller_tables",
    "switches",
    "px4_effectiveness",
    "px4_tables",
    "load_controller",
    "is_builtin",
    "ControllerError",
    "Report",
    "batched",
    "ALIASES",
    "resolve",
]

#: The built-in controllers, by name.
BUILTIN = ("paper", "px4", "none", "indi")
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
    """A controller name that is neither built in nor an importable ``module:function``, or a Python
    controller that failed in flight (the message, one line, names its file, line and flight time)."""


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
    """The factory ``make`` named by ``"package.module:make"`` or ``"path/to/file.py:make"``.

    The module is imported once per process (its top-level code runs once): the result is cached by
    the spec (a file by its resolved path). Raises :class:`ControllerError` (one line) otherwise."""
    if not isinstance(spec, str) or ":" not in spec:
        raise ControllerError(
            f"{spec!r}: not a built-in controller ({', '.join(BUILTIN + tuple(ALIASES))}) nor module:function"
        )
    mod_name, _, attr = spec.rpartition(":")
    if mod_name.endswith(".py"):
        path = Path(mod_name)
        if not path.is_file():
            raise ControllerError(f"{spec!r}: file {mod_name!r} does not exist")
        module = _load_file(str(path.resolve()), spec, mod_name)
    else:
        module = _load_module(mod_name, spec)
    make = getattr(module, attr, None)
    if not callable(make):
        raise ControllerError(f"{spec!r}: {mod_name!r} has no function {attr!r}")
    return make


#: Controller files imported so far, by resolved path: each module runs once per process.
_FILES: dict = {}


def _load_file(path: str, spec: str, shown: str):
    """The module of a controller file, executed once (a failed import is not kept: it raises)."""
    if path in _FILES:
        return _FILES[path]
    name = f"hexfail_user_{Path(path).stem}_{hashlib.sha1(path.encode()).hexdigest()[:8]}"
    try:
        module_spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module
        module_spec.loader.exec_module(module)
    except Exception as e:  # noqa: BLE001 - a user's module may fail in any way; report it in one line
        sys.modules.pop(name, None)
        first = (str(e).strip().splitlines() or [""])[0]
        raise ControllerError(f"{spec!r}: cannot import {shown!r} ({type(e).__name__}: {first})") from None
    _FILES[path] = module
    return module


def _load_module(mod_name: str, spec: str):
    try:
        return importlib.import_module(mod_name)  # imported once: sys.modules
    except Exception as e:  # noqa: BLE001 - a user's module may fail in any way; report it in one line
        raise ControllerError(f"{spec!r}: cannot import {mod_name!r} ({type(e).__name__}: {e})") from None


def batched(make_batch):
    """Mark ``make_batch(airframe, n_runs)`` as a batched controller's factory (see this module's
    "Campaigns, and the batched form"); returns it unchanged but for the mark ``batched = True``."""
    make_batch.batched = True
    return make_batch
