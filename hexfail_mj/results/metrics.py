"""Metrics and the flight verdict, computed from a :class:`FlightRecord`.

Verdicts (thresholds justified below, not tuned to any case):

* ``"lost"``: the flight ended on the ground or upside down, or the vehicle
  did not hold its hover point: final position error above
  :data:`HOLD_M` or any error above :data:`LOST_M` after the kill.
* ``"recovered"``: position held and heading held: |final yaw rate| at most
  :data:`YAW_RATE_HELD` and the final heading within :data:`HEADING_HELD`
  of the setpoint.
* ``"yaw_sacrificed"``: position held, heading not (spinning or drifting).

HOLD_M = 0.25 m is half the arm length l: a hover that ends farther away than
that from its point has not recovered it. LOST_M = 2 m (four arm lengths) is
the excursion beyond which no hover-recovery claim makes sense. The heading is
"held" when it is within 3 degrees and turns slower than 0.05 rad/s (one turn
in two minutes); an uncontrolled yaw (Cases 1/2) drifts and a yaw-released one
(Cases 3/5) spins far past both.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.reduce import new_accumulators, reduce_samples
from ..sim.flight import FlightRecord

__all__ = [
    "flight_metrics",
    "verdict",
    "verdict_of",
    "metrics_dict",
    "metrics_from_accumulators",
    "position_error",
    "speed",
    "tilt_deg",
    "heading_error",
    "VERDICTS",
    "HOLD_M",
    "LOST_M",
    "YAW_RATE_HELD",
    "HEADING_HELD",
]

VERDICTS = ("recovered", "yaw_sacrificed", "lost")
HOLD_M = 0.25
LOST_M = 2.0
YAW_RATE_HELD = 0.05
HEADING_HELD = math.radians(3.0)


def position_error(x: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
    """|position - setpoint| [m] over the last axis of x (..., 12)."""
    d = x[..., 0:3] - np.asarray(setpoint)[..., 0:3]
    return np.sqrt(np.sum(d * d, axis=-1))


def tilt_deg(x: np.ndarray) -> np.ndarray:
    """Angle between body k and the vertical [deg]: cos(tilt) = cos(phi) cos(theta)."""
    c = np.clip(np.cos(x[..., 3]) * np.cos(x[..., 4]), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def heading_error(x: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
    """psi - psi_setpoint wrapped to (-pi, pi]."""
    return (x[..., 5] - np.asarray(setpoint)[..., 3] + np.pi) % (2 * np.pi) - np.pi


def speed(x: np.ndarray) -> np.ndarray:
    """|V| [m/s] (the body-frame u, v, w have the same norm as the NED velocity)."""
    return np.sqrt(np.sum(x[..., 6:9] * x[..., 6:9], axis=-1))


def metrics_dict(
    max_err, final_err, max_tilt, final_r, final_heading, peak, saturated_s, final_speed=0.0
) -> dict[str, float]:
    """The metrics of one flight, by name (what fly --json prints)."""
    return {
        "max_position_error_m": float(max_err),
        "final_position_error_m": float(final_err),
        "final_speed_m_s": float(final_speed),
        "max_tilt_deg": float(max_tilt),
        "final_yaw_rate_rad_s": float(final_r),
        "final_heading_error_rad": float(final_heading),
        "peak_rotor_speed_rad_s": float(peak),
        "saturated_s": float(saturated_s),
    }


def metrics_from_accumulators(acc: np.ndarray, last_x: np.ndarray, setpoint, period_s: float) -> dict[str, float]:
    """The metrics of one flight from its reductions (:mod:`hexfail_mj.core.reduce`) and final state."""
    return metrics_dict(
        math.sqrt(acc[0]),
        position_error(last_x, setpoint),
        math.degrees(math.acos(min(1.0, max(-1.0, acc[1])))),
        last_x[11],
        heading_error(last_x, setpoint),
        acc[2],
        acc[3] * period_s,
        speed(last_x),
    )


def flight_metrics(rec: FlightRecord) -> dict[str, float]:
    """The metrics of a flight after the kill (the whole flight if healthy).

    Keys: max_position_error_m, final_position_error_m, max_tilt_deg,
    final_yaw_rate_rad_s, final_heading_error_rad, peak_rotor_speed_rad_s,
    saturated_s. The record's samples are folded one by one with the same
    compiled reduction a campaign applies while it flies.
    """
    after = rec.t_s >= (rec.config.at_s if rec.config.failed else 0.0) - 1e-9
    if not after.any():
        after[-1] = True
    acc = new_accumulators(1)
    x = np.ascontiguousarray(rec.x[after])
    reduce_samples(x, np.ascontiguousarray(rec.omega[after]), rec.saturated[after], rec.setpoint, acc[0])
    return metrics_from_accumulators(acc[0], x[-1], rec.setpoint, 1.0 / rec.config.control_rate_hz)


def verdict_of(m: dict[str, float], end_reason: str) -> str:
    """recovered / yaw_sacrificed / lost from the metrics (see module docstring)."""
    if end_reason != "duration":
        return "lost"
    if m["final_position_error_m"] > HOLD_M or m["max_position_error_m"] > LOST_M:
        return "lost"
    if abs(m["final_yaw_rate_rad_s"]) <= YAW_RATE_HELD and abs(m["final_heading_error_rad"]) <= HEADING_HELD:
        return "recovered"
    return "yaw_sacrificed"


def verdict(rec: FlightRecord, metrics: dict[str, float] | None = None) -> str:
    """recovered / yaw_sacrificed / lost of a flight record."""
    return verdict_of(metrics or flight_metrics(rec), rec.end_reason)
