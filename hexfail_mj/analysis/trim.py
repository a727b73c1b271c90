r"""Hover re-trim after motor failures (Eq 24-29).

A hover trim is a vector of squared rotor speeds
:math:`t_i = \bar\Omega_i^2 = \bar\Omega_{r,i}^4 \ge 0` with :math:`t_i = 0` for
every failed rotor, such that :math:`\bar W_1 t = m g` (Eq 27) and the moments
vanish: :math:`t \in \mathcal N(\bar W_2)` (Eq 26, 28). When no such trim
exists, or the one that exists leaves thrust/roll/pitch rank-deficient, the
yaw row is released (:math:`\bar W_2'`, Eq 29) and the trim leaves a residual
yaw torque.

There are infinitely many trims in general. The rule used here, which
reproduces every trim the paper picks (Sections 4.2-4.7), is a linear
program:

1. A rotor is *forced off* when every trim gives it zero thrust (motor 4 after
   motor 1 fails, Case 1: the paper's advice to switch off the opposite motor).
   Exactly zero (up to LP round-off, 1e-9 of the total): with an arm bent by
   a degree, motor 4 can carry a few percent in a balanced trim, and that
   uneven balanced trim is kept -- it hovers without spinning, which a
   yaw-released trim would not; the weak yaw direction it leaves is then
   refused by the allocation (Eq 40), not inverted.
2. Among all trims, take the one that maximises the smallest thrust of the
   rotors that are neither failed nor forced off. Ties (a flat optimum) are
   broken by the least-squares trim on that optimal face, which is unique.

Every rotor speed is also bounded by ``omega_max`` (not in the paper): a
set whose only trims need faster rotors has no trim.

Tilted rotors (a canted airframe, :attr:`Airframe.is_planar` false) also make
lateral body forces (F_x, F_y), which the paper's Eq 19 does not have. The
trim first asks for a level hover, the lateral forces balanced as well (six
equations); when no such trim exists (after a failure, typically) the lateral
forces are left free, as in Giribet et al. 2016's tilted-rotor hexacopter: the
vehicle then hovers slightly tilted, the attitude taking the net force to the
vertical, and the position loop holds it there (:meth:`Trim.lateral_force`
says how large that force is). A flat airframe takes the paper's path exactly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np
from scipy.optimize import linprog

from .airframe import PAPER, Airframe
from .kept import kept
from .transformation import authority_rank, authority_scale, linear_transformation

__all__ = ["Trim", "find_trim", "NoHoverTrimError", "failure_mask"]


class NoHoverTrimError(ValueError):
    """No non-negative rotor speeds hover the vehicle, even with yaw released."""


def failure_mask(failed: Iterable[int], n: int) -> np.ndarray:
    """Diagonal of R_a (Section 2.4.2): 1 for a working rotor, 0 for a failed one.

    ``failed`` holds 0-based rotor indices.
    """
    ra = np.ones(n)
    for i in failed:
        if not 0 <= i < n:
            raise ValueError(f"rotor index {i} out of range 0..{n - 1}")
        ra[i] = 0.0
    return ra


@dataclasses.dataclass(frozen=True)
class Trim:
    """A hover trim.

    Attributes
    ----------
    failed : tuple of int
        0-based failed rotors.
    omega_sq : ndarray (n,)
        Squared rotor speeds t_i = Omega_i^2 [rad^2/s^2] (Eq 24's vector).
    yaw : str
        ``"balanced"`` (Eq 28) or ``"released"`` (Eq 29).
    residual_yaw_torque : float
        Yaw torque M_psi the trim leaves [N m], along the body k axis (down).
    forced_off : tuple of int
        Working rotors that every trim of this kind leaves at zero.
    effectiveness : ndarray (n,), optional
        Effectiveness eta_i of each rotor the trim was computed for (partial
        loss, Du et al. 2015); None: 1 for every working rotor.
    """

    failed: tuple[int, ...]
    omega_sq: np.ndarray
    yaw: str
    residual_yaw_torque: float
    forced_off: tuple[int, ...]
    effectiveness: np.ndarray | None = None

    @property
    def ra(self) -> np.ndarray:
        """Diagonal of R_a (Section 2.4.2) with fractional entries: 0 for a rotor the controller cannot
        command (failed or stuck), the effectiveness eta of a partially failed one, 1 otherwise."""
        ra = failure_mask(self.failed, self.omega_sq.shape[0])
        return ra if self.effectiveness is None else ra * self.effectiveness

    @property
    def omega(self) -> np.ndarray:
        """Rotor speeds Omega_i [rad/s]."""
        return np.sqrt(self.omega_sq)

    @property
    def omega_r(self) -> np.ndarray:
        r"""The paper's control variable :math:`\bar\Omega_{r,i} = \Omega_i^{1/2}` (Eq 18)."""
        return self.omega_sq**0.25

    @property
    def active(self) -> np.ndarray:
        """Boolean mask of rotors that spin in this trim."""
        return self.omega_sq > 0.0

    def thrusts(self, p: Airframe) -> np.ndarray:
        """Rotor thrusts b_i Omega_i^2 [N]."""
        return p.b * self.omega_sq

    def lateral_force(self, p: Airframe) -> np.ndarray:
        """The lateral body force (F_x, F_y) the trim leaves [N]: zero for a flat airframe (module docstring)."""
        eta = 1.0 if self.effectiveness is None else self.effectiveness
        return p.lateral() @ (eta * self.omega_sq)

    def tilt(self, p: Airframe) -> tuple[float, float]:
        r"""The hover attitude (phi, theta) [rad] at which the trim's body force balances gravity: with
        :math:`F = (F_x, F_y, -T)`, :math:`\theta = \arcsin(F_x / m g)` and
        :math:`\phi = \arcsin(-F_y / (m g \cos\theta))` (ZYX Euler angles, Section 2.1); (0, 0) when the
        lateral forces are balanced, as for every flat airframe."""
        if p.is_planar:
            return (0.0, 0.0)
        fx, fy = self.lateral_force(p)
        theta = math.asin(max(-1.0, min(1.0, fx / p.weight)))
        return (math.asin(max(-1.0, min(1.0, -fy / (p.weight * math.cos(theta))))), theta)


def _solve(W: np.ndarray, rhs: np.ndarray, zero: np.ndarray, t_max: float = np.inf) -> np.ndarray | None:
    """Max-min LP of the module docstring; None when infeasible.

    ``t_max`` bounds every squared rotor speed (omega_max^2).
    """
    n = W.shape[1]
    hi = None if not np.isfinite(t_max) else float(t_max)
    scale = np.abs(W).max(axis=1, keepdims=True)
    empty = scale[:, 0] == 0.0  # a row no working rotor reaches (a lateral force of vertical rotors)
    if np.any(empty & (rhs != 0.0)):
        return None
    W, rhs, scale = W[~empty], rhs[~empty], scale[~empty]
    Wn, rn = W / scale, rhs / scale[:, 0]
    t_total = rn[0] / max(Wn[0].mean(), 1e-300)  # sum of t, for the zero threshold

    def maxmin(forced: np.ndarray):
        """max s  s.t.  W t = rhs, t >= 0, t_j = 0 (forced), t_j >= s (others)."""
        free = np.flatnonzero(~forced)
        A_eq = np.hstack([Wn, np.zeros((Wn.shape[0], 1))])
        A_ub = np.zeros((free.size, n + 1))
        A_ub[np.arange(free.size), free] = -1.0
        A_ub[:, -1] = 1.0
        c = np.zeros(n + 1)
        c[-1] = -1.0
        bounds = [(0.0, 0.0) if z else (0.0, hi) for z in forced] + [(0.0, None)]
        r = linprog(c, A_ub=A_ub, b_ub=np.zeros(free.size), A_eq=A_eq, b_eq=rn, bounds=bounds, method="highs")
        return r if r.status == 0 else None

    r = maxmin(zero)
    if r is None:
        return None
    forced = zero.copy()
    tiny = 1e-9 * t_total
    if r.x[-1] <= tiny:
        # some working rotor may be (nearly) zero in every trim: its largest thrust
        # decides. A trim already found with t_j > tiny proves rotor j is not forced
        # off, so only the others need their own LP.
        bounds = [(0.0, 0.0) if z else (0.0, hi) for z in zero]
        shown_on = r.x[:n] > tiny
        for j in np.flatnonzero(~zero):
            if shown_on[j]:
                continue
            c = np.zeros(n)
            c[j] = -1.0
            rj = linprog(c, A_eq=Wn, b_eq=rn, bounds=bounds, method="highs")
            if rj.status != 0:
                continue
            if -rj.fun <= tiny:
                forced[j] = True
            else:
                shown_on |= rj.x > tiny
        r = maxmin(forced)
        if r is None:
            return None
    return _min_norm_on_face(Wn, rn, forced, r.x[-1], r.x[:n], hi)


def _min_norm_on_face(W, rhs, forced, s_opt, t0, hi=None):
    """Tie-break: minimum-norm t with W t = rhs, t_j >= s_opt (free j), t_j = 0 (forced).

    The optimal face of the max-min LP may be a segment or polygon; its
    minimum-norm point is unique (strictly convex objective on a convex set).
    """
    from scipy.optimize import minimize

    lb = np.where(~forced, s_opt * (1 - 1e-12), 0.0)
    ub = np.where(~forced, np.inf if hi is None else hi, 0.0)
    res = minimize(
        lambda t: 0.5 * t @ t,
        t0,
        jac=lambda t: t,
        constraints=[{"type": "eq", "fun": lambda t: W @ t - rhs, "jac": lambda t: W}],
        bounds=list(zip(lb, ub, strict=True)),
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 200},
    )
    t = res.x if res.success else t0
    return np.where(forced, 0.0, np.maximum(t, 0.0))


def find_trim(
    failed: Iterable[int],
    p: Airframe = PAPER,
    allow_yaw_release: bool = True,
    effectiveness=None,
    stuck=None,
) -> Trim:
    """Hover trim for a set of failed rotors (Section 2.4.2, Eq 24-29).

    Parameters
    ----------
    failed : iterable of int
        0-based indices of the failed rotors.
    p : Airframe
        The vehicle (Table 1's hexacopter by default).
    allow_yaw_release : bool
        If False, only the yaw-balanced trim (Eq 28) is tried.
    effectiveness : array (n,), optional
        Effectiveness eta_i of each rotor (partial loss): rotor i produces
        eta_i b t_i of thrust and eta_i d t_i of torque, so the mixer's
        column i is scaled by eta_i (W-bar R_a with fractional entries).
    stuck : dict {rotor index: squared speed}, optional
        Rotors stuck at a speed (listed in ``failed`` too: the controller
        cannot command them): their fixed thrust and torque move to the right
        side of Eq 27-28, the other rotors trim around them.

    Returns
    -------
    Trim
        Balanced when a non-negative balanced trim exists whose linearised
        thrust/roll/pitch map W_k1 (Eq 39) keeps rank 3 (judged by
        :func:`hexfail_mj.analysis.transformation.authority_rank`); otherwise the
        yaw-released trim.

    Raises
    ------
    NoHoverTrimError
        Neither trim exists with non-negative rotor speeds (Case 7).

    Notes
    -----
    The trim is a function of its arguments alone, and every flight, campaign set, model and
    classification asks for it again (a model's hover keyframe, a re-planned controller, each of a
    campaign's runs): the last :data:`TRIM_CACHE_SIZE` are kept (:func:`~hexfail_mj.analysis.kept.kept`),
    and a kept trim's arrays are read-only, so that no caller can change another's.
    """
    failed = tuple(sorted(set(int(i) for i in failed)))
    eta = None if effectiveness is None else np.asarray(effectiveness, dtype=float)
    held = None if not stuck else tuple(sorted((int(i), float(t)) for i, t in stuck.items()))
    return _trim(failed, p, bool(allow_yaw_release), eta, held)


#: How many trims :func:`find_trim` keeps (a 12-rotor airframe's 4095 failure sets would fill it once).
TRIM_CACHE_SIZE = 4096


@kept(TRIM_CACHE_SIZE, errors=(NoHoverTrimError,))
def _trim(failed: tuple[int, ...], p: Airframe, allow_yaw_release: bool, effectiveness, stuck) -> Trim:
    """:func:`find_trim` computed (``failed``: sorted 0-based indices; ``stuck``: sorted (rotor, t) pairs)."""
    n = p.n_rotors
    zero = failure_mask(failed, n) == 0.0
    eta = None if effectiveness is None else np.asarray(effectiveness, dtype=float).copy()
    W = p.mixer() if eta is None else p.mixer() * eta
    rhs = np.array([p.weight, 0.0, 0.0, 0.0])
    fixed = np.zeros(n)
    for i, t in stuck or ():  # a stuck rotor's wrench is given, not chosen
        fixed[int(i)] = float(t)
        if eta is not None:
            eta[int(i)] = 1.0
    rhs_weight = float(rhs[0])
    rhs = rhs - p.mixer() @ fixed
    ra = ~zero if eta is None else (~zero) * eta

    t_max = p.omega_max**2
    L = None if p.is_planar else p.lateral() * (1.0 if eta is None else eta)
    lateral_rhs = None if L is None else -(p.lateral() @ fixed)

    def solve(rows: slice):
        """Level hover first: the lateral forces of tilted rotors balanced too; else they are left to the
        attitude, the thrust row asking for sqrt((m g)^2 - |F_lat|^2) (module docstring)."""
        if L is None:
            return _solve(W[rows], rhs[rows], zero, t_max)
        t = _solve(np.vstack([W[rows], L]), np.r_[rhs[rows], lateral_rhs], zero, t_max)
        if t is not None:
            return t
        r = rhs[rows].copy()
        t = _solve(W[rows], r, zero, t_max)
        for _ in range(3):  # |F_lat| << m g: the fixed point converges in a few steps
            if t is None:
                return None
            f_lat = L @ t - lateral_rhs
            r[0] = math.sqrt(max(p.weight**2 - float(f_lat @ f_lat), 0.0)) - (rhs_weight - rhs[0])
            t = _solve(W[rows], r, zero, t_max)
        return t

    balanced = solve(slice(0, 4))
    if balanced is not None:
        trim = _make(failed, balanced + fixed, "balanced", p.mixer(), zero, eta)
        Wk = linear_transformation(trim.omega_r, ra, p)
        if authority_rank(Wk[:3], authority_scale(p)) == 3 or not allow_yaw_release:
            return trim
    elif not allow_yaw_release:
        raise NoHoverTrimError(f"no yaw-balanced hover trim with rotors {_one(failed)} failed{_limit(p)}")
    released = solve(slice(0, 3))
    if released is None:
        raise NoHoverTrimError(f"no hover trim with rotors {_one(failed)} failed, even with yaw released{_limit(p)}")
    return _make(failed, released + fixed, "released", p.mixer(), zero, eta)


def _limit(p: Airframe) -> str:
    return "" if not np.isfinite(p.omega_max) else f" (rotor speeds <= {p.omega_max:g} rad/s)"


def _one(failed: tuple[int, ...]) -> str:
    return ",".join(str(i + 1) for i in failed) or "none"


def _make(failed, t, yaw, W, zero, eta=None) -> Trim:
    t = np.asarray(t, dtype=float)
    t[np.abs(t) < 1e-9 * t.max()] = 0.0
    forced = tuple(int(i) for i in np.flatnonzero((t == 0.0) & ~zero))
    return Trim(
        failed=failed,
        omega_sq=t,
        yaw=yaw,
        residual_yaw_torque=float(W[3] @ (t if eta is None else eta * t)),
        forced_off=forced,
        effectiveness=eta,
    )
