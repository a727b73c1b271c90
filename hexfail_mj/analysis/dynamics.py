r"""Nonlinear equations of motion of the paper (Eq 1-16, expanded as A1-A12).

State :math:`x = (x, y, z, \phi, \theta, \psi, u, v, w, p, q, r)`: position in
the NED (LVLH) frame, 3-2-1 Euler angles, velocity and angular velocity in the
FRD body frame. Rotor speeds :math:`\Omega_i \ge 0` in rad/s.
"""

from __future__ import annotations

import math

import numpy as np

from .airframe import Airframe

__all__ = ["rotor_wrench", "omega_R", "eom", "rotation_b2i", "euler_from_rotation"]


def rotor_wrench(omega: np.ndarray, p: Airframe) -> np.ndarray:
    """(T_t, M_phi, M_theta, M_psi) of Eq 7 and 12-14 = W-bar Omega^2 [N, N m]."""
    return p.mixer() @ (np.asarray(omega) ** 2)


def omega_R(omega: np.ndarray, p: Airframe) -> float:
    """Overall propeller speed Omega_R = sum_i (-s_i) Omega_i [rad/s] (Eq 15, 23)."""
    return float(p.spin_axis_sign() @ np.asarray(omega))


def _b2i_rows(cf: float, sf: float, ct: float, st: float, cp: float, sp: float) -> tuple:
    """The rows of R_B2I (3-2-1) from the cosines and sines of phi, theta, psi, as Python floats."""
    return (
        (ct * cp, cp * sf * st - cf * sp, sf * sp + cf * cp * st),
        (ct * sp, cf * cp + sf * st * sp, cf * st * sp - sf * cp),
        (-st, ct * sf, ct * cf),
    )


def rotation_b2i(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_B2I of the 3-2-1 sequence (the matrix of Eq A1-A3)."""
    return np.array(_b2i_rows(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi),
                              math.sin(psi)))  # fmt: skip


def euler_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """3-2-1 Euler angles (phi, theta, psi) of R_B2I; psi in (-pi, pi]."""
    return (
        math.atan2(R[2, 1], R[2, 2]),
        -math.asin(max(-1.0, min(1.0, R[2, 0]))),
        math.atan2(R[1, 0], R[0, 0]),
    )


def eom(
    x: np.ndarray,
    u_fm: np.ndarray,
    p: Airframe,
    omega_R_rad_s: float = 0.0,
    omega_R_dot: float = 0.0,
) -> np.ndarray:
    r"""Right-hand side f(x, u) of Eq 17, i.e. Eq A1-A12.

    Parameters
    ----------
    x : ndarray (12,)
        Paper state.
    u_fm : ndarray (4,)
        (T_t, M_phi, M_theta, M_psi) produced by the rotors (Eq 19-22).
    omega_R_rad_s, omega_R_dot : float
        Omega_R and its time derivative, for the gyroscopic torque (Eq 15)
        and the yaw counter torque (Eq 16).
    """
    _, _, _, phi, theta, psi, u, v, w, pr, q, r = np.asarray(x, dtype=float).tolist()
    T, Mphi, Mtheta, Mpsi = np.asarray(u_fm, dtype=float).tolist()
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    V = math.sqrt(u * u + v * v + w * w)
    m, g = p.m, p.g
    drag = (p.K_T + p.K_D * V) / m
    Jr = p.J_r
    M_yaw = Mpsi - Jr * omega_R_dot - p.yaw_damping * r  # Eq 16, and the yaw damping (not in the paper)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _b2i_rows(cf, sf, ct, st, cp, sp)
    out = [
        r00 * u + r01 * v + r02 * w,  # A1-A3: R_B2I (u, v, w)
        r10 * u + r11 * v + r12 * w,
        r20 * u + r21 * v + r22 * w,
        pr + (sf * q + cf * r) * st / ct,  # A4
        cf * q - sf * r,  # A5
        (sf * q + cf * r) / ct,  # A6
        v * r - q * w - g * st - drag * u,  # A7
        pr * w - r * u + g * sf * ct - drag * v,  # A8
        q * u - pr * v + g * cf * ct - T / m - p.K_D * V / m * w,  # A9
    ]
    if not p.is_diagonal:  # Euler's equations with the whole tensor: I w' = M - w x (I w + J_r Omega_R k)
        I = p.inertia_tensor
        w_b = np.array([pr, q, r])
        h = I @ w_b + np.array([0.0, 0.0, Jr * omega_R_rad_s])
        return np.array(out + list(np.linalg.solve(I, np.array([Mphi, Mtheta, M_yaw]) - np.cross(w_b, h))))
    out += [
        (p.Iyy - p.Izz) / p.Ixx * q * r + (Mphi - Jr * q * omega_R_rad_s) / p.Ixx,  # A10
        (p.Izz - p.Ixx) / p.Iyy * pr * r + (Mtheta + Jr * pr * omega_R_rad_s) / p.Iyy,  # A11
        (p.Ixx - p.Iyy) / p.Izz * pr * q + M_yaw / p.Izz,  # A12
    ]
    return np.array(out)
