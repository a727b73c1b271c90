"""Batched controllers as a user writes them, flown by tests/test_user_campaign.py.

``paper_law``: the paper's law in numpy (tests/user_controller.py's ``make``) for every run at once,
recording what it is passed; the others fail in the ways the campaign must report in one line.
"""

import numpy as np

from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.controllers import batched

#: Every call: ("report", runs, reports) and ("command", runs, t_s).
LOG = []


class PaperLaw:
    def __init__(self, airframe, n_runs):
        self.p, self.laws = airframe, [None] * n_runs
        self.failed = [()] * n_runs

    def report(self, runs, failed):
        LOG.append(("report", runs.tolist(), list(failed)))
        for i, r in zip(runs, failed, strict=True):
            self.failed[i], self.laws[i] = r, None

    def command(self, X, setpoints, t_s, runs):
        LOG.append(("command", runs.tolist(), t_s))
        out = np.empty((len(runs), self.p.n_rotors))
        for j, i in enumerate(runs):
            if self.laws[i] is None:  # the hover setpoint arrives with the first call
                self.laws[i] = law(self.failed[i], self.p, setpoints[j])
            out[j] = self.laws[i].rotor_speeds(X[j])
        return out


def law(failed, airframe, setpoint):
    """The paper's controller re-planned for the Report ``failed`` (tests/user_controller.py's law)."""
    rotors = tuple(m - 1 for m, k in zip(failed, failed.kinds, strict=True) if k != "partial")
    eta, stuck = np.ones(airframe.n_rotors), {}
    for m, e, k, held in zip(failed, failed.effectiveness, failed.kinds, failed.held_rad_s, strict=True):
        if k == "partial":
            eta[m - 1] = e
        elif k == "stuck":
            stuck[m - 1] = held**2
    return make_controller(rotors, airframe, setpoint=setpoint, best_effort=bool(failed),
                           effectiveness=eta if "partial" in failed.kinds else None, stuck=stuck or None)  # fmt: skip


@batched
def paper_law(airframe, n_runs):
    return PaperLaw(airframe, n_runs)


class Raising(PaperLaw):
    def command(self, X, setpoints, t_s, runs):
        if t_s >= 0.2:
            return X[:, 99]
        return super().command(X, setpoints, t_s, runs)


@batched
def raising(airframe, n_runs):
    return Raising(airframe, n_runs)


class OneRowShort(PaperLaw):
    def command(self, X, setpoints, t_s, runs):
        return super().command(X, setpoints, t_s, runs)[1:]


@batched
def one_row_short(airframe, n_runs):
    return OneRowShort(airframe, n_runs)


@batched
def no_command(airframe, n_runs):
    return object()


def raising_when_told(failed, airframe):
    """A per-run controller whose make fails on its first report of a failure."""
    if failed:
        raise ValueError(f"no mixer without motor {failed[0]}")
    return lambda x, setpoint, t_s: np.full(airframe.n_rotors, 400.0)
