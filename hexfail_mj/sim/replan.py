"""Failures as core events, and the re-plan a detection asks for (shared by fly and the campaign).

The compiled loops stop when a run needs a new plan (``runs.plan_req``: an
oracle's detection event, or the residual detector's finding); :class:`Planner`
then computes the controller for what the controller now believes (the
oracle: the true failures it has learnt of; the residual detector: its
estimated effectiveness per motor), appends it as a row of the tables, and
the loop resumes at the same step. Every controller is built by
:func:`hexfail_mj.analysis.controller.make_controller`.
"""

from __future__ import annotations

import numpy as np

from ..allocators.indi import append_indi_row
from ..analysis.controller import Controller, make_controller
from ..analysis.failures import Failure
from ..core.controllers import INDI, PX4
from ..core.paper_controller import PaperTables
from ..core.step import DEGRADE, DETECT, KILL, STUCK

__all__ = ["core_events", "Planner", "append_row", "failure_list", "take_detection"]


def core_events(failures, dt: float, n_steps: int, detect: str, delay_s: float) -> list[tuple]:
    """The core's events of a list of :class:`Failure`: each failure at its step; with the oracle, a
    detection ``delay_s`` after each (none after the end of the flight)."""
    out, seen = [], set()
    delay = int(round(delay_s / dt))
    for f in failures:
        k = int(round(f.t_s / dt))
        if f.kind == "total":
            out.append((k, KILL, f.index, 0, 0.0))
        elif f.kind == "partial":
            out.append((k, DEGRADE, f.index, 0, f.effectiveness))
        else:
            out.append((k, STUCK, f.index, 0, 1.0))
        if detect == "oracle" and k + delay <= n_steps and k + delay not in seen:
            seen.add(k + delay)
            out.append((k + delay, DETECT, 0, 0, 0.0))
    return out


def append_row(tab: PaperTables, c: Controller, p=None) -> PaperTables:
    """The tables with controller c as a new last row (the gain and setpoint are the tables'); INDI's
    (``tab.kind`` INDI) with its own row for airframe ``p``; PX4's (``tab.kind`` PX4) with the allocation
    without the motors c's trim has lost or holds stuck (CA_FAILURE_MODE = 1 generalised; a partial loss,
    of which PX4's allocation has no model, keeps the healthy mix)."""
    if tab.kind == INDI:
        tab = tab._replace(indi=append_indi_row(tab.indi, c, p))
    elif tab.kind == PX4:
        from ..controllers import px4_tables

        mix = px4_tables([c.trim.failed], p, tab.px4.airmode).mix
        tab = tab._replace(px4=tab.px4._replace(mix=np.ascontiguousarray(np.concatenate([tab.px4.mix, mix]))))
    return tab._replace(
        RaM=np.ascontiguousarray(np.concatenate([tab.RaM, c.RaM[None].astype(float)])),
        omega_r_bar=np.ascontiguousarray(np.concatenate([tab.omega_r_bar, c.omega_r_bar[None].astype(float)])),
        omega_bar=np.ascontiguousarray(np.concatenate([tab.omega_bar, c.trim.omega[None].astype(float)])),
    )


class Planner:
    """Builds (and caches) the controller for a believed failure state of one vehicle.

    Parameters are those of :func:`make_controller`; ``dt`` the physics step [s].
    """

    def __init__(self, p, K, setpoint, yaw_policy="release", position_frame="heading", dt=0.001):
        self.p, self.K, self.setpoint = p, K, setpoint
        self.yaw_policy, self.position_frame, self.dt = yaw_policy, position_frame, dt
        self.cache: dict = {}

    def controller(self, failed, eta, stuck) -> Controller:
        """Controller for 0-based ``failed`` rotors (total or stuck), effectiveness ``eta`` (n,) and
        ``stuck`` {rotor: squared speed}; best effort where no trim or allocation exists (not for the
        healthy vehicle: :class:`~hexfail_mj.analysis.trim.NoHoverTrimError` when it cannot hover)."""
        key = (tuple(failed), tuple(np.round(eta, 12)), tuple(sorted(stuck.items())))
        if key not in self.cache:
            partial = bool(np.any((eta > 0) & (eta < 1)))
            healthy = not failed and not partial  # the healthy vehicle must hover (else NoHoverTrimError)
            self.cache[key] = make_controller(
                tuple(failed), self.p, self.K, self.setpoint, self.yaw_policy, self.position_frame,
                best_effort=not healthy, effectiveness=eta if partial else None, stuck=stuck or None,
            )  # fmt: skip
        return self.cache[key]

    def plan(self, i: int, k: int, runs, tab: PaperTables, failures, detect: str, delay_s: float):
        """Plan run i at step k; returns (tables, controller, detection) with the run switched to the
        new row and its request cleared. ``detection``: see :func:`take_detection`."""
        failed, eta, stuck, detection = take_detection(i, k, runs, failures, detect, delay_s, self.dt)
        c = self.controller(failed, eta, stuck)
        tab = append_row(tab, c, self.p)
        runs.config[i] = tab.RaM.shape[0] - 1
        return tab, c, detection


def take_detection(i: int, k: int, runs, failures, detect: str, delay_s: float, dt: float):
    """What run i's detector reports at step k, where its loop stopped for a plan (``runs.plan_req[i]``).

    Updates the core's belief ``runs.det.eta_hat[i]`` (the effectiveness per motor, -1 for a motor
    known stuck; the oracle: the true failures due by k, ``delay_s`` after each; the residual
    detector: its finding ``found_eta``), resets the residual filter and clears the request; the
    caller re-plans its controller (:class:`Planner`) or reports to a Python one
    (:func:`hexfail_mj.sim.reports.report_of`). Returns (failed, eta, stuck, detection): the 0-based
    rotors believed lost or stuck, the effectiveness (n,) to plan for (1 for those), {rotor: squared
    held speed} of the stuck ones, and ``{"t_s", "motors", "effectiveness", "kinds", "delay_s"}`` of
    the motors newly reported (delay None for a motor that had not failed: a false alarm).
    """
    n = runs.eff.shape[1]
    t = k * dt
    truth = {f.index: f for f in failures}
    det = runs.det
    if detect == "oracle":
        delay = int(round(delay_s / dt))
        known = [f for f in failures if int(round(f.t_s / dt)) + delay <= k]
        new = [f.index for f in known if det.eta_hat[i, f.index] == 1.0]  # not learnt of before
        eta = np.ones(n)
        stuck: dict[int, float] = {}
        for f in known:
            if f.kind == "stuck":
                stuck[f.index] = float(runs.hold[i, f.index]) ** 2
            else:
                eta[f.index] = f.effectiveness
        det.eta_hat[i] = eta
        for s in stuck:
            det.eta_hat[i, s] = -1.0  # known stuck (not commanded)
    else:  # the residual detector's finding
        mask = int(det.found[i])
        new = [j for j in range(n) if mask >> j & 1]
        det.eta_hat[i, new] = det.found_eta[i, new]
        det.found[i] = 0
        eta = np.clip(det.eta_hat[i], 0.0, 1.0)
        stuck = {}
    det.r[i] = 0.0
    det.cand[i], det.count[i] = -1, 0
    det.wR_prev[i] = float(det.spin @ (det.wm[i] * (det.eta_hat[i] > 0)))  # no counter-torque step
    runs.plan_req[i] = 0
    failed = sorted(set(np.flatnonzero(eta == 0.0).tolist()) | set(stuck))
    detection = {
        "t_s": round(t, 9),
        "motors": [m + 1 for m in new],
        "effectiveness": [float(det.eta_hat[i, m]) if det.eta_hat[i, m] >= 0 else 1.0 for m in new],
        "kinds": ["stuck" if det.eta_hat[i, m] < 0 else _kind(det.eta_hat[i, m]) for m in new],
    }
    delays = [t - truth[m].t_s for m in new if m in truth and truth[m].t_s <= t + 1e-12]
    detection["delay_s"] = round(max(delays), 9) if delays else None  # None: a false alarm
    return failed, np.where(np.isin(np.arange(n), failed), 1.0, eta), stuck, detection


def _kind(eta: float) -> str:
    return "total" if eta == 0.0 else "partial"


def failure_list(failed, at_s, failures) -> tuple[Failure, ...]:
    """The failures of a flight or scenario: ``failures`` if given, else total losses of ``failed`` at at_s."""
    if failures:
        return tuple(failures)
    return tuple(Failure(int(m), float(at_s)) for m in sorted(failed))
