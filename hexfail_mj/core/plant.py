r"""The physics MuJoCo does not model, compiled: rotors, drag, gyroscopic torques.

MuJoCo integrates the rigid body, the rotor thrusts (actuators, ``ctrl`` =
:math:`b \Omega_i^2` [N], reaction torques through the actuator gear) and the
floor. This module adds, per physics step,

* first-order motors, exact over one step:
  :math:`\Omega \leftarrow \Omega_c + (\Omega - \Omega_c) e^{-\Delta t/\tau}`
  (or :math:`\Omega = \Omega_c` at once when :math:`\tau = 0`, the paper), and
  what MuJoCo holds over the step taken as the step's exact mean under that
  response: the thrust :math:`b\,\overline{\Omega^2}`, Eq 15's
  :math:`\overline{\Omega_R}` and Eq 16's :math:`\overline{\dot\Omega_R}`
  (:func:`motors`);
* rotor drag and air resistance (Eq 8-9), in world coordinates:
  :math:`-(K_T + K_D |V|) v + K_T (v \cdot z_b) z_b`;
* the gyroscopic torque (Eq 15) :math:`J_r \Omega_R (-q, p, 0)` and the yaw
  counter torque (Eq 16) :math:`(0, 0, -J_r \dot\Omega_R)`, with
  :math:`\Omega_R = \sum_i (-s_i) \Omega_i` over the rotors' produced speeds;
* the yaw damping -C r about k (not in the paper; C = 0 by default);
* Eq 15 and the damping at the body rates' step mean (extrapolated from the last
  steps' rates), since MuJoCo holds them over the step (:func:`body_wrench`);
* a constant body torque (FRD) standing for unmodelled asymmetry.

The drag acts on the air-relative velocity v - w_air (the wind of
:mod:`hexfail_mj.core.wind`; zero in still air, the paper's case).

The forces and torques go to ``qfrc_applied`` of the free joint: the force
in world coordinates, the torque in the body's FLU axes (the joint's angular
velocity coordinates). With the centre of mass at the body origin this is the
same wrench as ``xfrc_applied`` would apply, without the Jacobian product
MuJoCo computes per step for a body wrench (about 6 % of a step). See
:class:`hexfail_mj.analysis.airframe.Airframe` for the coefficients.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .features import PAPER_FLIGHT, Features
from .jit import kernel
from .sensors import SENSORS_OFF, SensorModel

__all__ = ["Plant", "plant_constants", "motors", "body_wrench", "ground_effect"]


class Plant(NamedTuple):
    """Constants of the plant terms (SI units).

    b : (n,) thrust factors [N s^2/rad^2]; J_r : rotor inertia [kg m^2];
    K_T, K_D : Eq 8-9 coefficients; tau_s : motor time constant [s];
    lag : exp(-dt / tau) (0 when tau = 0); omega_max : rotor speed limit [rad/s];
    spin : (n,) -s_i, the rotors' spin axis signs along k (Eq 15);
    dt : physics step [s]; every : physics steps per control step;
    period : control period [s]; C_yaw : yaw damping [N m s];
    sensors : the sensor model (:mod:`.sensors`; off: the controller reads the true state);
    turbulent : the runs' gusts are stepped (:mod:`.wind`);
    ge_radius : rotor radius of the ground effect [m] (0: off); ge_offset : height of the rotor
    plane above the centre of mass [m]; features : the optional parts the loop is compiled with
    (:mod:`.features`; :func:`~.features.features_for` chooses them).
    """

    b: np.ndarray
    J_r: float
    K_T: float
    K_D: float
    tau_s: float
    lag: float
    omega_max: float
    spin: np.ndarray
    dt: float
    every: int
    period: float
    C_yaw: float = 0.0
    sensors: SensorModel = SENSORS_OFF
    turbulent: bool = False
    ge_radius: float = 0.0
    ge_offset: float = 0.0
    features: Features = PAPER_FLIGHT


def plant_constants(p, dt: float, every: int) -> Plant:
    """Plant constants of airframe ``p`` for a physics step and a control decimation."""
    tau = float(p.motor_tau_s)
    return Plant(
        b=np.array(p.b, dtype=float),
        J_r=float(p.J_r),
        K_T=float(p.K_T),
        K_D=float(p.K_D),
        tau_s=tau,
        lag=math.exp(-dt / tau) if tau > 0 else 0.0,
        omega_max=float(p.omega_max) if math.isfinite(p.omega_max) else 1e300,
        spin=np.asarray(p.spin_axis_sign(), dtype=float).copy(),
        dt=float(dt),
        every=int(every),
        period=float(dt * every),
        C_yaw=float(getattr(p, "yaw_damping", 0.0)),
    )


@kernel
def spin_sum(spin, omega):
    """Omega_R = sum_i (-s_i) Omega_i (Eq 15, 23)."""
    s = 0.0
    for i in range(omega.shape[0]):
        s += spin[i] * omega[i]
    return s


@kernel
def motors(pl, omega_cmd, alive, omega, ge, eff, ctrl, act):
    r"""Advance the produced rotor speeds ``omega`` one physics step toward the command, and set the
    actuators' thrusts ``ctrl[act[i]]`` to the step's mean of :math:`\eta_i b \Omega_i^2`.

    Over the step h the speed is :math:`\Omega(t) = c + e\,e^{-t/\tau}` (c the command capped at
    omega_max, 0 for a dead motor; e = Omega(0) - c), so its means are exact:
    :math:`\overline{\Omega} = c + e\,a_1` and :math:`\overline{\Omega^2} = c^2 + 2 c e\,a_1 + e^2 a_2`
    with :math:`a_1 = \tau (1 - e^{-h/\tau})/h`, :math:`a_2 = \tau (1 - e^{-2h/\tau})/(2h)`. MuJoCo
    holds ``ctrl`` over the step, so each step passes the body the exact impulse of the lagged thrust
    (the speed at the step's end led it by half a step).

    ge : the ground effect's factor on every thrust factor b_i this step; eff (n,) : effectiveness
    eta. Returns (mean dOmega_R/dt, mean Omega_R) of the living rotors over the step: the first is
    (Omega_R(t + h) - Omega_R(t)) / h, so that Eq 16's torque held over the step passes exactly the
    rotors' change of angular momentum to the body; the second is Eq 15's. Only for tau > 0; with
    instantaneous motors the control step sets omega itself.
    """
    a1 = pl.tau_s * (1.0 - pl.lag) / pl.dt
    a2 = pl.tau_s * (1.0 - pl.lag * pl.lag) / (2.0 * pl.dt)
    d, wR = 0.0, 0.0
    for i in range(omega.shape[0]):
        target = min(omega_cmd[i], pl.omega_max) * alive[i]
        e = omega[i] - target
        new = target + e * pl.lag
        d += pl.spin[i] * ((new - omega[i]) * alive[i])
        wR += pl.spin[i] * ((target + e * a1) * alive[i])
        ctrl[act[i]] = pl.b[i] * ge * (target * target + 2.0 * target * e * a1 + e * e * a2) * eff[i]
        omega[i] = new
    return d / pl.dt, wR


@kernel
def ground_effect(pl, height_m):
    r"""Thrust factor in ground effect (Cheeseman and Bennett 1955):
    :math:`T_{IGE}/T_{OGE} = 1 / (1 - (R / 4 z)^2)` for a rotor of radius R at
    height z above the floor (the rotor plane: centre of mass height + ge_offset),
    capped at z = R/2 (4/3) below which the formula does not hold; 1 when off."""
    if pl.ge_radius <= 0.0:
        return 1.0
    z = max(height_m + pl.ge_offset, 0.5 * pl.ge_radius)
    a = pl.ge_radius / (4.0 * z)
    return 1.0 / (1.0 - a * a)


@kernel
def body_wrench(pl, R, qvel, wind, wR, wR_dot, w_prev, dist_frd, xfrc):
    r"""Eq 8-9 forces (world frame) and Eq 15-16 (+ yaw damping, disturbance) torques (body FLU) into
    xfrc (6,), the free joint's ``qfrc_applied``.

    R : MuJoCo body rotation (FLU to z-up world); qvel : free-joint velocity
    (world linear, body angular FLU); wind : air velocity (3,), MuJoCo's
    z-up world [m/s] (the drag acts on qvel[:3] - wind); wR, wR_dot :
    Omega_R = sum_i (-s_i) Omega_i of the produced rotor speeds [rad/s] and its rate [rad/s^2],
    the step's means; w_prev (6,) : the body rates (FLU, qvel[3:6]) one and two physics steps earlier
    [rad/s] (NaN: none yet).

    MuJoCo holds the torque over the step, so the rate-dependent terms, Eq 15's
    :math:`J_r \Omega_R (-q, p, 0)` and the damping :math:`-C r`, take the body rates' step mean, from the
    quadratic through the rates at the last three step starts:
    :math:`\bar\omega \approx (23\,\omega_k - 16\,\omega_{k-1} + 5\,\omega_{k-2}) / 12` (at the second
    step the line through two, :math:`\omega_k + (\omega_k - \omega_{k-1}) / 2`; at the first the rates
    now). The rates at the step's start (a first-order hold) lagged the continuous terms by half a step.
    """
    vx, vy, vz = qvel[0] - wind[0], qvel[1] - wind[1], qvel[2] - wind[2]
    V = math.sqrt(vx * vx + vy * vy + vz * vz)
    kv = -(pl.K_T + pl.K_D * V)
    vz_b = pl.K_T * (vx * R[0, 2] + vy * R[1, 2] + vz * R[2, 2])
    xfrc[0] = kv * vx + vz_b * R[0, 2]
    xfrc[1] = kv * vy + vz_b * R[1, 2]
    xfrc[2] = kv * vz + vz_b * R[2, 2]
    wx, wy, wz = qvel[3], qvel[4], qvel[5]
    if not math.isnan(w_prev[3]):  # the mean over [0, h] of the quadratic through w(-2h), w(-h), w(0)
        c0, c1, c2 = 23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0
        wx, wy, wz = (
            c0 * wx + c1 * w_prev[0] + c2 * w_prev[3],
            c0 * wy + c1 * w_prev[1] + c2 * w_prev[4],
            c0 * wz + c1 * w_prev[2] + c2 * w_prev[5],
        )
    elif not math.isnan(w_prev[0]):  # the step's mean rates: half a step further at the last step's acceleration
        wx, wy, wz = wx + 0.5 * (wx - w_prev[0]), wy + 0.5 * (wy - w_prev[1]), wz + 0.5 * (wz - w_prev[2])
    p_frd, q_frd = wx, -wy
    # FRD torques, then FLU (P = diag(1, -1, -1)): the free joint's rotational coordinates
    xfrc[3] = -pl.J_r * q_frd * wR + dist_frd[0]
    xfrc[4] = -(pl.J_r * p_frd * wR + dist_frd[1])
    xfrc[5] = pl.J_r * wR_dot - dist_frd[2] - pl.C_yaw * wz  # FRD -C r with r = -qvel[5]
