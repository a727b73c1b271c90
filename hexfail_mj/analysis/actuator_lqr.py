r"""An actuator-aware design of the paper's LQR: the gain designed on the hover model with the rotors' dynamics.

The paper designs :math:`K` (Section 5.1) on Appendix A's model, whose inputs
are the thrust and moments themselves (Eq A17-A21): the rotors produce what
they are commanded at once, and Eq 16's yaw counter torque
:math:`-J_r \dot\Omega_R` is left out. Real rotors are first-order motors,
:math:`\dot\Omega_i = (\Omega_{c,i} - \Omega_i)/\tau`, whose acceleration
reacts on the body about k; with Table 1's small drag factor d that reaction
is 37 times the drag torque of the same yaw command, and through the paper's
yaw-rate gain it is a pole the 1 kHz controller cannot hold
(:func:`~hexfail_mj.analysis.rotor_dynamics.counter_torque_pole_rad_s`).

**The model.** The healthy hover model of Appendix A (A of Eq A15-A16, with
Eq 15's gyroscopic coupling at the trim's :math:`\bar\Omega_R`, zero for the
balanced healthy trims), augmented with the n produced rotor speeds
:math:`\Delta\Omega` (deviations from the healthy trim :math:`\bar\Omega`,
Eq 27) as states:

.. math::

    \Delta\dot x = A \Delta x + B_{FM} W_\Omega \Delta\Omega
        - B_{FM} e_\psi J_r s^T \Delta\dot\Omega, \qquad
    \Delta\dot\Omega = (D \Delta u_c - \Delta\Omega)/\tau,

with :math:`W_\Omega = 2 \bar W \mathrm{diag}(\bar\Omega)` the thrust and
moments per rad/s (Eq 19-22 linearised; :math:`W_\Omega D = W_k R_a M = I`,
Eq 31), :math:`s` the vector of the paper's :math:`-s_i` (Eq 15-16:
:math:`\Omega_R = \sum_i (-s_i) \Omega_i = s^T \Omega`), and :math:`D = 2\,\mathrm{diag}(\bar\Omega_r)
R_a M` the rotor speed command per unit commanded wrench (the paper's
:math:`\Omega_r = \bar\Omega_r + R_a M \Delta u_c` of Figure 4, linearised in
:math:`\Omega = \Omega_r^2`). The input stays the paper's
:math:`\Delta u_c` (thrust and moments). The cost is Section 5.1's Q on
:math:`\Delta x` and its R split between the wrench the rotors *produce*,
:math:`\Delta u = W_\Omega \Delta\Omega`, and the command:

.. math::

    J = \int \Delta x^T Q \Delta x + (1 - \epsilon)\, \Delta u^T R \Delta u
        + \epsilon\, \Delta u_c^T R \Delta u_c \; dt .

In Appendix A's model the two are one (:math:`\Delta u = \Delta u_c`), so
the cost is the paper's for any :math:`\epsilon`; with lagged rotors R keeps
its meaning, the price of the thrust and moments acting on the body, and the
command is free to lead the motors (overdrive them through their lag) at the
small price :math:`\epsilon` (``command_weight``, 0.1 by default;
:math:`\epsilon = 1` prices the command alone, the literal form, whose
attitude loop is barely faster than the paper's: docs/findings/realistic-rotors.md).
It is integrated over each control period of a zero-order hold (the
sampled-data LQR: Van Loan's exponential gives the discrete
:math:`A_d, B_d, Q_d, N_d, R_d` of the continuous cost), and the discrete
Riccati equation is solved at the control rate
(:func:`scipy.linalg.solve_discrete_are`).

**The law.** The gain splits as :math:`K = [K_x\; K_\Omega]`:

.. math::

    \Delta u_c = -K_x \Delta x - K_\Omega (\Omega - \bar\Omega^{(c)}), \qquad
    \Omega_r = \bar\Omega_r^{(c)} + R_a M^{(c)} \Delta u_c,

the paper's structure with one term added: :math:`K_\Omega` (4 x n) acts on
the rotor speeds the ESCs measure, taken about the trim
:math:`\bar\Omega^{(c)}` of the configuration in use (zero at every trim, so
the re-trim of Eq 24-29 stays an equilibrium of the law); the re-trim and
the allocation :math:`R_a M` at detection are the paper's, and the same
:math:`K_x, K_\Omega` fly after every failure (designed once, healthy).
Assumption and cost: the controller reads each rotor's produced speed every
control period (ESC telemetry, e.g. DShot's eRPM; exact here); that is n
more measurements and 4 n more multiply-adds per step, nothing else. As
:math:`\tau, J_r \to 0` and the rate grows the rotor states become
instantaneous and :math:`K_x` tends to the paper's K (:func:`design_actuator_lqr`,
``tests/test_actuator_lqr.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from .airframe import PAPER, Airframe
from .controller import make_controller
from .kept import kept
from .linear_model import input_matrix, state_matrix
from .lqr import PAPER_Q, PAPER_R, NotStabilizableError

__all__ = ["LQR_DESIGNS", "ActuatorLQR", "augmented_model", "design_actuator_lqr", "lqr_gains", "sampled_cost"]

#: The gain designs ``--lqr`` takes: the paper's (Section 5.1) and the actuator-aware one of this module.
LQR_DESIGNS = ("paper", "actuator")


@dataclasses.dataclass(frozen=True)
class ActuatorLQR:
    """The actuator-aware gain and what it was designed on.

    Attributes
    ----------
    K_x : ndarray (4, 12)
        Gain on the paper's state error Delta x (Section 3.1) [N, N m per state unit].
    K_omega : ndarray (4, n)
        Gain on the rotor speed deviations Omega - Omega_bar [N, N m per rad/s]; zeros without a motor lag.
    omega_bar : ndarray (n,)
        The healthy trim's rotor speeds [rad/s] (Eq 27) the model is linearised about.
    A, B : ndarray
        The continuous augmented model (12 + n states; 12 without a motor lag), input Delta u_c (4).
    Ad, Bd : ndarray or None
        Its zero-order-hold discretisation at the control rate (None for a continuous design).
    poles : ndarray
        Closed-loop eigenvalues: of Ad - Bd K (discrete, inside the unit circle) or of A - B K (continuous).
    control_rate_hz : float or None
        The rate the design is discretised at (None: continuous).
    D : ndarray (n, 4)
        Rotor speed command per unit commanded wrench at the healthy trim, 2 diag(Omega_r) R_a M
        [rad/s per N, N m] (Figure 4 linearised).
    """

    K_x: np.ndarray
    K_omega: np.ndarray
    omega_bar: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray | None
    Bd: np.ndarray | None
    poles: np.ndarray
    control_rate_hz: float | None
    D: np.ndarray | None = None

    @property
    def K(self) -> np.ndarray:
        """The whole gain [K_x K_omega] (4 x (12 + n))."""
        return np.hstack([self.K_x, self.K_omega])

    @property
    def K_instant(self) -> np.ndarray:
        r"""The gain on Delta x the law amounts to with instantaneous rotors (4 x 12): with
        :math:`\Delta\Omega = D \Delta u_c` the law :math:`\Delta u_c = -K_x \Delta x - K_\Omega \Delta\Omega`
        is :math:`\Delta u_c = -(I + K_\Omega D)^{-1} K_x \Delta x`. As tau, J_r -> 0 it tends to the
        paper's K (with ``command_weight`` = 1, K_x itself does)."""
        if self.D is None:
            return self.K_x
        return np.linalg.solve(np.eye(4) + self.K_omega @ self.D, self.K_x)


def augmented_model(p: Airframe = PAPER, gyroscopic: bool = True, counter_torque: bool = True):
    r"""The healthy hover model with first-order rotors, (A, B, omega_bar) (module docstring).

    ``p.motor_tau_s`` > 0: states (Delta x, Delta Omega) (12 + n), input Delta u_c (4);
    ``p.motor_tau_s`` = 0: Appendix A's (A, B_FM) (Eq A15-A21), the rotors instantaneous. ``gyroscopic``,
    ``counter_torque`` switch Eq 15's coupling at the trim and Eq 16's :math:`-J_r \dot\Omega_R` off.

    Raises
    ------
    ValueError
        A rotor inertia with instantaneous motors (Eq 16's torque is then an impulse: no such model).
    """
    n = p.n_rotors
    ctrl = make_controller((), p, K=np.zeros((4, 12)))  # the healthy trim and allocation (K does not enter)
    omega_bar = ctrl.trim.omega
    omega_R = float(p.spin_axis_sign() @ omega_bar) if gyroscopic else 0.0
    A = state_matrix(p, omega_R=omega_R)
    B_fm = input_matrix(p)
    tau = float(p.motor_tau_s)
    if tau == 0.0:
        if p.J_r > 0 and counter_torque:
            raise ValueError("a rotor inertia needs a motor lag (motor_tau_s > 0) for its Eq 16 torque to be a model")
        return A, B_fm, omega_bar
    W_omega = 2.0 * p.mixer() * omega_bar  # (4, n): d(T, M)/d Omega at the trim, Eq 19-22
    D = _command_map(p)  # (n, 4): d Omega_c / d Delta u_c (Figure 4)
    react = B_fm[:, 3:4] * (p.J_r / tau if counter_torque else 0.0)  # -J_r s^T dOmega/dt in the yaw moment
    spin = p.spin_axis_sign()[None, :]
    Az = np.zeros((12 + n, 12 + n))
    Az[:12, :12] = A
    Az[:12, 12:] = B_fm @ W_omega + react @ spin  # -J_r s^T (-Omega/tau)
    Az[12:, 12:] = -np.eye(n) / tau
    Bz = np.zeros((12 + n, 4))
    Bz[:12] = -react @ (spin @ D)  # -J_r s^T (D u / tau)
    Bz[12:] = D / tau
    return Az, Bz, omega_bar


def sampled_cost(A, B, Q, R, period_s: float):
    r"""Zero-order-hold discretisation of :math:`\dot z = A z + B u` and of the cost
    :math:`\int (z^T Q z + u^T R u) dt` over one period (Van Loan 1978): (Ad, Bd, Qd, Rd, Nd), the
    discrete cost :math:`z^T Q_d z + 2 z^T N_d u + u^T R_d u` per period."""
    n, m = B.shape
    Abar = np.zeros((n + m, n + m))
    Abar[:n, :n], Abar[:n, n:] = A, B
    Qbar = np.zeros((n + m, n + m))
    Qbar[:n, :n], Qbar[n:, n:] = Q, R
    k = n + m
    C = np.zeros((2 * k, 2 * k))
    C[:k, :k], C[:k, k:], C[k:, k:] = -Abar.T, Qbar, Abar
    E = expm(C * period_s)
    Phi = E[k:, k:]
    Qd = Phi.T @ E[:k, k:]
    Qd = 0.5 * (Qd + Qd.T)
    return Phi[:n, :n], Phi[:n, n:], Qd[:n, :n], Qd[n:, n:], Qd[:n, n:]


@kept(64, errors=(NotStabilizableError,))  # every flight with --lqr actuator designs again (kept.py)
def design_actuator_lqr(
    p: Airframe = PAPER,
    control_rate_hz: float | None = 1000.0,
    Q: np.ndarray = PAPER_Q,
    R: np.ndarray = PAPER_R,
    q_omega: float = 0.0,
    gyroscopic: bool = True,
    counter_torque: bool = True,
    command_weight: float = 0.1,
) -> ActuatorLQR:
    r"""The actuator-aware LQR of airframe ``p`` (module docstring), designed once on the healthy hover.

    Parameters
    ----------
    p : Airframe
        Its ``motor_tau_s`` and ``J_r`` are the rotors' dynamics the design includes (Eq 15-16).
    control_rate_hz : float or None
        The sampled-data design's rate [Hz] (the flight's control rate); None: the continuous LQR of the
        augmented model (:func:`scipy.linalg.solve_continuous_are`).
    Q, R : ndarray
        Section 5.1's weights on Delta x (12 x 12) and Delta u_c (4 x 4).
    q_omega : float
        Weight on each rotor speed deviation [(rad/s)^-2]; 0 (default): only Section 5.1's cost.
    gyroscopic, counter_torque : bool
        Switch Eq 15 and Eq 16 off in the design model (to see which matters).
    command_weight : float
        epsilon in (0, 1]: the share of R on the command Delta u_c, the rest on the produced wrench
        (module docstring); without a motor lag the whole of R is on Delta u_c (they are one).

    Raises
    ------
    NotStabilizableError
        The design's closed loop is not stable (should not happen for a hovering airframe at a rate that
        samples its dynamics), or a period so long that its discretisation overflows.
    ValueError
        A rate that is not positive, or a rotor inertia without motor lag.
    """
    if control_rate_hz is not None and not (math.isfinite(control_rate_hz) and control_rate_hz > 0):
        raise ValueError(f"control_rate_hz must be a finite number > 0, got {control_rate_hz!r}")
    if not 0.0 < command_weight <= 1.0:
        raise ValueError(f"command_weight must be in (0, 1], got {command_weight!r}")
    A, B, omega_bar = augmented_model(p, gyroscopic, counter_torque)
    n = p.n_rotors
    nz = A.shape[0]
    Qz = np.zeros((nz, nz))
    Qz[:12, :12] = Q
    Qz[12:, 12:] = q_omega * np.eye(nz - 12)
    if nz > 12:  # (1 - eps) R on the produced wrench W_Omega Delta Omega, eps R on the command
        W_omega = 2.0 * p.mixer() * omega_bar
        Qz[12:, 12:] += (1.0 - command_weight) * W_omega.T @ R @ W_omega
        R = command_weight * R
    if control_rate_hz is None:
        P = solve_continuous_are(A, B, Qz, R)
        K = np.linalg.solve(R, B.T @ P)
        poles = np.linalg.eigvals(A - B @ K)
        stable = bool(np.all(poles.real < 0))
        Ad = Bd = None
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            Ad, Bd, Qd, Rd, Nd = sampled_cost(A, B, Qz, R, 1.0 / control_rate_hz)
        if not all(np.isfinite(M).all() for M in (Ad, Bd, Qd, Rd, Nd)):
            raise NotStabilizableError(
                f"no sampled design at {control_rate_hz:g} Hz: the hover model's growth over one control period "
                "exceeds a float's range"
            )
        P = solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
        K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
        poles = np.linalg.eigvals(Ad - Bd @ K)
        stable = bool(np.all(np.abs(poles) < 1.0))
    if not stable:
        raise NotStabilizableError("the actuator-aware Riccati solution does not stabilise its model")
    K_omega = K[:, 12:] if nz > 12 else np.zeros((4, n))
    return ActuatorLQR(
        K_x=np.ascontiguousarray(K[:, :12]),
        K_omega=np.ascontiguousarray(K_omega),
        omega_bar=omega_bar,
        A=A,
        B=B,
        Ad=Ad,
        Bd=Bd,
        poles=poles,
        control_rate_hz=control_rate_hz,
        D=_command_map(p) if nz > 12 else None,
    )


def _command_map(p: Airframe) -> np.ndarray:
    """D = 2 diag(Omega_r) R_a M of the healthy trim (n x 4): rotor speed command per unit Delta u_c."""
    ctrl = make_controller((), p, K=np.zeros((4, 12)))
    return 2.0 * ctrl.omega_r_bar[:, None] * ctrl.RaM


def lqr_gains(p: Airframe, lqr: str = "paper", control_rate_hz: float = 1000.0):
    """The gains a flight of airframe ``p`` flies with design ``lqr`` (:data:`LQR_DESIGNS`): (K, K_omega).

    ``"paper"``: Section 5.1's K (4 x 12) and None (no rotor speed feedback); ``"actuator"``:
    :func:`design_actuator_lqr` at the control rate, (K_x, K_omega), K_omega None without a motor lag.

    Raises
    ------
    ValueError
        An unknown design name.
    """
    if lqr == "paper":
        from .lqr import design_lqr

        return design_lqr(p=p).K, None
    if lqr != "actuator":
        raise ValueError(f"lqr {lqr!r}: choose one of {', '.join(LQR_DESIGNS)}")
    d = design_actuator_lqr(p, control_rate_hz)
    return d.K_x, (d.K_omega if p.motor_tau_s > 0 else None)
