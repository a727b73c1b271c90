"""A flight driven from Python: the compiled loop one span (a control period, a viewer frame) at a time.

:class:`Spans` flies a :func:`~hexfail_mj.sim.flight.prepare_flight` set-up in
pieces with :func:`hexfail_mj.core.loops.run_span` (run 0), the body of ``fly``'s
compiled loop: the same flight as one call. With kind EXTERNAL (a Python
controller, the Gymnasium environment) each control step is split in two:
:func:`~hexfail_mj.core.loops.span_start` applies the events due, computes the
state, samples the IMU, runs the estimator and the residual detector (what the
built-in controllers read), Python computes the command from that and writes it
into the run's ``wr`` (:math:`\\Omega_r = \\sqrt{\\Omega}`), and the compiled
control step keeps it; everything else (failure events, plant, motors, MuJoCo's
step, metrics, record) is the compiled code of every flight.

:class:`UserController` is a user's ``make`` in the loop: its calls, the checks
of what it returns, the errors in one line, the clipped commands counted (one
per run: a campaign builds one for each). See :mod:`hexfail_mj.controllers` for
the interface.
"""

from __future__ import annotations

import inspect
import os
import traceback
from pathlib import Path

import mujoco
import numpy as np

from ..controllers import ControllerError
from ..core.controllers import EXTERNAL, external_command
from ..core.jit import announce_compile, entry_point
from ..core.loops import NEEDS_PLAN, run_span, span_start
from .replan import take_detection
from .reports import EMPTY, Report, report_key, report_of

__all__ = ["Spans", "UserController", "fly_external"]

_PACKAGE = str(Path(__file__).resolve().parents[1])


class Spans:
    """A prepared flight (:class:`~hexfail_mj.sim.flight.FlightSetup`) flown span by span.

    ``j``, ``reason``, ``steps``: rows recorded, end reason, steps taken so far (as the compiled loop returns them).
    With kind EXTERNAL a stop for a plan is a detection to report (:meth:`report`), not a re-plan.
    """

    def __init__(self, fs):
        self.fs = fs
        mujoco.mj_forward(fs.model, fs.data)
        self.head = (fs.model._address, fs.data._address, fs.split)
        tab, pl, runs, me, rec, qpos, qvel, ctrl, xfrc, ctrlrange, act, sensordata, legs = fs.tail
        self._start_args = (pl, runs, qpos, qvel, ctrlrange, act, tab.setpoint)
        announce_compile(run_span, like=fs.tail[1])
        self._span = entry_point(run_span, 0, *self.head, 0, 1, fs.n_steps, 0, *fs.tail)
        self._start = entry_point(span_start, 0, *self._start_args)
        self._command = entry_point(external_command, np.zeros(runs.wr.shape[1]), runs.wr[0])
        self.runs, self.n = runs, runs.wr.shape[1]
        self.external = tab.kind == EXTERNAL
        self.estimate = bool(pl.sensors.on)
        self.j = self.reason = self.steps = 0
        self._report, self._changed_s = EMPTY, None

    def start(self, k: int) -> int:
        """The front half of control step k (:func:`~hexfail_mj.core.loops.span_start`): the events due,
        the state (``self.x``, ``self.state``), the setpoint, the IMU sample, the residual detector; every
        detection due there is taken (:meth:`report`). Returns the configuration the controller is in."""
        c = int(self._start(k, *self._start_args))
        while c == NEEDS_PLAN:
            self._take(k)
            c = int(self._start(k, *self._start_args))
        return c

    def _take(self, k: int) -> None:
        """A detection at step k: the belief updated and the request cleared (kind EXTERNAL), or the
        paper's re-plan."""
        fs = self.fs
        if not self.external:
            fs.replan(k)
            return
        cfg = fs.cfg
        *_, found = take_detection(0, k, self.runs, fs.failures, cfg.detect, cfg.detect_delay_s, cfg.timestep_s)
        fs.detections.append(found)
        self._changed_s = round(k * cfg.timestep_s, 9)

    def report(self) -> Report:
        """What the detector has reported so far (cumulative; :func:`~hexfail_mj.sim.reports.report_of`)."""
        if self._changed_s is not None:
            new = report_of(self.runs, 0, self._changed_s)
            if report_key(new) != report_key(self._report):
                self._report = new
            self._changed_s = None
        return self._report

    @property
    def setpoint(self) -> np.ndarray:
        """The setpoint computed by :meth:`start`: the hover, or a landing's descent (a view)."""
        return self.runs.sp[0]

    @property
    def x(self) -> np.ndarray:
        """The true paper state computed by :meth:`start` (a view: copy it to keep it)."""
        return self.runs.x[0]

    @property
    def state(self) -> np.ndarray:
        """The state the built-in controllers read at this control step (a view): the estimate with the
        sensor model on (``runs.xhat``), else the true paper state."""
        return self.runs.xhat[0] if self.estimate else self.runs.x[0]

    @property
    def imu(self) -> np.ndarray:
        """The IMU sample of this control step (a view): gyro p, q, r [rad/s] and specific force
        [m/s^2], body FRD."""
        return self.runs.imu[0]

    def command(self, omega, checked: bool = False) -> None:
        """Rotor speed commands [rad/s] for the control step to come (kind EXTERNAL); ``checked``: omega is
        already n finite floats (:meth:`UserController.command`)."""
        if not checked:
            omega = np.asarray(omega, dtype=float)
            if omega.shape != (self.n,) or not np.isfinite(omega).all():
                raise ControllerError(f"a controller must return {self.n} finite rotor speeds [rad/s], got {omega!r}")
        self._command(omega, self.runs.wr[0])

    def advance(self, k0: int, k1: int) -> int:
        """Fly steps k0 .. k1 - 1; returns the end reason (0: flying, or the flight's last step reached)."""
        self.j, self.reason, self.steps = self._span(0, *self.head, k0, k1, self.fs.n_steps, self.j, *self.fs.tail)
        while self.reason == NEEDS_PLAN:  # a detection between control steps: take it, resume there
            self._take(self.steps)
            self.j, self.reason, self.steps = self._span(
                0, *self.head, self.steps, k1, self.fs.n_steps, self.j, *self.fs.tail
            )
        return self.reason


def _where(path: str) -> str:
    """A file's path as the user would type it: relative to the working folder when inside it."""
    try:
        return os.path.relpath(path) if not os.path.relpath(path).startswith("..") else path
    except ValueError:  # another drive
        return path


def _source(fn) -> tuple[str, int] | None:
    """(file, line) where a callable is defined, or None."""
    target = fn if inspect.isfunction(fn) or inspect.ismethod(fn) else type(fn).__call__
    code = getattr(inspect.unwrap(target), "__code__", None) if target is not None else None
    return (code.co_filename, code.co_firstlineno) if code is not None else None


class UserController:
    """A Python controller factory ``make`` (:mod:`hexfail_mj.controllers`) in the loop of one run.

    :meth:`configure` calls ``make(report, airframe)`` (at the start with the empty report, then at
    each change of what the detector reports) and checks its command; :meth:`command` calls it and
    checks its rotor speeds. Any exception from the user's code, or a return that is not what the
    interface asks for, becomes a one-line :class:`~hexfail_mj.controllers.ControllerError` naming the
    user's file and line and the flight time. ``clipped``: rotor commands outside [0, omega_max] so
    far (control steps x rotors); ``imu``: whether ``command`` takes the IMU sample (a parameter ``imu``).
    """

    def __init__(self, make, spec: str, airframe):
        self.make, self.spec, self.airframe = make, spec, airframe
        self.n, self.omega_max = airframe.n_rotors, float(airframe.omega_max)
        self.fn = None
        self.imu = False
        self.clipped = 0
        self.reports: list[Report] = []
        where = _source(make)
        self._files = {os.path.realpath(where[0])} if where else set()

    def _fail(self, text: str, t_s: float, fn=None, error: BaseException | None = None):
        """A ControllerError: '<spec>: <text> at t = <t> s (<file>:<line>)[: <Exception>: <message>]'."""
        loc = None
        if error is not None:
            frames = traceback.extract_tb(error.__traceback__)
            mine = [f for f in frames if os.path.realpath(f.filename) in self._files]
            outside = [f for f in frames if not os.path.realpath(f.filename).startswith(_PACKAGE + os.sep)
                       or os.path.realpath(f.filename) in self._files]  # fmt: skip
            frame = (mine or outside or [None])[-1]
            if frame is not None:
                loc = (frame.filename, frame.lineno)
        if loc is None and fn is not None:
            loc = _source(fn)
        where = f" ({_where(loc[0])}:{loc[1]})" if loc else ""
        what = ""
        if error is not None:
            lines = str(error).strip().splitlines()
            what = f": {type(error).__name__}" + (f": {lines[0]}" if lines else "")
        return ControllerError(f"{self.spec!r}: {text} at t = {t_s:.6g} s{where}{what}")

    def configure(self, report: Report, t_s: float) -> None:
        """Call ``make(report, airframe)`` at flight time t_s [s] and check the command it returns."""
        self.reports.append(report)
        try:
            fn = self.make(report, self.airframe)
        except Exception as e:  # noqa: BLE001 - a user's make may fail in any way: one line, never a traceback
            raise self._fail("make raised", t_s, self.make, e) from None
        if not callable(fn):
            raise self._fail(f"make returned {_short(fn)}, expected a function command(x, setpoint, t_s)", t_s,
                             self.make)  # fmt: skip
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # a builtin without a signature: call it as documented
            sig = None
        imu = sig is not None and "imu" in sig.parameters
        if sig is not None:
            try:
                sig.bind(None, None, None, **({"imu": None} if imu else {}))
            except TypeError:
                raise self._fail(f"make returned command{sig}, which cannot be called as command(x, setpoint, "
                                 "t_s[, imu])", t_s, fn) from None  # fmt: skip
        where = _source(fn)
        if where:
            self._files.add(os.path.realpath(where[0]))
        self.fn, self.imu = fn, imu

    def command(self, x, setpoint, t_s: float, imu=None) -> np.ndarray:
        """The user's rotor speeds (n,) [rad/s] for state x, setpoint and flight time t_s, checked; the
        commands outside [0, omega_max] are counted in ``clipped`` (the core clips them)."""
        try:
            out = self.fn(x, setpoint, t_s, imu=imu) if self.imu else self.fn(x, setpoint, t_s)
        except Exception as e:  # noqa: BLE001 - a user's command may fail in any way
            raise self._fail("command raised", t_s, self.fn, e) from None
        n = self.n
        try:
            omega = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            omega = None
        if omega is None or omega.shape != (n,):
            got = _short(out) if omega is None else f"an array of shape {omega.shape}"
            raise self._fail(f"command returned {got}, expected {n} rotor speeds [rad/s] (shape ({n},))", t_s,
                             self.fn)  # fmt: skip
        if not (omega.min() >= 0.0 and omega.max() <= self.omega_max):  # NaN fails both: one check per step
            bad = np.flatnonzero(~np.isfinite(omega))
            if bad.size:
                raise self._fail(f"command returned {omega[bad[0]]} for motor {bad[0] + 1}, expected {n} finite "
                                 "rotor speeds [rad/s]", t_s, self.fn)  # fmt: skip
            self.clipped += int(np.count_nonzero((omega < 0.0) | (omega > self.omega_max)))
        return omega


def _short(value) -> str:
    """A value as an error message shows it: its repr cut to 40 characters, and its type."""
    text = repr(value).replace("\n", " ")
    return f"{text[:40] + '...' if len(text) > 40 else text} ({type(value).__name__})"


def fly_external(fs, make, spec: str | None = None):
    """Fly the set-up ``fs`` (kind EXTERNAL) with the Python controller factory ``make``.

    ``make`` is called at t = 0 with the empty report and again where what the flight's detector
    reports changes (:class:`~hexfail_mj.sim.reports.Report`); its command every control step with
    the state the built-in controllers read (:attr:`Spans.state`) and, on request, the IMU sample.
    Returns (rows recorded, end reason, steps taken, the :class:`UserController`), as the compiled
    loop does, plus the controller's counts.
    """
    cfg = fs.cfg
    spans = Spans(fs)
    user = make if isinstance(make, UserController) else UserController(make, spec or cfg.controller, cfg.airframe)
    every, dt = cfg.steps_per_control, cfg.timestep_s
    user.configure(EMPTY, 0.0)
    told = EMPTY
    for k in range(0, fs.n_steps + 1, every):
        spans.start(k)
        report = spans.report()
        t = k * dt
        if report is not told:
            told = report
            fs.reports.append((k, report))
            user.configure(report, t)
        omega = user.command(spans.state.copy(), spans.setpoint.copy(), t, spans.imu.copy() if user.imu else None)
        spans.command(omega, checked=True)
        if spans.advance(k, min(k + every, fs.n_steps + 1)):
            break
    return spans.j, spans.reason, spans.steps, user
