r"""The one boundary between the paper's frames and MuJoCo's.

Paper (Section 2.1): body FRD (i forward, j right, k down), world LVLH/NED
(I north, J east, K down). MuJoCo: body FLU (x forward, y left, z up),
world z-up with x north, y west. Both pairs are related by the same proper
rotation P = diag(1, -1, -1) (180 degrees about the forward axis), so

* positions and world vectors: r_paper = P r_mj;
* body vectors (velocity, angular velocity, forces, torques): v_paper = P v_mj;
* attitude: R_B2I = P R_mj P, from which the 3-2-1 Euler angles follow.

Because det P = +1, angular vectors transform like ordinary vectors.
MuJoCo's free joint stores the world-frame linear velocity and the
body-frame angular velocity; the paper's u, v, w are body-frame.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.dynamics import rotation_b2i

__all__ = ["P", "paper_state", "paper_states", "mujoco_state", "quat_to_paper_rotation", "paper_rotation_to_quat"]

#: Rotation taking MuJoCo (FLU / z-up) coordinates to the paper's (FRD / NED).
P = np.diag([1.0, -1.0, -1.0])


def quat_to_paper_rotation(quat_wxyz: np.ndarray) -> np.ndarray:
    """R_B2I of the paper from MuJoCo's body quaternion (w, x, y, z)."""
    w, x, y, z = quat_wxyz
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return P @ R @ P


def paper_rotation_to_quat(R_b2i: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a paper R_B2I (inverse of the above)."""
    R = P @ R_b2i @ P
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)


def paper_states(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Paper states (N, 12) from free-joint qpos (N, 7) and qvel (N, 6), vectorised."""
    qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
    w, qx, qy, qz = qpos[:, 3], qpos[:, 4], qpos[:, 5], qpos[:, 6]
    # MuJoCo rotation R_mj (body FLU -> world z-up)
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - w * qz)
    r02 = 2 * (qx * qz + w * qy)
    r10 = 2 * (qx * qy + w * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - w * qx)
    r20 = 2 * (qx * qz - w * qy)
    r21 = 2 * (qy * qz + w * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    # paper R = P R_mj P: entry (i, j) times s_i s_j with s = (+, -, -)
    phi = np.arctan2(r21, r22)
    theta = -np.arcsin(np.clip(-r20, -1.0, 1.0))
    psi = np.arctan2(-r10, r00)
    vx, vy, vz = qvel[:, 0], qvel[:, 1], qvel[:, 2]
    bu = r00 * vx + r10 * vy + r20 * vz  # R_mj^T v_world, then P
    bv = -(r01 * vx + r11 * vy + r21 * vz)
    bw = -(r02 * vx + r12 * vy + r22 * vz)
    return np.column_stack(
        [qpos[:, 0], -qpos[:, 1], -qpos[:, 2], phi, theta, psi, bu, bv, bw, qvel[:, 3], -qvel[:, 4], -qvel[:, 5]]
    )


def paper_state(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Paper state x (12,) from a free joint's qpos (7) and qvel (6).

    The compiled core has the same arithmetic for one state
    (:func:`hexfail_mj.core.state.paper_state`); tests keep the two equal.
    """
    return paper_states(np.asarray(qpos)[None, :7], np.asarray(qvel)[None, :6])[0]


def mujoco_state(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """qpos (7), qvel (6) of a free joint for the paper state x."""
    x = np.asarray(x, dtype=float)
    R = rotation_b2i(x[3], x[4], x[5])
    quat = paper_rotation_to_quat(R)
    R_mj = P @ R @ P
    v_world_mj = R_mj @ (P @ x[6:9])
    qpos = np.concatenate([P @ x[0:3], quat])
    qvel = np.concatenate([v_world_mj, P @ x[9:12]])
    return qpos, qvel
