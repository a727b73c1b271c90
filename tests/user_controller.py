"""A controller written as a user would: plain Python, flown by tests/test_controllers.py and
tests/test_user_controller.py.

The paper's law in numpy for each report the flight's detector makes (healthy LQR gain, the
reported set's trim and allocation: total, partial and stuck motors as the compiled paper
controller re-plans them): ``fly --controller tests/user_controller.py:make``. The other
factories are the wrong controllers the error tests fly.
"""

import numpy as np

from hexfail_mj.analysis.controller import make_controller

CALLS = {"make": [], "command": 0, "imu": []}


def make(failed, airframe):
    """Called at the start (the empty report) and at each new report (motor numbers 1..n)."""
    CALLS["make"].append(failed)
    built = {}
    n = airframe.n_rotors
    rotors = tuple(m - 1 for m, k in zip(failed, failed.kinds, strict=True) if k != "partial")
    eta = np.ones(n)
    stuck = {}
    for m, e, k, held in zip(failed, failed.effectiveness, failed.kinds, failed.held_rad_s, strict=True):
        if k == "partial":
            eta[m - 1] = e
        elif k == "stuck":
            stuck[m - 1] = held**2
    partial = "partial" in failed.kinds

    def command(x, setpoint, t_s):
        CALLS["command"] += 1
        if "law" not in built:  # the hover setpoint arrives with the first call
            built["law"] = make_controller(rotors, airframe, setpoint=setpoint, best_effort=bool(failed),
                                           effectiveness=eta if partial else None, stuck=stuck or None)  # fmt: skip
        return built["law"].rotor_speeds(x)

    return command


def with_imu(failed, airframe):
    """The paper law, and the IMU samples it is given kept in CALLS["imu"]."""
    law = make(failed, airframe)

    def command(x, setpoint, t_s, imu):
        CALLS["imu"].append(imu)
        return law(x, setpoint, t_s)

    return command


def broken(failed, airframe):
    """Returns the wrong number of rotor speeds."""
    return lambda x, setpoint, t_s: np.zeros(3)


def not_a_function(failed, airframe):
    return 42


def wrong_signature(failed, airframe):
    def command(x):
        return np.zeros(airframe.n_rotors)

    return command


def raising_make(failed, airframe):
    raise RuntimeError("no gains for this airframe")


def raising(failed, airframe):
    def command(x, setpoint, t_s):
        if t_s >= 0.25:
            return {}["gain"]
        return np.full(airframe.n_rotors, 400.0)

    return command


def nan_after(failed, airframe):
    def command(x, setpoint, t_s):
        omega = np.full(airframe.n_rotors, 400.0)
        if t_s >= 0.1:
            omega[2] = np.nan
        return omega

    return command


def negative(failed, airframe):
    """The paper law with motor 6 commanded -1 rad/s and motor 5 above omega_max: both clipped."""
    law = make(failed, airframe)

    def command(x, setpoint, t_s):
        omega = law(x, setpoint, t_s)
        omega[5] = -1.0
        omega[4] = airframe.omega_max + 1.0
        return omega

    return command
