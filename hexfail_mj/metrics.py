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

from .flight import FlightRecord

__all__ = ["flight_metrics", "verdict", "VERDICTS", "HOLD_M", "LOST_M", "YAW_RATE_HELD", "HEADING_HELD"]

VERDICTS = ("recovered", "yaw_sacrificed", "lost")
HOLD_M = 0.25
LOST_M = 2.0
YAW_RATE_HELD = 0.05
HEADING_HELD = math.radians(3.0)


def _tilt_deg(x: np.ndarray) -> np.ndarray:
    """Angle between body k and the vertical: cos(tilt) = cos(phi) cos(theta)."""
    c = np.clip(np.cos(x[:, 3]) * np.cos(x[:, 4]), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def flight_metrics(rec: FlightRecord) -> dict[str, float]:
    """The metrics of a flight after the kill (the whole flight if healthy).

    Keys: max_position_error_m, final_position_error_m, max_tilt_deg,
    final_yaw_rate_rad_s, final_heading_error_rad, peak_rotor_speed_rad_s,
    saturated_s.
    """
    after = rec.t_s >= (rec.config.at_s if rec.config.failed else 0.0)
    if not after.any():
        after[-1] = True
    x = rec.x[after]
    err = np.linalg.norm(x[:, 0:3] - rec.setpoint[None, 0:3], axis=1)
    period = 1.0 / rec.config.control_rate_hz
    heading = math.remainder(float(x[-1, 5] - rec.setpoint[3]), 2 * math.pi)
    return {
        "max_position_error_m": float(err.max()),
        "final_position_error_m": float(err[-1]),
        "max_tilt_deg": float(_tilt_deg(x).max()),
        "final_yaw_rate_rad_s": float(x[-1, 11]),
        "final_heading_error_rad": heading,
        "peak_rotor_speed_rad_s": float(rec.omega[after].max()),
        "saturated_s": float(rec.saturated[after].sum() * period),
    }


def verdict(rec: FlightRecord, metrics: dict[str, float] | None = None) -> str:
    """recovered / yaw_sacrificed / lost (see module docstring)."""
    m = metrics or flight_metrics(rec)
    if rec.end_reason != "duration":
        return "lost"
    if m["final_position_error_m"] > HOLD_M or m["max_position_error_m"] > LOST_M:
        return "lost"
    if abs(m["final_yaw_rate_rad_s"]) <= YAW_RATE_HELD and abs(m["final_heading_error_rad"]) <= HEADING_HELD:
        return "recovered"
    return "yaw_sacrificed"
