"""A cascaded PD controller with a pseudo-inverse mixer: the template of docs/controllers.md.

    python -m hexfail_mj.fly --controller examples/pd_controller.py:make --fail 1 --no-video

Position PD -> tilt and thrust, attitude PD -> moments, then the squared rotor speeds from the
pseudo-inverse of the airframe's mixer (Eq 24, any number of rotors) without the motors the
detector reported (a weakened motor's column scaled by its estimated effectiveness); where the
remaining rotors cannot hover with the heading held, the yaw row is dropped and the vehicle spins.
"""

import numpy as np

G = 9.81  # [m/s^2]
POS = (1.0, 1.6)  # position -> acceleration [1/s^2, 1/s]
ALT = (4.0, 3.0)  # altitude [1/s^2, 1/s]
ATT = (40.0, 10.0)  # roll and pitch [1/s^2, 1/s]
YAW = (2.0, 1.5)  # heading [1/s^2, 1/s]
MAX_TILT = 0.35  # [rad]


def make(failed, airframe):
    """A command for what the detector reports in ``failed`` (motor numbers 1..n, a Report)."""
    n, m, inertia = airframe.n_rotors, airframe.m, np.asarray(airframe.inertia, dtype=float)
    eta = np.ones(n)
    for motor, e, kind in zip(failed, failed.effectiveness, failed.kinds, strict=True):
        eta[motor - 1] = 0.0 if kind == "stuck" else e  # a stuck motor cannot be commanded: dropped
    W = np.array(airframe.mixer()) * eta  # (4, n): squared speeds -> (T, M_phi, M_theta, M_psi)
    mix = np.linalg.pinv(W)  # the dropped motors' rows are zero
    if (mix @ [m * G, 0, 0, 0]).min() < 0:  # no hover that holds the heading: let yaw go (the paper's Eq 29)
        mix = np.hstack([np.linalg.pinv(W[:3]), np.zeros((n, 1))])
    omega_max = airframe.omega_max

    def command(x, setpoint, t_s):
        phi, theta, psi = x[3:6]
        c, s = np.cos(psi), np.sin(psi)
        R = np.array([[np.cos(theta) * c, np.sin(phi) * np.sin(theta) * c - np.cos(phi) * s,
                       np.cos(phi) * np.sin(theta) * c + np.sin(phi) * s],
                      [np.cos(theta) * s, np.sin(phi) * np.sin(theta) * s + np.cos(phi) * c,
                       np.cos(phi) * np.sin(theta) * s - np.sin(phi) * c],
                      [-np.sin(theta), np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta)]])  # fmt: skip
        e, v = x[:3] - setpoint[:3], R @ x[6:9]  # position error and velocity, NED
        a_n, a_e = -POS[0] * e[:2] - POS[1] * v[:2]  # desired horizontal acceleration, NED
        a_d = -ALT[0] * e[2] - ALT[1] * v[2]
        pitch = np.clip(-(c * a_n + s * a_e) / G, -MAX_TILT, MAX_TILT)  # nose down to go forward
        roll = np.clip((c * a_e - s * a_n) / G, -MAX_TILT, MAX_TILT)
        thrust = m * (G - a_d) / max(np.cos(phi) * np.cos(theta), 0.5)
        yaw_err = (setpoint[3] - psi + np.pi) % (2 * np.pi) - np.pi
        alpha = np.array([ATT[0] * (roll - phi) - ATT[1] * x[9], ATT[0] * (pitch - theta) - ATT[1] * x[10],
                          YAW[0] * yaw_err - YAW[1] * x[11]])  # fmt: skip
        squared = mix @ np.concatenate([[thrust], inertia * alpha])
        return np.sqrt(np.clip(squared, 0.0, omega_max**2))

    return command
