r"""``--controller indi``'s tables, and its readable numpy reference (the compiled one is held equal to it).

The law is :mod:`hexfail_mj.core.indi`'s (Smeur, Chu & de Croon, JGCD 39(3),
2016; Sun, Wang, Chu & de Visser, IEEE T-RO 37(1), 2021; checked against
Paparazzi's ``sw/airborne/firmwares/rotorcraft/stabilization/stabilization_indi.c``:
second-order Butterworth on the gyro and on the actuator state, the angular
acceleration as the filtered rate's difference times the loop frequency, the
first-order actuator model ``actuator_state += act_dyn (u - actuator_state)``
standing in for ``INDI_RPM_FEEDBACK``, the yaw row of the effectiveness
``g1 + g2``, the thrust increment against the filtered actuator state, and yaw
weighted least in the allocation). What differs from Paparazzi, and why
(measured in docs/findings/realistic-rotors.md):

* the spin-up term. Paparazzi adds :math:`G_2 \Delta u_{k-1}` to the yaw
  virtual control, unfiltered, against a filtered measurement. With Table 1's
  d/b = 3.8 mm, :math:`G_2` (Eq 16's :math:`J_r s_i / (2 \bar\Omega_i \tau)`
  per unit Omega^2 above the actuator state) is 37 times the drag's
  :math:`G_1`, and the mismatch limit-cycles the realistic yaw loop (the
  sampled linear yaw loop's spectral radius 1.03 at a 12 Hz filter; the
  vehicle was lost at 1.03 s). Filtering the spin-up state
  :math:`s = u - u_{act}` like the measurement makes it 0.999 (a 1-s mode:
  the yaw torque handed over from spin-up to drag);
* the attitude loop. The reduced attitude of Sun et al. (the thrust axis onto
  the wanted specific force, its error rate in the spinning body frame and the
  :math:`r \dot e` cross terms) for every configuration, yaw a PD on the
  heading when kept; Euler-angle errors lose a vehicle spinning past ~60 rad/s;
* hybrid INDI: the gyroscopic and Euler terms the model knows are taken out of
  the filtered acceleration and put back unfiltered (at 1,3,5 the rotors'
  momentum alone precesses roll and pitch at 24 rad/s).

Gains (:data:`GAINS`) and the filter cutoff (:data:`FILTER_HZ`, Paparazzi's
STABILIZATION_INDI_FILT_CUTOFF is of this order) are this project's.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.indi import GAIN_NAMES, IndiTables

__all__ = ["FILTER_HZ", "GAINS", "indi_tables", "append_indi_row", "IndiReference"]

#: Cutoff of the second-order Butterworth filters [Hz].
FILTER_HZ = 12.0

#: K_eta [1/s^2], K_omega [1/s] (thrust axis); K_psi, K_r (heading); K_p [1/s^2], K_d [1/s] (position).
GAINS = {"K_eta": 120.0, "K_omega": 18.0, "K_psi": 6.0, "K_r": 5.0, "K_p": 2.0, "K_d": 2.8}


def _row(p, ra, yaw: bool, omega_bar):
    """(G1, G2, Ginv, Ginv_noyaw) of a configuration: rotor effectiveness ``ra`` (n,) (0 a reported rotor),
    yaw kept or given up, trim speeds ``omega_bar`` (n,) [rad/s]."""
    n = p.n_rotors
    ra = np.asarray(ra, dtype=float)
    Iinv = np.linalg.inv(p.inertia_tensor)
    W = p.mixer() * ra
    G1 = np.vstack([W[0] / p.m, Iinv @ W[1:4]])
    G2 = np.zeros((4, n))
    if p.motor_tau_s > 0 and p.J_r > 0:
        wb = np.asarray(omega_bar, dtype=float)
        k = np.where(wb > 0, -p.J_r * p.spin_axis_sign() * (ra > 0) / (2.0 * p.motor_tau_s * np.maximum(wb, 1e-9)), 0.0)
        G2[1:4] = Iinv[:, 2:3] * k[None, :]
    G = G1 + G2
    rows = [0, 1, 2, 3] if yaw else [0, 1, 2]
    inv = np.zeros((n, 4))
    inv[:, rows] = np.linalg.pinv(G[rows])
    noyaw = np.zeros((n, 4))
    noyaw[:, :3] = np.linalg.pinv(G[:3])
    inv[ra == 0], noyaw[ra == 0] = 0.0, 0.0  # exactly: a rotor left out is commanded zero, not 1e-20
    return G1, G2, inv, noyaw


def _of(c):
    """(effectiveness, yaw kept, trim speeds) of a :class:`~hexfail_mj.analysis.controller.Controller`: the
    rotors its trim cannot command and those every trim of its kind leaves at zero (``forced_off``, e.g.
    motor 4 in Case 1: the minimum-norm inversion would ask it a negative thrust) are left out."""
    ra = np.array(c.trim.ra, dtype=float)
    ra[list(c.trim.forced_off)] = 0.0
    return ra, c.trim.yaw == "balanced", c.trim.omega


def _lost(c) -> np.ndarray:
    """1 for each rotor configuration c reports failed (a stuck one too: INDI takes its thrust as gone and
    measures it back)."""
    out = np.zeros(c.trim.omega_sq.shape[0])
    out[list(c.trim.failed)] = 1.0
    return out


def indi_tables(controllers, p, control_rate_hz: float = 1000.0) -> IndiTables:
    """INDI's tables for the configurations ``controllers`` (healthy first): each drops the rotors its
    trim does not command and gives up yaw where the paper's analysis releases it (Eq 29)."""
    from scipy.signal import butter  # here: scipy.signal takes 0.7 s to import, and only INDI needs it

    rows = [_row(p, *_of(c)) for c in controllers]
    b, a = butter(2, FILTER_HZ, fs=control_rate_hz)
    tau = p.motor_tau_s
    return IndiTables(
        G1=np.ascontiguousarray(np.stack([r[0] for r in rows])),
        G2=np.ascontiguousarray(np.stack([r[1] for r in rows])),
        Ginv=np.ascontiguousarray(np.stack([r[2] for r in rows])),
        Ginv_noyaw=np.ascontiguousarray(np.stack([r[3] for r in rows])),
        alive=np.ascontiguousarray(np.stack([(_of(c)[0] > 0).astype(float) for c in controllers])),
        lost=np.ascontiguousarray(np.stack([_lost(c) for c in controllers])),
        inertia=np.ascontiguousarray(p.inertia_tensor, dtype=float),
        inertia_inv=np.ascontiguousarray(np.linalg.inv(p.inertia_tensor)),
        spin=np.asarray(p.spin_axis_sign(), dtype=float).copy(),
        J_r=float(p.J_r),
        alpha=1.0 - math.exp(-1.0 / (control_rate_hz * tau)) if tau > 0 else 1.0,
        rate=float(control_rate_hz),
        u_max=float(p.omega_max) ** 2,
        g=float(p.g),
        bf=np.asarray(b, dtype=float),
        af=np.asarray(a, dtype=float),
        u0=np.full(p.n_rotors, p.hover_speed() ** 2),
        gains=np.array([GAINS[k] for k in GAIN_NAMES]),
    )


def append_indi_row(t: IndiTables, c, p) -> IndiTables:
    """The tables with configuration c (a :class:`~hexfail_mj.analysis.controller.Controller`) as a new last row."""
    G1, G2, inv, noyaw = _row(p, *_of(c))

    def cat(a, r):
        return np.ascontiguousarray(np.concatenate([a, r[None]]))

    return t._replace(G1=cat(t.G1, G1), G2=cat(t.G2, G2), Ginv=cat(t.Ginv, inv), Ginv_noyaw=cat(t.Ginv_noyaw, noyaw),
                      alive=cat(t.alive, (_of(c)[0] > 0).astype(float)), lost=cat(t.lost, _lost(c)))  # fmt: skip


class _Butter2:
    """A second-order filter (b, a), direct form II transposed, started at rest at x0."""

    def __init__(self, b, a, x0):
        self.b, self.a = b, a
        x0 = np.asarray(x0, dtype=float)
        self.z1 = (b[1] + b[2] - a[1] - a[2]) * x0
        self.z2 = (b[2] - a[2]) * x0

    def __call__(self, x):
        b, a = self.b, self.a
        y = b[0] * x + self.z1
        self.z1 = b[1] * x - a[1] * y + self.z2
        self.z2 = b[2] * x - a[2] * y
        return y


class IndiReference:
    """The numpy reference of one flight's INDI over tables ``t`` (configuration ``c`` set by the caller):
    ``step(x, setpoint, c)`` returns the rotor speed commands [rad/s]."""

    def __init__(self, t: IndiTables):
        self.t, self.started = t, False

    def _start(self, x):
        t = self.t
        n = t.u0.shape[0]
        self.f_rate = _Butter2(t.bf, t.af, x[9:12])
        self.rate_prev = np.array(x[9:12], dtype=float)
        self.f_h = _Butter2(t.bf, t.af, np.zeros(3))
        self.act = t.u0.copy()
        self.f_act = _Butter2(t.bf, t.af, t.u0)
        self.spin = np.zeros(n)
        self.f_spin = _Butter2(t.bf, t.af, np.zeros(n))
        self.started = True

    def step(self, x, setpoint, c: int) -> np.ndarray:
        t = self.t
        x = np.asarray(x, dtype=float)
        if not self.started:
            self._start(x)
        ka, kw, kpsi, kr, kp, kd = t.gains
        w = x[9:12]
        wR = t.spin @ np.sqrt(np.maximum(self.act, 0.0))
        h = t.inertia_inv @ (-np.cross(w, t.inertia @ w) + t.J_r * wR * np.array([-w[1], w[0], 0.0]))
        w_f = self.f_rate(w)
        w_dot = (w_f - self.rate_prev) * t.rate - self.f_h(h) + h
        self.rate_prev = w_f
        alive, off = t.alive[c], 1.0 - t.alive[c]
        u_full = self.f_act(self.act)
        u_f = u_full * alive
        s_f = self.f_spin(self.spin) * alive
        k = t.G2[c] @ ((self.act - u_full + s_f) * alive) - t.G1[0] @ ((self.act - u_full) * off)
        k[0] = t.G1[c, 0] @ u_f + t.G1[0, 0] @ (self.act * off)
        cf, sf, ct, st = math.cos(x[3]), math.sin(x[3]), math.cos(x[4]), math.sin(x[4])
        cp, sp = math.cos(x[5]), math.sin(x[5])
        R = np.array([[ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
                      [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
                      [-st, sf * ct, cf * ct]])  # fmt: skip
        a = -kp * (x[0:3] - setpoint[0:3]) - kd * (R @ x[6:9])
        f = np.array([a[0], a[1], a[2] - t.g])
        d_b = R.T @ f / np.linalg.norm(f)
        e_r, e_p = d_b[1], -d_b[0]
        p, q, r = w
        de_r, de_p = -p + r * e_p, -q - r * e_r
        dpsi = (setpoint[3] - x[5] + math.pi) % (2 * math.pi) - math.pi
        v = np.array([
            (t.g - a[2]) / max(R[2, 2], 0.3) - k[0],
            ka * e_r + kw * de_r + r * de_p - w_dot[0] + k[1],
            ka * e_p + kw * de_p - r * de_r - w_dot[1] + k[2],
            kpsi * dpsi - kr * r - w_dot[2] + k[3],
        ])  # fmt: skip
        u = u_f + t.Ginv[c] @ v
        if np.any((u < 0) | (u > t.u_max)):
            u = u_f + t.Ginv_noyaw[c] @ v
        u = np.clip(u, 0.0, t.u_max) * alive
        self.spin = (u - self.act) * alive
        self.act = np.where(t.lost[c] > 0, 0.0, self.act + t.alpha * (u - self.act))
        return np.sqrt(u)
