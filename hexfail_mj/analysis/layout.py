"""Rotor layout and the hover mixer W-bar (Eq 12-14, Eq 24).

Rotors are indexed 0..5 inside the code (the paper's motors 1..6). Positions
are in the paper's body frame FRD: i forward, j right, k down (Section 2.1).
A rotor at (x_i, y_i) with thrust T_i along -k produces the moment
r_i x F_i = (-y_i T_i, x_i T_i, 0), so its mixer column is
(b, -y_i b, x_i b, s_i d), where s_i = +1 when its reaction torque points
along +k (the rotor itself spins counter-clockwise seen from above).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .params import HexParams

__all__ = ["RotorLayout", "PNPNPN", "PPNNPN", "LAYOUTS", "MixerError"]


class MixerError(ValueError):
    """A layout cannot produce independent thrust, roll, pitch and yaw."""


@dataclasses.dataclass(frozen=True)
class RotorLayout:
    """Planar rotor arrangement: arm angles and spin signs.

    Attributes
    ----------
    name : str
        Short name, e.g. ``"PNPNPN"``.
    angles_rad : tuple of float
        Arm angle of each rotor in the body FRD frame, measured from i
        (forward) towards j (right). The paper's rotors 1..6 sit at
        -30, -90, -150, 150, 90, 30 degrees (counter-clockwise seen from above,
        Eq 12-13).
    spin : tuple of int
        Yaw sign s_i in {+1, -1} of Eq 14: the reaction torque of rotor i is
        s_i d Omega_i^2 along k. The paper's PNPNPN is (+1, -1, +1, -1, +1, -1).
    """

    name: str
    angles_rad: tuple[float, ...]
    spin: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.angles_rad) != len(self.spin):
            raise MixerError("angles_rad and spin must have the same length")
        if any(s not in (-1, 1) for s in self.spin):
            raise MixerError(f"spin signs must be +1 or -1, got {self.spin}")

    @property
    def n_rotors(self) -> int:
        return len(self.spin)

    def positions(self, arm_m: float) -> np.ndarray:
        """Rotor positions (n, 3) in FRD body coordinates [m] (z = 0)."""
        a = np.asarray(self.angles_rad)
        pos = np.column_stack([arm_m * np.cos(a), arm_m * np.sin(a), np.zeros_like(a)])
        pos[np.abs(pos) < 1e-12 * arm_m] = 0.0  # cos(90 deg) is 6e-17, not 0
        return pos

    def spin_axis_sign(self) -> np.ndarray:
        """Sign of each rotor's angular velocity along k (down).

        A rotor whose reaction torque is +k spins about -k, so this is -s_i.
        Eq 15-16 and Eq 23 use Omega_R = sum_i (-s_i) Omega_i, which for
        PNPNPN is -Omega_1 + Omega_2 - ... + Omega_6 (Eq 15).
        """
        return -np.asarray(self.spin, dtype=float)

    def mixer(self, p: HexParams) -> np.ndarray:
        r"""The 4 x n matrix :math:`\bar W` of Eq 24.

        Maps the squared rotor speeds Omega_i^2 = Omega_{r,i}^4 to
        u_FM = (T_t, M_phi, M_theta, M_psi) (Eq 19-22).
        """
        pos = self.positions(p.l)
        return np.vstack(
            [
                np.full(self.n_rotors, p.b),
                -pos[:, 1] * p.b,
                pos[:, 0] * p.b,
                np.asarray(self.spin, dtype=float) * p.d,
            ]
        )

    def check(self, p: HexParams, rtol: float = 1e-9) -> None:
        """Raise :class:`MixerError` unless the healthy mixer has rank 4."""
        W = self.mixer(p)
        s = np.linalg.svd(W / np.abs(W).max(axis=1, keepdims=True), compute_uv=False)
        if s[-1] <= rtol * s[0]:
            raise MixerError(
                f"layout {self.name}: the healthy mixer has rank < 4 (thrust, roll, pitch and yaw are not independent)"
            )

    def images(self) -> list[tuple[tuple[int, ...], int]]:
        """Symmetries of the hexagon that map this layout onto itself.

        Returns a list of (perm, spin_factor): rotor i goes to rotor perm[i],
        and spins are preserved (+1) or all reversed (-1). A failure set F and
        its image {perm[i] : i in F} then behave identically up to a mirror
        image and/or a global spin reversal. Only meaningful for layouts whose
        arms are evenly spaced, which is checked.
        """
        n = self.n_rotors
        step = 2 * math.pi / n
        a0 = self.angles_rad[0]
        for k, a in enumerate(self.angles_rad):
            expected = a0 - k * step
            if abs(math.remainder(a - expected, 2 * math.pi)) > 1e-9:
                return [(tuple(range(n)), 1)]
        out = []
        for shift in range(n):
            for mirror in (False, True):
                perm = tuple(((-i if mirror else i) + shift) % n for i in range(n))
                ratios = {self.spin[perm[i]] * self.spin[i] for i in range(n)}
                if len(ratios) == 1:
                    out.append((perm, ratios.pop()))
        return out


def _regular(name: str, spin: tuple[int, ...]) -> RotorLayout:
    angles = tuple(math.radians(-30.0 - 60.0 * i) for i in range(6))
    return RotorLayout(name, angles, spin)


#: The paper's layout: alternating spins, rotor 1 reacting along +k (Eq 14).
PNPNPN = _regular("PNPNPN", (1, -1, 1, -1, 1, -1))
#: Du et al.'s alternative: same arms, spins P P N N P N.
PPNNPN = _regular("PPNNPN", (1, 1, -1, -1, 1, -1))

LAYOUTS = {layout.name: layout for layout in (PNPNPN, PPNNPN)}
