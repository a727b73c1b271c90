"""A campaign of a Python controller: MuJoCo's batch flies every run one control period per call.

A user's controller (:mod:`hexfail_mj.controllers`) needs Python at every
control step. :func:`fly_python` flies a campaign's runs in lockstep: one
``mjb_apply`` call per control period flies every live run on MuJoCo's
threads (:func:`~hexfail_mj.core.batch_span.batch_span` with ``start``: the
period its command was written for, then the front half of its next control
step, :func:`~hexfail_mj.core.loops.control_start`: events, state, setpoint,
IMU sample, estimate, residual detector). A run whose detector reports stops
there; its detection is taken in Python
(:func:`~hexfail_mj.sim.replan.take_detection`) and the run starts that step
again. Then Python computes every live run's command, one call per run (the
per-run form: each run its own ``make`` and ``command``,
:class:`~hexfail_mj.sim.external.UserController`) or one call for all (the
batched form, :class:`BatchedController`), and writes it into the runs' ``wr``
(kind EXTERNAL). This is, run for run, what a single flight's
:func:`~hexfail_mj.sim.external.fly_external` does, so that a campaign's run is
the flight ``fly`` flies from the same scenario.
"""

from __future__ import annotations

import time

import numpy as np

from ..controllers import ControllerError, load_controller
from .external import UserController
from .reports import EMPTY, report_key, report_of

__all__ = ["BatchedController", "PerRun", "controller_factory", "fly_python", "is_batched"]


def is_batched(factory) -> bool:
    """Whether ``factory`` is a batched controller's (:func:`hexfail_mj.controllers.batched`)."""
    return bool(getattr(factory, "batched", False))


def _with_run(e: ControllerError, spec: str, runs: str) -> ControllerError:
    """The one-line error of a run's controller with the run named after the spec."""
    text, head = str(e), f"{spec!r}: "
    return ControllerError(f"{head}{runs}: {text[len(head) :]}" if text.startswith(head) else f"{runs}: {text}")


def _runs_text(runs, first: int = 0) -> str:
    shown = ", ".join(str(int(i) + first) for i in runs[:5])
    return f"run{'s' if len(runs) > 1 else ''} {shown}{', ...' if len(runs) > 5 else ''}"


class PerRun:
    """The per-run form: one :class:`~hexfail_mj.sim.external.UserController` per run (``make`` called
    for each run, again each time its report changes; ``command`` once per run and control step)."""

    def __init__(self, make, spec: str, airframe, n_runs: int, first_run: int = 0):
        """``make``: the factory, or a function of no argument giving each run its own (``indi``: its
        filters are the flight's)."""
        self.spec, self.n, self.first = spec, airframe.n_rotors, first_run
        makes = [make() for _ in range(n_runs)] if getattr(make, "per_flight", False) else [make] * n_runs
        self.users = [UserController(m, spec, airframe) for m in makes]

    @property
    def imu(self) -> bool:
        return any(u.imu for u in self.users)

    @property
    def clipped(self) -> np.ndarray:
        return np.array([u.clipped for u in self.users], dtype=np.int64)

    def report(self, runs, reports, t_s: float) -> None:
        for i, r in zip(runs, reports, strict=True):
            try:
                self.users[i].configure(r, t_s)
            except ControllerError as e:
                raise _with_run(e, self.spec, f"run {i + self.first}") from None

    def command(self, runs, X, SP, t_s: float, IMU=None) -> np.ndarray:
        out = np.empty((len(runs), self.n))
        for j, i in enumerate(runs):
            u = self.users[i]
            try:
                out[j] = u.command(X[j].copy(), SP[j].copy(), t_s, IMU[j].copy() if u.imu else None)
            except ControllerError as e:
                raise _with_run(e, self.spec, f"run {i + self.first}") from None
        return out


class BatchedController(UserController):
    """The batched form (:func:`hexfail_mj.controllers.batched`) for ``n_runs`` runs: ``make_batch(airframe,
    n_runs)`` called once; its object's ``report(runs, failed)`` at t = 0 with every run and the empty
    reports, then with the runs whose report changed; its ``command(X, setpoints, t_s, runs[, imu])``
    once per control step with every live run. The calls are checked and their errors are one line, as
    a :class:`~hexfail_mj.sim.external.UserController`'s; ``clipped_runs``: per run, the rotor commands
    outside [0, omega_max]. :meth:`configure` and :meth:`command` fly it as run 0 of one flight (``fly``)."""

    def __init__(self, make_batch, spec: str, airframe, n_runs: int = 1, first_run: int = 0, campaign: bool = False):
        super().__init__(make_batch, spec, airframe)
        self.n_runs, self.first, self.campaign = n_runs, first_run, campaign
        self.clipped_runs = np.zeros(n_runs, dtype=np.int64)
        try:
            ctl = make_batch(airframe, n_runs)
        except Exception as e:  # noqa: BLE001 - a user's factory may fail in any way: one line
            raise self._fail("make_batch raised", 0.0, make_batch, e) from None
        for name in ("report", "command"):
            if not callable(getattr(ctl, name, None)):
                raise self._fail(f"make_batch returned {type(ctl).__name__} without a method {name}, expected an "
                                 "object with report(runs, failed) and command(X, setpoints, t_s, runs)", 0.0,
                                 make_batch)  # fmt: skip
        import inspect

        try:
            self.imu = "imu" in inspect.signature(ctl.command).parameters
        except (TypeError, ValueError):
            self.imu = False
        for fn in (ctl.report, ctl.command):
            self._note(fn)
        self.ctl, self.fn = ctl, ctl.command

    def _note(self, fn) -> None:
        import os

        from .external import _source

        where = _source(fn)
        if where:
            self._files.add(os.path.realpath(where[0]))

    def report(self, runs, reports, t_s: float) -> None:
        """Tell runs ``runs`` (indices 0..n_runs-1) of their detector's reports (a list of Report)."""
        runs = np.asarray(runs, dtype=np.int64)
        self.reports.extend(reports)
        try:
            self.ctl.report(runs.copy(), list(reports))
        except Exception as e:  # noqa: BLE001
            raise self._named(
                self._fail("report raised", t_s, self.ctl.report, e), _runs_text(runs, self.first)
            ) from None

    def command_runs(self, runs, X, SP, t_s: float, IMU=None) -> np.ndarray:
        """The rotor speeds (M, n) [rad/s] of live runs ``runs`` (M,) for their states X (M, 12) and
        setpoints SP (M, 4) at flight time t_s, checked and their clipped commands counted."""
        runs = np.asarray(runs, dtype=np.int64)
        args = (X.copy(), SP.copy(), t_s, runs.copy())
        try:
            out = self.ctl.command(*args, imu=IMU.copy()) if self.imu else self.ctl.command(*args)
        except Exception as e:  # noqa: BLE001 - a user's command may fail in any way
            raise self._named(self._fail("command raised", t_s, self.fn, e), _runs_text(runs, self.first)) from None
        M, n = len(runs), self.n
        try:
            omega = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            omega = None
        if omega is None or omega.shape != (M, n):
            got = type(out).__name__ if omega is None else f"an array of shape {omega.shape}"
            raise self._fail(f"command returned {got}, expected ({M}, {n}) rotor speeds [rad/s] (a row per "
                             "run passed)", t_s, self.fn)  # fmt: skip
        bad = np.argwhere(~np.isfinite(omega))
        if bad.size:
            j, m = bad[0]
            e = self._fail(f"command returned {omega[j, m]} for motor {m + 1}, expected finite rotor speeds [rad/s]",
                           t_s, self.fn)  # fmt: skip
            raise self._named(e, f"run {runs[j] + self.first}") from None
        self.clipped_runs[runs] += np.count_nonzero((omega < 0.0) | (omega > self.omega_max), axis=1)
        self.clipped = int(self.clipped_runs.sum())
        return omega

    def _named(self, e: ControllerError, runs: str) -> ControllerError:
        """A campaign's error names its run(s); a single flight's (``fly``) has none to name."""
        return _with_run(e, self.spec, runs) if self.campaign else e

    # one flight (fly): run 0, with UserController's calls
    def configure(self, report, t_s: float) -> None:
        self.report([0], [report], t_s)

    def command(self, x, setpoint, t_s: float, imu=None) -> np.ndarray:
        return self.command_runs([0], x[None], setpoint[None], t_s, None if imu is None else imu[None])[0]


class _Batch:
    """A :class:`BatchedController` as the campaign loop calls it (the same methods as :class:`PerRun`)."""

    def __init__(self, ctl: BatchedController):
        self.ctl, self.imu = ctl, ctl.imu

    @property
    def clipped(self) -> np.ndarray:
        return self.ctl.clipped_runs.copy()

    def report(self, runs, reports, t_s: float) -> None:
        self.ctl.report(runs, reports, t_s)

    def command(self, runs, X, SP, t_s: float, IMU=None) -> np.ndarray:
        return self.ctl.command_runs(runs, X, SP, t_s, IMU)


def load_factory(spec: str, control_rate_hz: float = 1000.0):
    """The factory a controller spec names (``module:function``, ``file.py:function``; ``indi``: a function
    giving a fresh factory per run, marked ``per_flight``)."""
    if spec == "indi":  # a fresh INDI factory per flight (its filters' state)
        from ..allocators.indi import make_indi

        def fresh():
            return make_indi(control_rate_hz)

        fresh.per_flight = True
        return fresh
    return load_controller(spec)


def controller_factory(spec: str, airframe, n_runs: int, control_rate_hz: float = 1000.0, first_run: int = 0):
    """The campaign's Python controller named ``spec`` for ``n_runs`` runs: the batched form if its
    function is a batched factory, else the per-run form; ``first_run``: the campaign's id of run 0
    (for the errors)."""
    make = load_factory(spec, control_rate_hz)
    if is_batched(make):
        return _Batch(BatchedController(make, spec, airframe, n_runs, first_run, campaign=True))
    return PerRun(make, spec, airframe, n_runs, first_run)


def fly_python(engine, ctl, n_steps: int, every: int, dt: float, progress=None):
    """Fly every run of ``engine`` (:class:`hexfail_mj.sim.batch._Engine`, kind EXTERNAL) with the Python
    controller ``ctl`` (:func:`controller_factory`), one control period per call of MuJoCo's batch.

    Returns (wall time [s], interrupted, rotor commands clipped per run)."""
    c = engine.chunk = engine.chunk._replace(start=True)
    runs, estimate = c.runs, bool(c.pl.sensors.on)
    state = runs.xhat if estimate else runs.x  # what the built-in controllers read
    N = runs.x.shape[0]
    told = [EMPTY] * N
    t0 = time.perf_counter()
    engine.advance(0, plan_again=True)  # every run's first control step: its state, setpoint, IMU sample
    ctl.report(np.arange(N), [EMPTY] * N, 0.0)
    k, shown = 0, 0
    try:
        while True:
            live = np.flatnonzero(~engine.chunk.done)
            if live.size == 0:
                break
            t = k * dt
            tell = []
            for i in live[~np.isnan(engine.changed_s[live])]:  # Spans.report: a changed report (its time aside) is told
                new = report_of(runs, i, float(engine.changed_s[i]))
                engine.changed_s[i] = np.nan
                if report_key(new) != report_key(told[i]):
                    told[i] = new
                    tell.append(i)
            if tell:
                ctl.report(tell, [told[i] for i in tell], t)
            omega = ctl.command(live, state[live], runs.sp[live], t, runs.imu[live] if ctl.imu else None)
            runs.wr[live] = np.where(omega >= 0.0, np.sqrt(np.maximum(omega, 0.0)), -1.0)  # external_command
            k = min(k + every, n_steps + 1)
            engine.advance(k, plan_again=True)
            if progress is not None and k - shown >= 200:
                shown = k
                progress(min(1.0, k / max(1, n_steps)))
    except KeyboardInterrupt:
        return time.perf_counter() - t0, True, ctl.clipped
    return time.perf_counter() - t0, False, ctl.clipped
