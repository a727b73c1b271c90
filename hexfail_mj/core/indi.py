r"""INDI (``--controller indi``) compiled: incremental nonlinear dynamic inversion of the attitude.

Smeur, Chu & de Croon, JGCD 39(3), 2016, as Paparazzi's ``stabilization_indi``
implements it, with the fault-tolerant reduced attitude of Sun, Wang, Chu &
de Visser, IEEE T-RO 37(1), 2021. Per control step, in the thrust variable
:math:`u_i = \Omega_i^2`:

1. the body rates (the gyro's under ``--noise``) through a second-order
   Butterworth low pass, differenced: :math:`\dot\omega_f`; the fast terms the
   model knows (Euler's :math:`-\omega \times I\omega` and Eq 15's gyroscopic
   torque :math:`J_r \Omega_R (-q, p, 0)`, through :math:`I^{-1}`) are taken
   out of it filtered and put back unfiltered (hybrid INDI): at a spin of
   100 rad/s the filter's lag on them would otherwise unbalance the inversion;
2. the actuator model (first order, the airframe's ``motor_tau_s``: no rotor
   speed is measured) and its spin-up state :math:`s = u - u_{act}`, both
   through the same filter: :math:`u_f, s_f`;
3. the outer loop: a PD on the position error gives the specific force
   wanted, its direction :math:`d_b` in the body frame gives the reduced
   attitude error :math:`e = (d_{b,y}, -d_{b,x})` (the thrust axis
   :math:`-z_b` onto :math:`d_b`) and its rate in the spinning frame
   :math:`\dot e = (-p + r e_2, -q - r e_1)`; the virtual control
   :math:`\nu_{1,2} = K_\eta e + K_\omega \dot e \pm r \dot e_{2,1}` makes
   :math:`\ddot e = -K_\eta e - K_\omega \dot e` whatever the spin rate r
   (Sun et al.: give up yaw, control the thrust axis); yaw, when kept, a PD on
   the heading;
4. the increment

   .. math::

       \Delta u = (G_1 + G_2)^+ \big(\nu - \dot\omega_f + G_2 (u_{act} - u_f + s_f),\;
                  T_{des} - G_{1,T} u_f\big), \qquad u = u_f + \Delta u,

   with :math:`G_1` the effectiveness of the working rotors (Eq 19-22 through
   :math:`I^{-1}`; thrust per unit mass) and :math:`G_2` Eq 16's spin-up
   reaction :math:`J_r s_i / (2 \bar\Omega_i \tau)` per unit of command above
   the actuator state, in yaw. Paparazzi adds :math:`G_2 \Delta u_{k-1}`
   unfiltered; with Table 1's d/b = 3.8 mm the spin-up term is 37 times the
   drag's and that mismatch with the filtered measurement limit-cycles the
   yaw loop (docs/findings/realistic-rotors.md): here the spin-up state is
   filtered like the measurement it is subtracted from. When :math:`u` leaves
   :math:`[0, \Omega_{max}^2]` the yaw row is dropped (yaw gives way first, as
   Paparazzi's WLS weights it) and the rest clipped.

At detection (the oracle's or the residual detector's: a new row of the
tables) the reported rotors leave :math:`G_1, G_2`, their actuator model drops
to zero and their filtered share of the measured acceleration is expected to
go (through the healthy :math:`G_1`); the rotors the paper's trim leaves off
(Case 1's motor 4) are left out of the inversion too, and where the paper's
analysis releases yaw (Eq 29) the yaw row goes (Sun et al.).

A run's filters and actuator model live in its row of ``Runs.ctl``
(:data:`state_size` words, sized by the airframe's n).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .jit import kernel
from .state import wrap_angle

__all__ = ["IndiTables", "empty_indi", "state_size", "indi_command_at", "GAIN_NAMES"]

#: The gains' order in IndiTables.gains.
GAIN_NAMES = ("K_eta", "K_omega", "K_psi", "K_r", "K_p", "K_d")

_HEAD = 16  # started, rate filter (2 x 3), filtered rate before (3), known-term filter (2 x 3)


def state_size(n: int) -> int:
    """Words of a run's INDI state for n rotors: the filters of the rates and of the known terms, and per
    rotor the actuator model, its filter (2), the spin-up state, its filter (2) and the filtered u_f."""
    return _HEAD + 7 * n


class IndiTables(NamedTuple):
    """INDI for C configurations of n rotors (built by :mod:`hexfail_mj.allocators.indi`).

    Attributes
    ----------
    G1 : (C, 4, n)
        specific thrust [m/s^2] and angular accelerations [rad/s^2] per unit Omega^2 of each working rotor.
    G2 : (C, 4, n)
        the yaw spin-up reaction per unit Omega^2 of command above the actuator state (rows 1-3).
    Ginv, Ginv_noyaw : (C, n, 4)
        pseudo-inverses of (G1 + G2) over (thrust, roll, pitch, yaw), and without yaw (its column zero);
        a configuration that gives up yaw has its yaw column zero in both.
    alive : (C, n)
        the rotors each configuration commands (0 for a reported one, and for one its trim leaves off).
    lost : (C, n)
        1 for a reported rotor: its thrust is gone at once (the actuator model drops to zero), and the
        inversion expects its filtered share of the measured acceleration, through the healthy
        effectiveness G1[0], to go with it.
    inertia, inertia_inv : (3, 3)
        I and its inverse [kg m^2].
    spin : (n,)
        -s_i (Eq 15's Omega_R = spin . Omega).
    J_r, alpha, rate, u_max, g : float
        rotor inertia [kg m^2]; the actuator model's step 1 - exp(-T/tau); control rate [Hz];
        omega_max^2; gravity [m/s^2].
    bf, af : (3,)
        the Butterworth filter's numerator and denominator.
    u0 : (n,)
        the healthy hover's Omega^2, where the filters start.
    gains : (6,)
        :data:`GAIN_NAMES`.
    """

    G1: np.ndarray
    G2: np.ndarray
    Ginv: np.ndarray
    Ginv_noyaw: np.ndarray
    alive: np.ndarray
    lost: np.ndarray
    inertia: np.ndarray
    inertia_inv: np.ndarray
    spin: np.ndarray
    J_r: float
    alpha: float
    rate: float
    u_max: float
    g: float
    bf: np.ndarray
    af: np.ndarray
    u0: np.ndarray
    gains: np.ndarray


def empty_indi(n: int) -> IndiTables:
    """The stand-in of a controller that is not INDI (one zero configuration)."""
    z = np.zeros((1, 4, n))
    zi = np.zeros((1, n, 4))
    return IndiTables(z, z.copy(), zi, zi.copy(), np.zeros((1, n)), np.zeros((1, n)), np.eye(3), np.eye(3),
                      np.zeros(n), 0.0, 1.0, 1000.0, 0.0, 9.81, np.zeros(3), np.zeros(3), np.zeros(n),
                      np.zeros(6))  # fmt: skip


@kernel(inline=True)
def _butter(bf, af, st, j, x):
    """One step of the Butterworth filter whose two states are st[j], st[j + 1] (direct form II
    transposed); returns its output."""
    y = bf[0] * x + st[j]
    st[j] = bf[1] * x - af[1] * y + st[j + 1]
    st[j + 1] = bf[2] * x - af[2] * y
    return y


@kernel(inline=True)
def _butter_start(bf, af, st, j, x0):
    """The filter's states at rest at x0 (output x0)."""
    st[j] = (bf[1] + bf[2] - af[1] - af[2]) * x0
    st[j + 1] = (bf[2] - af[2]) * x0


@kernel(inline=True)
def _accel(t, st, a, w, h):
    """Axis a's filtered angular acceleration with the known term h taken out filtered and put back
    (hybrid INDI); w the axis's body rate."""
    wf = _butter(t.bf, t.af, st, 1 + 2 * a, w)
    d = (wf - st[7 + a]) * t.rate - _butter(t.bf, t.af, st, 10 + 2 * a, h) + h
    st[7 + a] = wf
    return d


@kernel(inline=True)
def _allocate(Gi, c, v0, v1, v2, v3, st, UF, wr, u_max):
    """wr = u_f + Gi[c] v, the commanded Omega^2; True when one leaves [0, u_max]."""
    out = False
    for i in range(wr.shape[0]):
        u = st[UF + i] + Gi[c, i, 0] * v0 + Gi[c, i, 1] * v1 + Gi[c, i, 2] * v2 + Gi[c, i, 3] * v3
        wr[i] = u
        if u < 0.0 or u > u_max:
            out = True
    return out


@kernel(inline=True)
def indi_command_at(tab, c, x, sp, cos_psi, sin_psi, wr, om, st):
    """INDI's Omega_r of configuration c about the setpoint sp (4,) into wr, its state in st
    (:func:`state_size` words); True when a command was clipped (after the yaw row was dropped).
    om (the produced speeds) is not read: INDI runs its own actuator model."""
    t = tab.indi
    n = wr.shape[0]
    bf, af = t.bf, t.af
    A, F, S, FS, UF = _HEAD, _HEAD + n, _HEAD + 3 * n, _HEAD + 4 * n, _HEAD + 6 * n
    if st[0] == 0.0:  # the first step: filters at rest at the hover
        st[0] = 1.0
        for a in range(3):
            _butter_start(bf, af, st, 1 + 2 * a, x[9 + a])
            st[7 + a] = x[9 + a]
            _butter_start(bf, af, st, 10 + 2 * a, 0.0)
        for i in range(n):
            st[A + i] = t.u0[i]
            _butter_start(bf, af, st, F + 2 * i, t.u0[i])
            st[S + i] = 0.0
            _butter_start(bf, af, st, FS + 2 * i, 0.0)
    p, q, r = x[9], x[10], x[11]
    # 1. the known fast terms h = I^-1 (-w x I w + J_r Omega_R (-q, p, 0)), Omega_R of the actuator model
    I, Ii = t.inertia, t.inertia_inv
    wR = 0.0
    for i in range(n):
        ua = st[A + i]
        wR += t.spin[i] * math.sqrt(ua if ua > 0.0 else 0.0)
    Iw0 = I[0, 0] * p + I[0, 1] * q + I[0, 2] * r
    Iw1 = I[1, 0] * p + I[1, 1] * q + I[1, 2] * r
    Iw2 = I[2, 0] * p + I[2, 1] * q + I[2, 2] * r
    m0 = -(q * Iw2 - r * Iw1) - t.J_r * wR * q
    m1 = -(r * Iw0 - p * Iw2) + t.J_r * wR * p
    m2 = -(p * Iw1 - q * Iw0)
    wd0 = _accel(t, st, 0, p, Ii[0, 0] * m0 + Ii[0, 1] * m1 + Ii[0, 2] * m2)
    wd1 = _accel(t, st, 1, q, Ii[1, 0] * m0 + Ii[1, 1] * m1 + Ii[1, 2] * m2)
    wd2 = _accel(t, st, 2, r, Ii[2, 0] * m0 + Ii[2, 1] * m1 + Ii[2, 2] * m2)
    # 2. the actuator model and its spin-up state, filtered
    G1, G2, alive, H = t.G1[c], t.G2[c], t.alive[c], t.G1[0]
    thrust_f = k1 = k2 = k3 = 0.0
    for i in range(n):
        uf = _butter(bf, af, st, F + 2 * i, st[A + i])
        sf = _butter(bf, af, st, FS + 2 * i, st[S + i]) * alive[i]
        if alive[i] > 0.0:
            st[UF + i] = uf
            k = st[A + i] - uf + sf
            thrust_f += G1[0, i] * uf
            k1 += G2[1, i] * k
            k2 += G2[2, i] * k
            k3 += G2[3, i] * k
        else:  # not commanded: its change since the filtered state, through the healthy effectiveness
            st[UF + i] = 0.0
            d = st[A + i] - uf
            thrust_f += H[0, i] * st[A + i]
            k1 -= H[1, i] * d
            k2 -= H[2, i] * d
            k3 -= H[3, i] * d
    # 3. the outer loop: position PD, reduced attitude in the spinning body frame, heading
    ka, kw, kpsi, kr, kp, kd = t.gains[0], t.gains[1], t.gains[2], t.gains[3], t.gains[4], t.gains[5]
    cf, sf_, ct, st_ = math.cos(x[3]), math.sin(x[3]), math.cos(x[4]), math.sin(x[4])
    cp, sp_ = cos_psi, sin_psi
    R00, R01, R02 = ct * cp, sf_ * st_ * cp - cf * sp_, cf * st_ * cp + sf_ * sp_
    R10, R11, R12 = ct * sp_, sf_ * st_ * sp_ + cf * cp, cf * st_ * sp_ - sf_ * cp
    R20, R21, R22 = -st_, sf_ * ct, cf * ct
    u, v, w = x[6], x[7], x[8]
    a0 = -kp * (x[0] - sp[0]) - kd * (R00 * u + R01 * v + R02 * w)
    a1 = -kp * (x[1] - sp[1]) - kd * (R10 * u + R11 * v + R12 * w)
    a2 = -kp * (x[2] - sp[2]) - kd * (R20 * u + R21 * v + R22 * w)
    f0, f1, f2 = a0, a1, a2 - t.g
    nf = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    db0 = (R00 * f0 + R10 * f1 + R20 * f2) / nf
    db1 = (R01 * f0 + R11 * f1 + R21 * f2) / nf
    e_r, e_p = db1, -db0
    de_r, de_p = -p + r * e_p, -q - r * e_r
    T_spec = (t.g - a2) / (R22 if R22 > 0.3 else 0.3)
    v0 = T_spec - thrust_f
    v1 = ka * e_r + kw * de_r + r * de_p - wd0 + k1
    v2 = ka * e_p + kw * de_p - r * de_r - wd1 + k2
    v3 = kpsi * wrap_angle(sp[3] - x[5]) - kr * r - wd2 + k3
    # 4. the increment; yaw gives way when a rotor leaves its bounds
    saturated = False
    if _allocate(t.Ginv, c, v0, v1, v2, v3, st, UF, wr, t.u_max):
        saturated = _allocate(t.Ginv_noyaw, c, v0, v1, v2, v3, st, UF, wr, t.u_max)
    for i in range(n):
        u = wr[i]
        u = (0.0 if u < 0.0 else (t.u_max if u > t.u_max else u)) * alive[i]
        st[S + i] = (u - st[A + i]) * alive[i]
        st[A + i] = 0.0 if t.lost[c, i] > 0.0 else st[A + i] + t.alpha * (u - st[A + i])
        wr[i] = math.sqrt(math.sqrt(u))
    return saturated
