r"""MuJoCo's free-joint state to the paper's state, compiled.

The arithmetic of :func:`hexfail_mj.sim.frames.paper_states` (the vectorised
numpy reference, which tests hold equal to this) for one run: MuJoCo's body
frame is FLU in a z-up world, the paper's FRD in NED, related by
:math:`P = \mathrm{diag}(1, -1, -1)`; the paper's :math:`R_{B2I} = P R_{mj} P`.
"""

from __future__ import annotations

import math

from .jit import kernel

__all__ = ["rotation", "paper_state", "wrap_angle"]


@kernel
def rotation(qpos, R):
    """MuJoCo's body rotation R_mj (3, 3), body FLU to world, from qpos[3:7] = (w, x, y, z)."""
    w, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    R[0, 0] = 1.0 - 2.0 * (yy + zz)
    R[0, 1] = 2.0 * (qx * qy - w * qz)
    R[0, 2] = 2.0 * (qx * qz + w * qy)
    R[1, 0] = 2.0 * (qx * qy + w * qz)
    R[1, 1] = 1.0 - 2.0 * (xx + zz)
    R[1, 2] = 2.0 * (qy * qz - w * qx)
    R[2, 0] = 2.0 * (qx * qz - w * qy)
    R[2, 1] = 2.0 * (qy * qz + w * qx)
    R[2, 2] = 1.0 - 2.0 * (xx + yy)


@kernel
def paper_state(qpos, qvel, R, x):
    r"""Fill x (12,) with the paper state (x, y, z, phi, theta, psi, u, v, w, p, q, r).

    Position NED = P r_mj; 3-2-1 Euler angles of P R_mj P; body velocity
    :math:`P R_{mj}^T v_{world}`; body rates P omega_mj (MuJoCo's free joint
    stores the world linear and the body angular velocity).
    """
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    x[0] = qpos[0]
    x[1] = -qpos[1]
    x[2] = -qpos[2]
    x[3] = math.atan2(R[2, 1], R[2, 2])
    r20 = R[2, 0]
    x[4] = math.asin(r20) if -1.0 < r20 < 1.0 else (0.5 * math.pi if r20 > 0.0 else -0.5 * math.pi)
    x[5] = math.atan2(-R[1, 0], R[0, 0])
    x[6] = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
    x[7] = -(R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz)
    x[8] = -(R[0, 2] * vx + R[1, 2] * vy + R[2, 2] * vz)
    x[9] = qvel[3]
    x[10] = -qvel[4]
    x[11] = -qvel[5]


@kernel
def wrap_angle(a):
    """a wrapped to [-pi, pi) (as (a + pi) mod 2 pi - pi), without a division when it is already there."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi
