r"""Simulations of the paper's equations (Section 5): linear and nonlinear.

* :func:`simulate_linear`: :math:`\Delta\dot x = A\Delta x + B W_k R_a M \Delta u_c`,
  :math:`\Delta u_c = -K\Delta x` (Eq 35), exactly as Sections 5.2-5.6.
* :func:`simulate_nonlinear`: the EOM A1-A12 with the nominal controls added
  and rotor speeds clipped at zero (Section 5.7, Figure 25), flown by the
  compiled controller that the MuJoCo flights fly (:mod:`hexfail_mj.core.paper_controller`,
  configured from a :class:`~hexfail_mj.analysis.controller.Controller`),
  evaluated continuously (``control_rate_hz=None``) or held over control
  periods (zero-order hold, as a flight computer and the MuJoCo flight do).

The yaw counter torque -J_r dOmega_R/dt (Eq 16): with a continuous controller
dOmega_R/dt follows from the chain rule through the control law (solved
exactly for its own dependence on r); with a held controller the rotor speeds
step at each update and the torque is -J_r (jump of Omega_R) / period, spread
over the following period (the same angular-momentum exchange).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import DOP853, solve_ivp
from scipy.linalg import expm

from ..core.paper_controller import paper_tables, rotor_command
from .airframe import Airframe
from .controller import Controller
from .dynamics import eom as _eom
from .linear_model import input_matrix, state_matrix
from .profiles import PAPER_X0 as _PAPER_X0

__all__ = ["PAPER_X0", "EOMRecord", "simulate_linear", "simulate_nonlinear", "simulate_lagged"]

#: Initial offset of Section 5.1: position (0, 0, 0.1) m, attitude
#: (0.05, -0.05, 0.1) rad, velocity (0.01, -0.01, 0.1) m/s, rates 0.
PAPER_X0 = np.array(_PAPER_X0)  # Section 5.1, as an array (analysis.params.PAPER_X0)


@dataclasses.dataclass(frozen=True)
class EOMRecord:
    """Time series of a paper-equation simulation.

    t_s (N,), x (N, 12) (Delta x for the linear model), du_c (N, 4) commanded
    Delta u_FM, du (N, 4) realised Delta u_FM, omega (N, n) rotor speeds [rad/s].
    """

    t_s: np.ndarray
    x: np.ndarray
    du_c: np.ndarray
    du: np.ndarray
    omega: np.ndarray
    kind: str


def simulate_linear(
    ctrl: Controller, p: Airframe, x0=PAPER_X0, t_end_s: float = 10.0, n_points: int = 1001
) -> EOMRecord:
    """Linear closed loop of Eq 35 from Delta x(0) = x0 (Sections 5.2-5.6)."""
    A = state_matrix(p)
    Bc = input_matrix(p) @ ctrl.allocation.realised
    Acl = A - Bc @ ctrl.K
    t = np.linspace(0.0, t_end_s, n_points)
    step = expm(Acl * (t[1] - t[0]))
    x = np.empty((n_points, 12))
    x[0] = x0
    for k in range(1, n_points):
        x[k] = step @ x[k - 1]
    du_c = -x @ ctrl.K.T
    du = du_c @ ctrl.allocation.realised.T
    omega = (ctrl.omega_r_bar + x @ ctrl.G.T) ** 2  # Omega_r = trim + R_a M du_c (Figure 4)
    return EOMRecord(t, x, du_c, du, omega, "linear")


#: DOP853's tableau (scipy's: Hairer's coefficients), stages 0-11, and its two error estimators over the 13 rows.
_A, _B, _C, _E3, _E5 = DOP853.A, DOP853.B, DOP853.C, DOP853.E3, DOP853.E5


def _held_period(fun, t0: float, t1: float, y: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """The state at ``t1`` of ``dy/dt = fun(t, y)`` from ``y`` at ``t0``, as ``solve_ivp(fun, (t0, t1), y,
    method="DOP853", rtol=rtol, atol=atol, first_step=t1 - t0)`` ends, bit for bit.

    That call's first step spans the whole period; where its error estimate accepts it (every held period
    here: the commands are constant over it and the dynamics smooth), it is the result. This takes that step
    with scipy's own arithmetic (its tableau, stages and error norm, :class:`scipy.integrate.DOP853`) without
    the call's set-up per period (a solver, checks of the tolerances, the result's arrays: four fifths of a
    held simulation's time, a held 2-s flight 3.6 s before and 0.7 s now); where the error rejects the step,
    it calls ``solve_ivp``, which shortens it.
    """
    rtol = max(rtol, 100 * np.finfo(float).eps)  # as solve_ivp's tolerance check
    h = min(t0 + (t1 - t0), t1) - t0  # the step of the solver's first attempt, clipped to its end
    K = np.empty((len(_B) + 1, len(y)))
    K[0] = fun(t0, y)
    for s in range(1, len(_B)):
        K[s] = fun(t0 + _C[s] * h, y + np.dot(K[:s].T, _A[s, :s]) * h)
    y_new = y + h * np.dot(K[:-1].T, _B)
    K[-1] = fun(t0 + h, y_new)
    scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
    e5, e3 = np.linalg.norm(np.dot(K.T, _E5) / scale) ** 2, np.linalg.norm(np.dot(K.T, _E3) / scale) ** 2
    if e5 == 0 and e3 == 0 or abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * len(scale)) < 1:
        return y_new
    sol = solve_ivp(fun, (t0, t1), y, rtol=rtol, atol=atol, method="DOP853", first_step=t1 - t0)
    if not sol.success:
        raise RuntimeError(f"EOM integration failed: {sol.message}")
    return sol.y[:, -1]


def _omega_and_wrench(tab, x, p, alive, eta=None, stuck=None):
    """Rotor speeds of the compiled controller (the MuJoCo flights' own) and their wrench (Eq 19-22);
    rotors of effectiveness eta produce eta of their thrust and torque, stuck ones their fixed speed."""
    omega = rotor_command(tab, 0, x) * alive
    for j, w in (stuck or {}).items():
        omega[j] = w
    return omega, p.mixer() @ (omega * omega * (1.0 if eta is None else eta))


def simulate_nonlinear(
    ctrl: Controller,
    p: Airframe,
    x0=PAPER_X0,
    t_end_s: float = 10.0,
    control_rate_hz: float | None = None,
    n_points: int = 1001,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    gyroscopic: bool = True,
    counter_torque: bool = True,
    effectiveness=None,
    stuck_omega=None,
) -> EOMRecord:
    """Nonlinear EOM A1-A12 under the controller from x(0) = x_bar + x0.

    The hover point is the controller's setpoint; rotors failed in the trim
    produce nothing. With ``control_rate_hz`` the controller is sampled and
    held; then ``t_end_s * control_rate_hz`` should be an integer.

    With ``p.motor_tau_s > 0`` the rotors are first-order motors (see
    :func:`simulate_lagged`, which this calls). ``gyroscopic`` and
    ``counter_torque`` switch the J_r terms of Eq 15 and Eq 16 off one at a
    time, for finding which one matters (docs/method.md, "Spin and wobble").

    ``effectiveness`` (n,): the plant's rotors produce that fraction of their
    thrust and torque (0: dead, whatever the controller believes; e.g. the
    healthy controller flying dead motors); ``stuck_omega`` {rotor: speed
    [rad/s]}: rotors that keep that speed whatever is commanded.
    """
    if p.motor_tau_s > 0:
        if effectiveness is not None or stuck_omega:
            raise ValueError("the lagged EOM (motor_tau_s > 0) models total losses only: no effectiveness or stuck")
        return simulate_lagged(
            ctrl, p, x0, t_end_s, control_rate_hz, n_points, rtol, atol, gyroscopic, counter_torque
        )
    gy, ct = float(gyroscopic), float(counter_torque)

    def eom(x, u, p, a, a_dot):  # A1-A12 with the Eq 15 / Eq 16 terms switched (x 1.0: the same numbers)
        return _eom(x, u, p, a * gy, a_dot * ct)

    alive = np.ones(p.n_rotors) - np.isin(np.arange(p.n_rotors), ctrl.trim.failed)
    eta = None if effectiveness is None else np.asarray(effectiveness, dtype=float)
    if eta is not None:
        alive = (eta > 0).astype(float)
    if stuck_omega:
        alive[list(stuck_omega)] = 1.0
    plant = (eta, stuck_omega)
    tab = paper_tables([ctrl])
    x_start = np.asarray(x0, dtype=float).copy()
    x_start[0:3] += ctrl.setpoint[0:3]
    x_start[5] += ctrl.setpoint[3]
    spin = p.spin_axis_sign()
    t_eval = np.linspace(0.0, t_end_s, n_points)

    if control_rate_hz is None:

        def rhs(_t, x):
            omega, wrench = _omega_and_wrench(tab, x, p, alive, *plant)
            wR = float(spin @ omega)
            f0 = eom(x, wrench, p, wR, 0.0)
            if p.J_r == 0.0:
                return f0
            # dOmega_R/dt = c . xdot, xdot = f0 - e_r J_r dOmega_R/dt / Izz (exact in r).
            h = 1e-7
            wR_plus = float(spin @ _omega_and_wrench(tab, x + h * f0, p, alive, *plant)[0])
            wR_minus = float(spin @ _omega_and_wrench(tab, x - h * f0, p, alive, *plant)[0])
            c_f0 = (wR_plus - wR_minus) / (2 * h)
            e_r = np.zeros(12)
            e_r[11] = h
            c_r = (
                float(spin @ _omega_and_wrench(tab, x + e_r, p, alive, *plant)[0])
                - float(spin @ _omega_and_wrench(tab, x - e_r, p, alive, *plant)[0])
            ) / (2 * h)
            wR_dot = c_f0 / (1.0 + c_r * p.J_r / p.Izz)
            return eom(x, wrench, p, wR, wR_dot)

        sol = solve_ivp(rhs, (0.0, t_end_s), x_start, t_eval=t_eval, rtol=rtol, atol=atol, method="DOP853")
        if not sol.success:
            raise RuntimeError(f"EOM integration failed: {sol.message}")
        t, X = sol.t, sol.y.T
    else:
        period = 1.0 / control_rate_hz
        n_steps = int(round(t_end_s * control_rate_hz))
        X_list, t_list = [x_start], [0.0]
        x = x_start
        wR_prev = float(spin @ _omega_and_wrench(tab, x, p, alive, *plant)[0])
        for k in range(n_steps):
            omega, wrench = _omega_and_wrench(tab, x, p, alive, *plant)
            wR = float(spin @ omega)
            wR_dot = (wR - wR_prev) / period if k > 0 else 0.0
            wR_prev = wR
            x = _held_period(
                lambda _t, y, u=wrench, a=wR, a_dot=wR_dot: eom(y, u, p, a, a_dot),
                k * period,
                (k + 1) * period,
                x,
                rtol,
                atol,
            )
            X_list.append(x)
            t_list.append((k + 1) * period)
        t, X = np.array(t_list), np.array(X_list)
    du_c = np.array([ctrl.commanded_wrench(xk) for xk in X])
    omega = np.array([_omega_and_wrench(tab, xk, p, alive, *plant)[0] for xk in X])
    wrench = (omega**2 * (1.0 if eta is None else eta)) @ p.mixer().T
    du = wrench - p.mixer() @ ctrl.trim.omega_sq
    return EOMRecord(t, X, du_c, du, omega, "nonlinear")


def simulate_lagged(
    ctrl: Controller,
    p: Airframe,
    x0=PAPER_X0,
    t_end_s: float = 10.0,
    control_rate_hz: float | None = None,
    n_points: int = 1001,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    gyroscopic: bool = True,
    counter_torque: bool = True,
    omega0=None,
) -> EOMRecord:
    r"""The EOM A1-A12 with first-order motors, :math:`\dot\Omega_i = (\Omega_{c,i} - \Omega_i)/\tau`.

    The rotor speeds join the state; thrust and moments (Eq 19-22) come from
    the produced speeds, the gyroscopic torque (Eq 15) from their
    :math:`\Omega_R` and the yaw counter torque (Eq 16) from
    :math:`\dot\Omega_R = \sum_i (-s_i)\dot\Omega_i`, exact (no algebraic loop
    through the controller, unlike instantaneous rotors). The commands are the
    compiled controller's (:func:`~hexfail_mj.core.paper_controller.rotor_command`,
    clipped to [0, omega_max]), continuous (``control_rate_hz=None``) or held
    over control periods. The rotors start at ``omega0`` [rad/s], by default
    the healthy hover speed of Eq 27 on every working rotor: the failure
    happens at t = 0 to a vehicle in hover, the same start as a MuJoCo flight
    with ``at_s=0``. ``gyroscopic`` / ``counter_torque`` switch Eq 15 / Eq 16 off.
    ``omega`` of the record holds the produced speeds. A continuous simulation stops where the vehicle
    turns upside down (as a MuJoCo flight ends with ``attitude_lost``): then ``t_s`` ends before ``t_end_s``.
    """
    tau = p.motor_tau_s
    if not tau > 0:
        raise ValueError(f"simulate_lagged needs p.motor_tau_s > 0, got {tau!r}")
    n = p.n_rotors
    alive = np.ones(n) - np.isin(np.arange(n), ctrl.trim.failed)
    tab = paper_tables([ctrl])
    mixer = p.mixer()
    spin = p.spin_axis_sign()
    gy, ct = float(gyroscopic), float(counter_torque)
    y0 = np.empty(12 + n)
    y0[:12] = np.asarray(x0, dtype=float)
    y0[0:3] += ctrl.setpoint[0:3]
    y0[5] += ctrl.setpoint[3]
    y0[12:] = (np.full(n, p.hover_speed(n)) if omega0 is None else np.asarray(omega0, dtype=float)) * alive

    def rhs(_t, y, cmd=None):
        x, om = y[:12], y[12:]
        om_dot = ((rotor_command(tab, 0, x) * alive if cmd is None else cmd) - om) / tau
        out = np.empty_like(y)
        out[:12] = _eom(x, mixer @ (om * om), p, gy * float(spin @ om), ct * float(spin @ om_dot))
        out[12:] = om_dot
        return out

    if control_rate_hz is None:

        def upside_down(_t, y):  # body k below the horizon (cos phi cos theta < 0): the flight is lost, stop
            return math.cos(y[3]) * math.cos(y[4])

        upside_down.terminal = True
        t_eval = np.linspace(0.0, t_end_s, n_points)
        sol = solve_ivp(
            rhs, (0.0, t_end_s), y0, t_eval=t_eval, rtol=rtol, atol=atol, method="DOP853", events=upside_down
        )
        if not sol.success:
            raise RuntimeError(f"EOM integration failed: {sol.message}")
        t, Y = sol.t, sol.y.T
    else:
        period = 1.0 / control_rate_hz
        n_steps = int(round(t_end_s * control_rate_hz))
        Y_list, y = [y0], y0
        for k in range(n_steps):
            cmd = rotor_command(tab, 0, y[:12]) * alive
            y = _held_period(lambda t, y_, c=cmd: rhs(t, y_, c), k * period, (k + 1) * period, y, rtol, atol)
            Y_list.append(y)
        t, Y = np.arange(n_steps + 1) * period, np.array(Y_list)
    X, omega = Y[:, :12], Y[:, 12:]
    du_c = np.array([ctrl.commanded_wrench(xk) for xk in X])
    du = (omega**2) @ mixer.T - mixer @ ctrl.trim.omega_sq
    return EOMRecord(t, X, du_c, du, omega, "nonlinear")
