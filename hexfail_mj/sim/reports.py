"""What a detector tells a Python controller: the :class:`Report`, built from the core's detection data.

A flight (or a campaign's run) with a Python controller stops, as the paper's
does, where its detector reports something (``runs.plan_req``: an oracle's
detection event, the residual detector's finding). There
:func:`~hexfail_mj.sim.replan.take_detection` updates the core's belief
``runs.det.eta_hat`` (what the paper's controller would re-plan for) and
:func:`report_of` turns that belief into the :class:`Report` the user's
``make(failed, airframe)`` is called with: cumulative (every motor reported so
far), never what the detector has not found. See :mod:`hexfail_mj.controllers`
for the interface.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Report", "EMPTY", "report_of", "report_key"]

KINDS = ("total", "partial", "stuck")


class Report(tuple):
    """The detector's report: a tuple of the reported motor numbers 1..n, sorted, with what it estimates.

    A tuple, so that ``make(failed, airframe)`` code written for a set of motor numbers keeps working
    (``Report() == ()``, ``3 in report``).

    Attributes
    ----------
    effectiveness : tuple of float
        The detector's estimated effectiveness eta per reported motor (the fraction of its thrust and
        torque left): 0 for a total loss, 0 < eta < 1 for a partial one, 1 for a stuck motor (it
        produces the thrust of the speed it holds, whatever is commanded).
    kinds : tuple of str
        "total", "partial" or "stuck" per reported motor.
    t_s : float or None
        When the detector reported the latest change [s]; None for the healthy start (the empty report).
    held_rad_s : tuple of (float or None)
        The speed a stuck motor holds [rad/s] (what the oracle knows), None for the other kinds.
    """

    effectiveness: tuple
    kinds: tuple
    t_s: float | None
    held_rad_s: tuple

    def __new__(cls, motors=(), effectiveness=None, kinds=None, t_s=None, held_rad_s=None):
        motors = tuple(int(m) for m in motors)
        self = super().__new__(cls, motors)
        eff = effectiveness if effectiveness is not None else [0.0] * len(motors)
        self.effectiveness = tuple(float(e) for e in eff)
        self.kinds = tuple(kinds) if kinds is not None else ("total",) * len(motors)
        self.t_s = None if t_s is None else float(t_s)
        self.held_rad_s = tuple(held_rad_s) if held_rad_s is not None else (None,) * len(motors)
        if not (len(self.effectiveness) == len(self.kinds) == len(self.held_rad_s) == len(motors)):
            raise ValueError("a Report gives effectiveness, kinds and held_rad_s for each of its motors")
        if any(k not in KINDS for k in self.kinds):
            raise ValueError(f"a Report's kinds are {', '.join(KINDS)}, got {self.kinds}")
        return self

    def __repr__(self) -> str:
        return (f"Report({tuple(self)}, effectiveness={self.effectiveness}, kinds={self.kinds}, t_s={self.t_s}"
                + (f", held_rad_s={self.held_rad_s}" if "stuck" in self.kinds else "") + ")")  # fmt: skip

    def __reduce__(self):  # pickles (a campaign's worker processes) with its attributes
        return (Report, (tuple(self), self.effectiveness, self.kinds, self.t_s, self.held_rad_s))

    def as_dict(self) -> dict:
        """The report as JSON-ready data."""
        return {"t_s": self.t_s, "motors": list(self), "effectiveness": list(self.effectiveness),
                "kinds": list(self.kinds)}  # fmt: skip


#: The report at the healthy start: nothing found.
EMPTY = Report()


def report_of(runs, i: int, t_s: float | None) -> Report:
    """The cumulative report of run i from the core's belief: every motor whose believed effectiveness
    ``runs.det.eta_hat[i]`` is not 1 (-1: known stuck, its held speed ``runs.hold[i]``), at time ``t_s``.

    Call it after :func:`~hexfail_mj.sim.replan.take_detection` (which sets the belief where the
    loop stopped for a plan); it reads nothing the detector has not reported.
    """
    eta, hold = runs.det.eta_hat[i], runs.hold[i]
    motors = np.flatnonzero(eta != 1.0)
    if motors.size == 0:
        return EMPTY
    kinds = tuple("stuck" if eta[m] < 0 else ("total" if eta[m] == 0.0 else "partial") for m in motors)
    return Report(
        motors + 1,
        [1.0 if eta[m] < 0 else float(eta[m]) for m in motors],
        kinds,
        t_s,
        [float(hold[m]) if k == "stuck" else None for m, k in zip(motors, kinds, strict=True)],
    )


def report_key(report: Report) -> tuple:
    """What a report says, for telling a changed report from the same one (its time aside)."""
    return tuple(report), report.effectiveness, report.kinds
