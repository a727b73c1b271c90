"""examples/pd_controller.py batched: the same cascaded PD and pseudo-inverse mixer for every run at once.

    python -m hexfail_mj.campaign --controller examples/pd_batched.py:make_batch --fail 1 --runs 200
    python -m hexfail_mj.fly --controller examples/pd_batched.py:make_batch --fail 1 --no-video

``make_batch(airframe, n_runs)`` is called once for the campaign (a shard of it); ``report`` gives
runs their detector's reports (each run's mixer without its reported motors, as pd_controller's
``make``); ``command`` computes every live run's rotor speeds in one call, a row per run. Any number
of rotors.
"""

import numpy as np

from hexfail_mj.controllers import batched

G = 9.81  # [m/s^2]
POS = (1.0, 1.6)  # position -> acceleration [1/s^2, 1/s]
ALT = (4.0, 3.0)  # altitude [1/s^2, 1/s]
ATT = (40.0, 10.0)  # roll and pitch [1/s^2, 1/s]
YAW = (2.0, 1.5)  # heading [1/s^2, 1/s]
MAX_TILT = 0.35  # [rad]


def mixer(failed, airframe) -> np.ndarray:
    """(n, 4): squared rotor speeds from (T, M_phi, M_theta, M_psi) without the motors of the Report
    ``failed`` (a weakened motor's column scaled by its estimated effectiveness; a stuck one dropped);
    the yaw column dropped where the rest cannot hover with the heading held."""
    n = airframe.n_rotors
    eta = np.ones(n)
    for motor, e, kind in zip(failed, failed.effectiveness, failed.kinds, strict=True):
        eta[motor - 1] = 0.0 if kind == "stuck" else e
    W = np.array(airframe.mixer()) * eta
    mix = np.linalg.pinv(W)
    if (mix @ [airframe.m * G, 0, 0, 0]).min() < 0:
        mix = np.hstack([np.linalg.pinv(W[:3]), np.zeros((n, 1))])
    return mix


class PDBatch:
    """Every run's PD law; ``mix[i]``: run i's mixer for what its detector reported."""

    def __init__(self, airframe, n_runs):
        self.p = airframe
        self.inertia = np.asarray(airframe.inertia, dtype=float)
        self.mix = np.zeros((n_runs, airframe.n_rotors, 4))

    def report(self, runs, failed):
        for i, report in zip(runs, failed, strict=True):
            self.mix[i] = mixer(report, self.p)

    def command(self, X, setpoints, t_s, runs):
        phi, theta, psi = X[:, 3], X[:, 4], X[:, 5]
        cf, sf, ct, st, c, s = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        u, v, w = X[:, 6], X[:, 7], X[:, 8]
        # the body velocity in NED (R of 3-2-1 Euler angles)
        v_n = ct * c * u + (sf * st * c - cf * s) * v + (cf * st * c + sf * s) * w
        v_e = ct * s * u + (sf * st * s + cf * c) * v + (cf * st * s - sf * c) * w
        v_d = -st * u + sf * ct * v + cf * ct * w
        e_n, e_e, e_d = (X[:, a] - setpoints[:, a] for a in range(3))
        a_n = -POS[0] * e_n - POS[1] * v_n
        a_e = -POS[0] * e_e - POS[1] * v_e
        a_d = -ALT[0] * e_d - ALT[1] * v_d
        pitch = np.clip(-(c * a_n + s * a_e) / G, -MAX_TILT, MAX_TILT)
        roll = np.clip((c * a_e - s * a_n) / G, -MAX_TILT, MAX_TILT)
        thrust = self.p.m * (G - a_d) / np.maximum(cf * ct, 0.5)
        yaw_err = (setpoints[:, 3] - psi + np.pi) % (2 * np.pi) - np.pi
        wrench = np.stack([thrust,
                           self.inertia[0] * (ATT[0] * (roll - phi) - ATT[1] * X[:, 9]),
                           self.inertia[1] * (ATT[0] * (pitch - theta) - ATT[1] * X[:, 10]),
                           self.inertia[2] * (YAW[0] * yaw_err - YAW[1] * X[:, 11])], axis=1)  # fmt: skip
        squared = np.einsum("rnk,rk->rn", self.mix[runs], wrench)
        return np.sqrt(np.clip(squared, 0.0, self.p.omega_max**2))


@batched
def make_batch(airframe, n_runs):
    """The campaign's controller: one object for all runs."""
    return PDBatch(airframe, n_runs)
