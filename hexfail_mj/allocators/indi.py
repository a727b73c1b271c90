r"""``--controller indi``: incremental nonlinear dynamic inversion (Smeur, Chu & de Croon, JGCD 39(3), 2016).

A Python controller (:mod:`hexfail_mj.controllers`'s interface, flown span by
span by :func:`hexfail_mj.sim.external.fly_external`): the same plant, motors
and metrics as every flight, the command computed in numpy each control period.

**Inner loop (INDI).** The angular acceleration is measured, not modelled: the
body rates are low-passed by a second-order Butterworth filter (cutoff
:data:`FILTER_HZ`) and differenced, :math:`\dot\omega_f`; the rotors' state is
an actuator model run in the controller (first-order with the airframe's
``motor_tau_s``, in the thrust variable :math:`u_i = \Omega_i^2`), passed
through the same filter, :math:`u_f`, so that both are equally late. With the
wrench effectiveness :math:`G_1` (the mixer of Eq 19-22 over the working
rotors, moments through :math:`I^{-1}`) and :math:`G_2`, the yaw reaction of
a rotor speed increment within one control period (Eq 16's
:math:`-J_r \sum_i (-s_i)\dot\Omega_i`, as Smeur et al. model the spin-up torque),

.. math::

    \Delta u = (G_1 + G_2)^+ \big(\nu - \dot\omega_f + G_2 \Delta u_{k-1},\;
               T_{des} - T(u_f)\big), \qquad u = u_f + \Delta u,

clipped to :math:`[0, \Omega_{max}^2]`, :math:`\Omega = \sqrt u`. The virtual
input is a PD on the attitude, :math:`\nu = K_\eta (\eta_{des} - \eta) - K_\omega \omega`
(:data:`GAINS`).

**Outer loop.** A PD on the position error (NED) gives the desired
acceleration, hence the thrust and the roll and pitch to ask (small-angle
inversion in the heading frame, as the paper's position error is taken).

**Failures (Sun et al., T-RO 37(1), 2021).** At detection the failed rotors'
columns leave :math:`G_1, G_2`; when the paper's analysis releases yaw (the
set's trim is yaw-released, Eq 29) the yaw row leaves the inversion too and
the vehicle is let spin: thrust, roll and pitch are inverted over the working
rotors. The paper's trim is not used: INDI needs none.

Assumptions: body rates and the paper state measured exactly at the control
rate (sensors off), no rotor speed measurement (the actuator model stands in;
Paparazzi's ``INDI_RPM_FEEDBACK`` would read the ESCs).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter

from ..analysis.allocation import NoAllocationError
from ..analysis.dynamics import rotation_b2i
from ..analysis.trim import NoHoverTrimError, find_trim

__all__ = ["FILTER_HZ", "GAINS", "IndiController", "make_indi"]

#: Cutoff of the second-order Butterworth filters on the rates and the actuator model [Hz] (Paparazzi's
#: STABILIZATION_INDI_FILT_CUTOFF is of this order).
FILTER_HZ = 12.0

#: Attitude (K_eta, K_omega) per axis [1/s^2, 1/s]; yaw (K_psi, K_r); position (K_p, K_d) [1/s^2, 1/s].
GAINS = {"att": (120.0, 18.0), "yaw": (6.0, 5.0), "pos": (2.0, 2.8)}


class _Butter2:
    """A second-order Butterworth low pass, direct form II transposed, one state per channel."""

    def __init__(self, fc_hz: float, fs_hz: float, x0: np.ndarray):
        self.b, self.a = butter(2, fc_hz, fs=fs_hz)
        x0 = np.asarray(x0, dtype=float)
        # steady state at x0: y = x0, z1 = (b1 + b2 - a1 - a2) x0 ... solved for the DF2T states
        self.z1 = (self.b[1] + self.b[2] - self.a[1] - self.a[2]) * x0
        self.z2 = (self.b[2] - self.a[2]) * x0
        self.y = x0.copy()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        b, a = self.b, self.a
        y = b[0] * x + self.z1
        self.z1 = b[1] * x - a[1] * y + self.z2
        self.z2 = b[2] * x - a[2] * y
        self.y = y
        return y


class IndiController:
    """One flight's INDI: the filters and the actuator model persist across the controller's failure switch.

    :meth:`make` is the :mod:`hexfail_mj.controllers` factory (``make(failed, airframe)``).
    """

    def __init__(self, control_rate_hz: float = 1000.0):
        self.rate = float(control_rate_hz)
        self.state = None

    def _start(self, p, x):
        n = p.n_rotors
        u0 = np.full(n, p.hover_speed() ** 2)
        self.act = u0.copy()  # the actuator model's Omega^2
        self.f_act = _Butter2(FILTER_HZ, self.rate, u0)
        self.f_rate = _Butter2(FILTER_HZ, self.rate, np.asarray(x[9:12], dtype=float))
        self.rate_prev = self.f_rate.y.copy()
        self.f_spin = _Butter2(FILTER_HZ, self.rate, np.zeros(n))
        self.spin_prev = np.zeros(n)
        self.f_h = _Butter2(FILTER_HZ, self.rate, np.zeros(3))
        self.alpha = 1.0 - math.exp(-1.0 / (self.rate * p.motor_tau_s)) if p.motor_tau_s > 0 else 1.0
        self.state = "flying"

    def make(self, failed, airframe):
        """The command of failure set ``failed`` (motor numbers; () healthy) for ``airframe``."""
        p = airframe
        n = p.n_rotors
        alive = np.ones(n)
        alive[[m - 1 for m in failed]] = 0.0
        yaw = True
        if failed:
            try:
                yaw = find_trim(tuple(m - 1 for m in failed), p).yaw == "balanced"
            except (NoHoverTrimError, NoAllocationError):
                yaw = False
        mixer = p.mixer() * alive  # (T, M_phi, M_theta, M_psi) per Omega^2
        Iinv = np.linalg.inv(p.inertia_tensor)
        G1 = np.vstack([mixer[0] / p.m, Iinv @ mixer[1:4]])  # (specific thrust [m/s^2], angular accelerations)
        spin = p.spin_axis_sign() * alive
        om_bar = np.full(n, p.hover_speed(max(int(alive.sum()), 1)))
        # Eq 16 over one period: Omega moves alpha du / (2 Omega) within it, torque -J_r s^T dOmega / T about k
        rows = [0, 1, 2, 3] if yaw else [0, 1, 2]
        ctrl = self

        def command(x, setpoint, t_s):
            if ctrl.state is None:
                ctrl._start(p, x)
            G2 = np.zeros((4, n))
            if p.motor_tau_s > 0:
                G2[1:4] = Iinv[:, 2:3] * (-p.J_r * spin / (p.motor_tau_s * 2.0 * om_bar))[None, :]
            G = (G1 + G2)[rows]
            # filtered angular acceleration and actuator state
            w_f = ctrl.f_rate(np.asarray(x[9:12], dtype=float))
            w_dot = (w_f - ctrl.rate_prev) * ctrl.rate
            # hybrid INDI: the fast known terms (Euler's -w x I w and Eq 15's gyroscopic torque) taken out of the
            # filtered acceleration and put back unfiltered
            w = np.asarray(x[9:12], dtype=float)
            wR = float(p.spin_axis_sign() @ np.sqrt(np.maximum(ctrl.act, 0.0)))
            h = Iinv @ (-np.cross(w, p.inertia_tensor @ w) + p.J_r * wR * np.array([-w[1], w[0], 0.0]))
            w_dot = w_dot - ctrl.f_h(h) + h
            ctrl.rate_prev = w_f.copy()
            u_f = ctrl.f_act(ctrl.act) * alive
            s_f = ctrl.f_spin(ctrl.spin_prev) * alive
            # outer loop: desired acceleration (NED), then thrust and attitude
            phi, theta, psi = x[3], x[4], x[5]
            kp, kd = GAINS["pos"]
            R = rotation_b2i(phi, theta, psi)
            v_ned = R @ x[6:9]
            a = -kp * (x[0:3] - setpoint[0:3]) - kd * v_ned
            f = np.array([a[0], a[1], a[2] - p.g])  # specific force wanted, NED [m/s^2]
            d_b = R.T @ (f / np.linalg.norm(f))  # its direction in the body frame
            e_r, e_p = d_b[1], -d_b[0]  # reduced attitude error (Sun et al.): thrust axis -z_b onto d_b
            pr, qr, rr = x[9], x[10], x[11]
            de_r, de_p = -pr + rr * e_p, -qr - rr * e_r  # its rate in the spinning body frame
            T_spec = (p.g - a[2]) / max(R[2, 2], 0.3)
            ka, kw = GAINS["att"]
            nu = np.empty(4)
            nu[1] = ka * e_r + kw * de_r + rr * de_p
            nu[2] = ka * e_p + kw * de_p - rr * de_r
            kpsi, kr = GAINS["yaw"]
            nu[3] = kpsi * math.remainder(setpoint[3] - psi, 2 * math.pi) - kr * x[11]
            v = np.empty(4)
            v[0] = T_spec - G1[0] @ u_f
            v[1:4] = nu[1:4] - w_dot + G2[1:4] @ (ctrl.act * alive - u_f + s_f)
            u = _bounded(G, v[rows], u_f, alive, p.omega_max**2 if math.isfinite(p.omega_max) else np.inf)
            ctrl.spin_prev = (u - ctrl.act) * alive
            ctrl.act = ctrl.act + ctrl.alpha * (u - ctrl.act)  # the actuator model, first order
            return np.sqrt(u)

        return command


def _bounded(G, v, u_f, alive, u_max):
    """u = u_f + du with G du = v in least squares over the working rotors, 0 <= u <= u_max: the
    pseudo-inverse, then (an active set, as Paparazzi's WLS allocation bounds du) each rotor that leaves
    the bounds held at its bound and the rest solved again."""
    free = alive > 0
    u = u_f.copy()
    fixed = np.zeros_like(u)
    for _ in range(int(free.sum())):
        cols = np.flatnonzero(free)
        du = np.zeros_like(u)
        du[cols] = np.linalg.pinv(G[:, cols]) @ (v - G @ (fixed - u_f * ~free))
        u = np.where(free, u_f + du, fixed)
        out = free & ((u < 0.0) | (u > u_max))
        if not out.any():
            break
        fixed[out] = np.clip(u[out], 0.0, u_max)
        free &= ~out
    return np.clip(u, 0.0, u_max) * alive


def make_indi(control_rate_hz: float = 1000.0):
    """A fresh INDI factory for one flight (``make(failed, airframe)``)."""
    return IndiController(control_rate_hz).make
