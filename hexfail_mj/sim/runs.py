"""A set of runs as the compiled core's inputs: the one set-up of a single flight and of a campaign.

:func:`core_inputs` turns what each run is (its failure events, disturbance
torque, detector, environment and metric reference time) into the plant
constants, the :class:`~hexfail_mj.core.step.Runs` rows and the
:class:`~hexfail_mj.core.loops.Measure` that :func:`~hexfail_mj.core.loops.run_span`
reads, so that ``fly`` (one run) and a campaign (many) fill them the same way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.detector import detector_constants, new_detector
from ..core.features import features_for
from ..core.loops import Measure
from ..core.plant import plant_constants
from ..core.reduce import new_accumulators, reduction_windows
from ..core.step import new_runs
from .environment import Environment, configure_plant, configure_run

__all__ = ["RunSpec", "core_inputs", "with_features"]


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run for the core: its failure events (rows of ``Runs.ev_*``: step, kind, 0-based motor,
    value[, eta]), constant body torque (FRD) [N m], whether the residual detector watches it, its
    landing, wind and seed (:class:`~hexfail_mj.sim.environment.Environment`), and where its metrics
    start [s]."""

    events: list
    torque_nm: tuple[float, float, float]
    residual: bool
    environment: Environment
    reference_s: float


def core_inputs(p, dt: float, every: int, omega_hover, specs, setpoint, duration_s: float,
                altitude_m: float, noise=None, ground_effect: bool = False):  # fmt: skip
    """(plant constants, Runs, Measure) of the runs ``specs`` (:class:`RunSpec`), flown at physics
    step ``dt`` [s] with control every ``every`` steps, starting at the healthy hover speeds
    ``omega_hover`` (n,) [rad/s]; ``noise``: the sensor model (None: the true state)."""
    N, period = len(specs), every * dt
    pl = plant_constants(p, dt, every)
    det = new_detector(N, p.n_rotors, [s.residual for s in specs], np.asarray(omega_hover),
                       detector_constants(p, period))  # fmt: skip
    runs = new_runs([s.events for s in specs], omega_hover, pl.spin, [s.torque_nm for s in specs], det)
    turbulent = any(s.environment.turbulence is not None for s in specs)
    pl = configure_plant(pl, p, noise, turbulent, ground_effect, 1.0 / period)
    for i, s in enumerate(specs):
        configure_run(runs, i, s.environment, altitude_m, dt)
    windows = np.array([reduction_windows(s.reference_s, duration_s) for s in specs]).reshape(N, 2)
    me = Measure(
        count_from=np.array([int(round(s.reference_s / dt)) for s in specs], dtype=np.int64),
        tail_start_s=np.ascontiguousarray(windows[:, 0]),
        growth_ref_s=np.ascontiguousarray(windows[:, 1]),
        acc=new_accumulators(N),
        setpoint=setpoint,
    )
    return pl, runs, me


def with_features(pl, tab, runs):
    """``pl`` with the optional parts the loop of controller tables ``tab`` and ``runs`` needs
    (:func:`hexfail_mj.core.features.features_for`: the controller's kind, the residual detector on a
    run, the sensor model, the turbulence)."""
    return pl._replace(
        features=features_for(int(tab.kind), bool(runs.det.on.any()), bool(pl.sensors.on), bool(pl.turbulent))
    )
