"""A campaign of a Python controller: MuJoCo's batch flies every run one control period per call.

A user's controller (:mod:`hexfail_mj.controllers`) needs Python at every
control step. :func:`fly_python` flies a campaign's runs in lockstep: one
``mjb_apply`` call per control period flies every live run on MuJoCo's
threads (:func:`~hexfail_mj.core.batch_span.batch_span` with ``start``: the
period its command was written for, then the start of its next control step,
:func:`~hexfail_mj.core.batch_span.start_run`: events, paper state, setpoint),
then Python computes every live run's next command, either one call per run
(the per-run form, ``make(failed, airframe)`` giving each run its own
``command``) or one call for all (the batched form, :func:`batched`). The
command is written into the runs' ``wr`` (kind EXTERNAL), as a single
flight's :class:`~hexfail_mj.sim.external.Spans` does, so that a run of the
campaign is the flight ``fly`` flies from the same scenario.

A run whose detector reports (the oracle's switch, or a re-plan when the loop
stops for one) gets the new report at its next control step: the per-run form
calls that run's ``make`` again, the batched form's ``report`` is called with
the runs whose report changed.
"""

from __future__ import annotations

import inspect
import time
import traceback
from pathlib import Path

import numpy as np

from ..controllers import ControllerError, load_controller

__all__ = ["UserControllerError", "PerRun", "Batched", "controller_factory", "fly_python", "is_batched",
           "report_of"]  # fmt: skip


class UserControllerError(ControllerError):
    """A user's controller raised, or returned something that is not a command: the message is one line
    naming the user's file and line (when it raised), the run, the flight time and what went wrong."""


def is_batched(factory) -> bool:
    """Whether ``factory`` is a batched controller's (:func:`hexfail_mj.controllers.batched`)."""
    return bool(getattr(factory, "batched", False))


class _Report(tuple):
    """Stand-in for :class:`hexfail_mj.controllers.Report` (the `user` branch's) until it is merged."""

    effectiveness: tuple = ()
    kinds: tuple = ()
    t_s = None

    @classmethod
    def of(cls, motors, effectiveness, kinds, t_s):
        r = cls(motors)
        r.effectiveness, r.kinds, r.t_s = tuple(effectiveness), tuple(kinds), t_s
        return r


def _report_type():
    from .. import controllers

    return getattr(controllers, "Report", _Report)


def report_of(detections, failed=(), t_s=None):
    """The detector's report after ``detections`` (dicts of :attr:`FlightRecord.detections`, in order):
    the motors reported so far (numbers 1..n, sorted) with their last estimated effectiveness and
    kind, and the time of the last report (None: healthy). A :class:`hexfail_mj.controllers.Report`."""
    eff: dict[int, tuple[float, str]] = {}
    last = None
    for d in detections:
        for m, e, k in zip(d["motors"], d["effectiveness"], d["kinds"], strict=True):
            eff[int(m)] = (float(e), str(k))
        last = float(d["t_s"])
    motors = tuple(sorted(eff))
    return _report_type().of(motors, tuple(eff[m][0] for m in motors), tuple(eff[m][1] for m in motors), last)


def _where(exc: BaseException, files) -> str:
    """``file:line`` of the last traceback frame in one of the user's ``files`` (else the last frame)."""
    frames = traceback.extract_tb(exc.__traceback__)
    mine = [f for f in frames if Path(f.filename).resolve() in files]
    f = (mine or frames or [None])[-1]
    return f"{f.filename}:{f.lineno}" if f is not None else "?"


def _source_files(obj) -> set:
    try:
        return {Path(inspect.getsourcefile(obj)).resolve()}
    except (TypeError, OSError):
        return set()


class _Calls:
    """Calls into the user's code, each turned into a one-line :class:`UserControllerError` if it raises."""

    def __init__(self, spec: str, factory):
        self.spec, self.files = spec, _source_files(factory)

    def call(self, what: str, run, t_s: float, fn, *args):
        try:
            return fn(*args)
        except Exception as e:  # noqa: BLE001 - a user's code may fail in any way; report it in one line
            self.files |= _source_files(fn)
            raise UserControllerError(
                f"{self.spec}: {_where(e, self.files)}: {what} raised in {run} at t = {t_s:.3f} s: "
                f"{type(e).__name__}: {e}"
            ) from None


def _check(omega, rows: int, n: int, spec: str, who: str, t_s: float) -> np.ndarray:
    try:
        out = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        out = None
    shape = (rows, n) if rows else (n,)
    if out is None or out.shape != shape:
        got = type(omega).__name__ if out is None else f"shape {out.shape}"
        raise UserControllerError(f"{spec}: {who} at t = {t_s:.3f} s returned {got}: expected {shape} rotor "
                                  "speeds [rad/s]")  # fmt: skip
    bad = ~np.isfinite(out)
    if bad.any():
        where = np.argwhere(bad)[0]
        motor = where[-1] + 1
        raise UserControllerError(f"{spec}: {who} at t = {t_s:.3f} s returned a non-finite speed for motor {motor} "
                                  f"({out[tuple(where)]!r}): expected finite rotor speeds [rad/s]")  # fmt: skip
    return out


class PerRun:
    """The per-run form: ``make(failed, airframe)`` called for each run (its own objects), again each
    time the run's report changes; ``command(x, setpoint, t_s)`` called per run per control step."""

    def __init__(self, make, airframe, n_runs: int, spec: str):
        self.make, self.p, self.spec = make, airframe, spec
        self.calls = _Calls(spec, make)
        self.commands: list = [None] * n_runs
        self.n = airframe.n_rotors

    def report(self, runs, reports, t_s: float) -> None:
        for i, r in zip(runs, reports, strict=True):
            cmd = self.calls.call("make", f"run {i}", t_s, self.make, r, self.p)
            if not callable(cmd):
                raise UserControllerError(f"{self.spec}: make returned {type(cmd).__name__} for run {i} at "
                                          f"t = {t_s:.3f} s: expected a function command(x, setpoint, t_s)")  # fmt: skip
            self.commands[i] = cmd

    def command(self, runs, X, SP, t_s: float) -> np.ndarray:
        out = np.empty((len(runs), self.n))
        for j, i in enumerate(runs):
            om = self.calls.call("command", f"run {i}", t_s, self.commands[i], X[j].copy(), SP[j].copy(), t_s)
            out[j] = _check(om, 0, self.n, self.spec, f"command of run {i}", t_s)
        return out


class Batched:
    """The batched form (:func:`hexfail_mj.controllers.batched`): ``make_batch(airframe, n_runs)`` once
    for the campaign; its ``report(runs, failed)`` and ``command(X, setpoints, t_s, runs)`` take every
    run concerned at once."""

    def __init__(self, make_batch, airframe, n_runs: int, spec: str):
        self.spec, self.n = spec, airframe.n_rotors
        self.calls = _Calls(spec, make_batch)
        self.ctl = self.calls.call("make_batch", f"{n_runs} runs", 0.0, make_batch, airframe, n_runs)
        for name in ("report", "command"):
            if not callable(getattr(self.ctl, name, None)):
                raise UserControllerError(f"{spec}: make_batch returned {type(self.ctl).__name__}, without a "
                                          f"method {name}: expected an object with report(runs, failed) and "
                                          "command(X, setpoints, t_s, runs)")  # fmt: skip

    def report(self, runs, reports, t_s: float) -> None:
        runs = np.asarray(runs, dtype=np.int64)
        self.calls.call("report", _runs_text(runs), t_s, self.ctl.report, runs.copy(), list(reports))

    def command(self, runs, X, SP, t_s: float) -> np.ndarray:
        runs = np.asarray(runs, dtype=np.int64)
        om = self.calls.call("command", _runs_text(runs), t_s, self.ctl.command, X.copy(), SP.copy(), t_s,
                             runs.copy())  # fmt: skip
        return _check(om, len(runs), self.n, self.spec, f"command of runs {_runs_text(runs)[5:]}", t_s)


def _runs_text(runs) -> str:
    shown = ", ".join(str(int(i)) for i in runs[:5])
    return f"runs {shown}{', ...' if len(runs) > 5 else ''}"


def controller_factory(spec: str, airframe, n_runs: int, control_rate_hz: float = 1000.0):
    """The campaign's Python controller named ``spec`` (``module:function``, ``file.py:function``, or
    ``indi``) for ``n_runs`` runs: :class:`Batched` if the function is a batched factory, else :class:`PerRun`."""
    if spec == "indi":
        from ..allocators.indi import make_indi

        make = make_indi(control_rate_hz)
    else:
        make = load_controller(spec)
    return (Batched if is_batched(make) else PerRun)(make, airframe, n_runs, spec)


def fly_python(engine, ctl, scenarios, n_steps: int, every: int, dt: float, simple: bool, progress=None,
               switch_steps=None):  # fmt: skip
    """Fly every run of ``engine`` (:class:`hexfail_mj.sim.batch._Engine`, kind EXTERNAL) with the Python
    controller ``ctl`` (:class:`PerRun` or :class:`Batched`), one control period per call of MuJoCo's
    batch. ``simple``: the failures are known in advance (a run's report arrives with its SWITCH event,
    at ``switch_steps[i]``); else each re-plan's detection is the run's report. Returns (wall time [s],
    interrupted, clipped commands per run)."""
    c = engine.chunk = engine.chunk._replace(start=True)
    runs = c.runs
    N, wmax = len(scenarios), float(c.tab.omega_r_max)
    n_det = np.zeros(N, dtype=np.int64)  # detections each run's controller was told of
    config = np.zeros(N, dtype=np.int64)
    clipped = np.zeros(N, dtype=np.int64)
    t0 = time.perf_counter()
    engine.advance(0, plan_again=True)  # every run's first control step: its state and setpoint
    ctl.report(np.arange(N), [report_of(())] * N, 0.0)
    k, shown = 0, 0
    try:
        while True:
            live = np.flatnonzero(~engine.chunk.done)
            if live.size == 0:
                break
            t = k * dt
            changed = []
            for i in live:
                if simple and runs.config[i] != config[i]:
                    config[i] = runs.config[i]
                    s = scenarios[i]
                    changed.append((i, report_of([{"t_s": round(switch_steps[i] * dt, 9), "motors": list(s.failed),
                                                   "effectiveness": [0.0] * len(s.failed),
                                                   "kinds": ["total"] * len(s.failed)}])))  # fmt: skip
                elif not simple and len(engine.detections[i]) != n_det[i]:
                    n_det[i] = len(engine.detections[i])
                    changed.append((i, report_of(engine.detections[i])))
            if changed:
                ctl.report([i for i, _ in changed], [r for _, r in changed], t)
            omega = ctl.command(live, runs.x[live], runs.sp[live], t)
            wr = np.where(omega >= 0.0, np.sqrt(np.maximum(omega, 0.0)), -1.0)  # external_command's Omega_r
            runs.wr[live] = wr
            clipped[live] += np.any((wr < 0.0) | (wr > wmax), axis=1)  # what the control step clips
            k = min(k + every, n_steps + 1)
            engine.advance(k, plan_again=True)
            if progress is not None and k - shown >= 200:
                shown = k
                progress(min(1.0, k / max(1, n_steps)))
    except KeyboardInterrupt:
        return time.perf_counter() - t0, True, clipped
    return time.perf_counter() - t0, False, clipped
