"""The compiled flight core against the readable numpy references (Figure 4, Eq 8-9, 15-16)."""

import math

import numpy as np
import pytest

from hexfail_mj.analysis.airframe import PAPER, PAPER_PPNNPN
from hexfail_mj.analysis.airframe_file import load_airframe
from hexfail_mj.analysis.classification import symmetry_classes
from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.analysis.motors import rotor_indices
from hexfail_mj.core.paper_controller import paper_tables, rotor_command
from hexfail_mj.core.plant import body_wrench, motors, plant_constants, spin_sum
from hexfail_mj.core.state import paper_state, rotation
from hexfail_mj.core.step import KILL, SWITCH, control_step, new_runs, plant_step
from hexfail_mj.sim.frames import P, mujoco_state, paper_states


def _one_set_per_class():
    reps = {}
    for s, c in sorted(symmetry_classes().items(), key=lambda kv: (len(kv[0]), kv[0])):
        reps.setdefault(c, s)
    return [()] + [rotor_indices(s, 6) for s in reps.values()]  # 0-based, for make_controller


def _random_state(rng, scale):
    x = rng.normal(scale=scale, size=12)
    x[2] -= 2.0
    x[4] = np.clip(x[4], -1.4, 1.4)  # away from the Euler singularity
    return x


@pytest.mark.parametrize("layout", ["paper", "paper-ppnnpn"])
@pytest.mark.parametrize("frame", ["heading", "lvlh"])
def test_compiled_controller_equals_numpy_reference(p, layout, frame):
    """Every symmetry class of failure sets, both layouts, both position frames; small
    errors (linear range) and large ones (both clip limits of Omega_r reached)."""
    rng = np.random.default_rng(1)
    clipped_low = clipped_high = 0
    p = load_airframe(layout)
    for failed in _one_set_per_class():
        c = make_controller(failed, p, setpoint=(0.3, -0.2, -2.0, 0.4), position_frame=frame, best_effort=True)
        tab = paper_tables([make_controller((), p, setpoint=c.setpoint, position_frame=frame), c])
        for scale in (0.05, 3.0):
            for _ in range(20):
                x = _random_state(rng, scale)
                ref = c.rotor_speeds(x)
                np.testing.assert_allclose(rotor_command(tab, 1, x), ref, rtol=1e-12, atol=1e-9)
                clipped_low += int(np.any(ref == 0.0) and not failed)
                clipped_high += int(np.any(ref == p.omega_max))
    assert clipped_low > 0 and clipped_high > 0  # the clip branches were exercised


def test_compiled_controller_dense_gain(p):
    """A dense gain (no zero pattern) gives the reference law too."""
    rng = np.random.default_rng(7)
    K = rng.normal(size=(4, 12))
    c = make_controller((2,), PAPER_PPNNPN, K=K)
    tab = paper_tables([c])
    for _ in range(50):
        x = _random_state(rng, 0.2)
        np.testing.assert_allclose(rotor_command(tab, 0, x), c.rotor_speeds(x), rtol=1e-12, atol=1e-9)


def test_compiled_state_equals_frames():
    """The core's paper state (from qpos, qvel) equals frames.paper_states, and inverts mujoco_state."""
    rng = np.random.default_rng(2)
    R, x = np.empty((3, 3)), np.empty(12)
    for _ in range(100):
        x0 = _random_state(rng, 0.8)
        qpos, qvel = mujoco_state(x0)
        rotation(qpos, R)
        paper_state(qpos, qvel, R, x)
        np.testing.assert_allclose(x, paper_states(qpos, qvel)[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(x, x0, rtol=1e-9, atol=1e-12)


def _step_means(start, target, tau, h):
    """Means over one step h of Omega and Omega^2 for Omega(t) = c + (Omega(0) - c) exp(-t / tau), by quadrature."""
    from scipy.integrate import quad

    def omega(t, w0, c, power):
        return (c + (w0 - c) * math.exp(-t / tau)) ** power

    def mean(power):
        pairs = zip(start, target, strict=True)
        return np.array([quad(omega, 0, h, args=(*wc, power), epsabs=0, epsrel=1e-13)[0] / h for wc in pairs])

    return mean(1), mean(2)


def _expected_ctrl(pp, pl, start, runs, eta):
    """What the actuators hold over a step: eta b Omega^2 at the set speed (instant motors, bit for bit the
    product the core forms), or eta b times the step mean of Omega^2 under the lag."""
    if pl.tau_s == 0.0:
        om = runs.omega[0]
        return pp.b * om * om * eta
    target = np.minimum(runs.motor_in[0], pl.omega_max) * runs.alive[0]
    return pp.b * _step_means(start, target, pl.tau_s, pl.dt)[1] * eta


def test_motor_lag_is_the_exact_first_order_step():
    """Omega(t + dt) = Omega_c + (Omega - Omega_c) exp(-dt / tau), the command capped at omega_max
    and 0 for a dead motor; the returned dOmega_R/dt is the living rotors' (Omega_R(t + dt) - Omega_R(t)) / dt,
    so that Eq 16's torque held over the step passes exactly their change of angular momentum (a dead
    rotor's spin-down exerts no torque on the body). The thrusts held over the step are eta b times the
    step's mean of Omega^2, and Eq 15's Omega_R the step's mean (quadrature of the exponential response)."""
    p = PAPER.replace(motor_tau_s=0.03, omega_max=600.0)
    pl = plant_constants(p, 0.001, 1)
    start = np.array([300.0, 350.0, 400.0, 450.0, 500.0, 550.0])
    omega = start.copy()
    cmd = np.array([400.0, 200.0, 700.0, 450.0, 0.0, 600.0])
    alive = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])
    eff = np.array([1.0, 0.6, 1.0, 1.0, 0.3, 1.0])
    act = np.array([5, 4, 3, 2, 1, 0])
    ctrl = np.full(6, np.nan)
    target = np.minimum(cmd, 600.0) * alive
    expected = target + (start - target) * math.exp(-0.001 / 0.03)
    wR_dot, wR = motors(pl, cmd, alive, omega, 0.9, eff, ctrl, act)  # a ground effect of 0.9
    np.testing.assert_allclose(omega, expected, rtol=1e-14)
    assert wR_dot * 0.001 == pytest.approx(float(pl.spin @ ((expected - start) * alive)), rel=1e-12)
    mean, sq = _step_means(start, target, 0.03, 0.001)
    assert wR == pytest.approx(float(pl.spin @ (mean * alive)), rel=1e-13)
    np.testing.assert_allclose(ctrl[act], 0.9 * p.b * sq * eff, rtol=1e-13)  # a dead one's: MuJoCo's ctrlrange is 0
    moving = start != target  # motor 4 holds its 450 rad/s
    assert np.all(np.abs(sq[moving] / expected[moving] ** 2 - 1) > 1e-4)  # not the speed at the step's end


def test_body_wrench_equals_eq_8_9_15_16():
    """Forces: Eq 8-9 in the body frame, -K_T (u, v, 0) - K_D |V| (u, v, w), rotated to the world.
    Torques, in body axes (the free joint's coordinates): Eq 15 J_r Omega_R (-q, p, 0), Eq 16
    (0, 0, -J_r dOmega_R/dt) and the damping -C r plus the disturbance, FRD. Eq 15 and the damping take
    the body rates' step mean, of the quadratic through the rates at the last three step starts (issue 19,
    item 4: the rates at the step's start lagged the continuous terms by half a step); at the second step
    of the line through two, at the first (no earlier rates, NaN) the rates now."""
    p = PAPER.replace(J_r=1e-4, K_T=0.1, K_D=0.2, yaw_damping=0.016)
    pl = plant_constants(p, 0.001, 1)
    rng = np.random.default_rng(3)
    R, xfrc = np.empty((3, 3)), np.empty(6)
    for j in range(20):
        x = _random_state(rng, 0.7)
        qpos, qvel = mujoco_state(x)
        omega = rng.uniform(200, 600, 6)
        wR_dot, dist = rng.normal(scale=1e3), rng.normal(scale=0.01, size=3)
        # the rates one and two steps earlier (FLU), about 100 rad/s^2 apart (NaN: none yet)
        w_prev = np.concatenate([qvel[3:6] - rng.normal(scale=0.1, size=3), qvel[3:6] - rng.normal(scale=0.2, size=3)])
        w_prev[3 * min(j, 2) :] = np.nan
        rotation(qpos, R)
        body_wrench(pl, R, qvel, np.zeros(3), float(pl.spin @ omega), wR_dot, w_prev, dist, xfrc)
        u, v, w = x[6], x[7], x[8]
        # the step-mean rates (FLU): of the quadratic through the three rates, the line through two, the rates now
        mid = [qvel[3:6], 1.5 * qvel[3:6] - 0.5 * w_prev[:3], (23 * qvel[3:6] - 16 * w_prev[:3] + 5 * w_prev[3:]) / 12]
        pr, q, r = P @ mid[min(j, 2)]
        V = math.sqrt(u * u + v * v + w * w)
        f_frd = -p.K_T * np.array([u, v, 0.0]) - p.K_D * V * np.array([u, v, w])
        wR = float(pl.spin @ omega)
        t_frd = p.J_r * wR * np.array([-q, pr, 0.0]) + np.array([0.0, 0.0, -p.J_r * wR_dot - p.yaw_damping * r]) + dist
        R_paper = P @ R @ P  # body FRD -> NED
        np.testing.assert_allclose(P @ xfrc[:3], R_paper @ f_frd, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(P @ xfrc[3:], t_frd, rtol=1e-10, atol=1e-14)  # body axes
        if j > 0:  # not the torques held at the rates now
            yaw_now = -p.J_r * wR_dot - p.yaw_damping * x[11]
            now = p.J_r * wR * np.array([-x[10], x[9], 0.0]) + np.array([0.0, 0.0, yaw_now])
            assert np.abs(P @ xfrc[3:] - (now + dist)).max() > 1e-6


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_control_step_applies_events_and_holds_between_control_steps(p, tau):
    """A kill and a switch as data: after the kill the dead motor is off in MuJoCo's ctrlrange and
    the plant; after the switch the failure configuration commands; between control steps
    (every = 4) the command is held; ctrl is b Omega^2 of the produced speeds (lagged: its step mean)."""
    pp = p.replace(motor_tau_s=tau)
    healthy = make_controller((), pp, setpoint=(0, 0, -2, 0))
    failed = make_controller((0,), pp, setpoint=(0, 0, -2, 0))
    tab = paper_tables([healthy, failed])
    pl = plant_constants(pp, 0.001, 4)
    runs = new_runs([[(4, KILL, 0, 0), (8, SWITCH, 0, 1)]], healthy.omega_r_bar**2, pl.spin, [(0, 0, 0)])
    ctrlrange = np.tile([0.0, 29.8], (6, 1))
    act = np.arange(6)
    ctrl, xfrc = np.zeros(6), np.zeros(6)
    x = np.array([0.01, -0.02, -1.9, 0.02, -0.01, 0.1, 0.1, 0, 0, 0, 0.1, 0])
    qpos, qvel = mujoco_state(x)
    for k in range(12):
        is_control = control_step(0, k, tab, pl, runs, qpos, qvel, ctrlrange, act)
        assert is_control == (k % 4 == 0)
        ref = (healthy if k < 8 else failed).rotor_speeds(x)
        np.testing.assert_allclose(runs.omega_cmd[0], ref, rtol=1e-12)
        start, w_prev = runs.omega[0].copy(), runs.w_prev[0].copy()
        plant_step(0, pl, runs, qvel, ctrl, xfrc, act)
        np.testing.assert_array_equal(runs.w_prev[0], np.concatenate([qvel[3:6], w_prev[:3]]))  # the next step's
        if tau == 0.0:  # instant motors: exactly the products of the lag-free code path
            np.testing.assert_array_equal(ctrl, _expected_ctrl(pp, pl, start, runs, 1.0))
            wrench = np.empty(6)
            wR = spin_sum(pl.spin, runs.omega[0])  # Eq 15 at the speeds set, Eq 16 at the control step's rate
            body_wrench(pl, runs.R[0], qvel, runs.air[0], wR, runs.wR_dot[0], w_prev, runs.dist[0], wrench)
            np.testing.assert_array_equal(xfrc, wrench)
        else:
            np.testing.assert_allclose(ctrl, _expected_ctrl(pp, pl, start, runs, 1.0), rtol=1e-12)
        if k >= 4:
            assert runs.alive[0, 0] == 0.0 and runs.omega[0, 0] == 0.0 and ctrl[0] == 0.0
            assert list(ctrlrange[0]) == [0.0, 0.0]
        if tau == 0.0:
            np.testing.assert_allclose(runs.omega[0], ref * runs.alive[0], rtol=1e-12)


def test_compiled_controller_equals_reference_for_fractional_effectiveness(p):
    """Plans for partial losses (R_a with fractional entries in W_k, Eq 31) and a stuck motor: the core's
    command equals Controller.rotor_speeds, and W_k M = I on the directions the allocation keeps."""
    rng = np.random.default_rng(7)
    plans = [
        make_controller((), p, effectiveness=np.array([1, 0.5, 1, 1, 1, 1.0])),
        make_controller((), p, effectiveness=np.array([0.3, 1, 1, 0.8, 1, 1.0])),
        make_controller((3,), p, stuck={3: 363.0**2 * 1.1}),
    ]
    tab = paper_tables(plans)
    for c, ctrl in enumerate(plans):
        kept = 4 if ctrl.allocation.kind == "eq38" else 3
        np.testing.assert_allclose(ctrl.allocation.realised[:kept, :kept], np.eye(kept), atol=1e-9)
        for _ in range(50):
            x = _random_state(rng, 0.3)
            np.testing.assert_allclose(rotor_command(tab, c, x), ctrl.rotor_speeds(x), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_partial_and_stuck_events_in_the_plant(p, tau):
    """A DEGRADE event scales motor 2's actuator thrust (and with it, through the gear, its torque) by eta;
    a STUCK event freezes motor 4 at the speed it had, whatever the controller commands."""
    from hexfail_mj.core.step import DEGRADE, STUCK

    pp = p.replace(motor_tau_s=tau)
    healthy = make_controller((), pp, setpoint=(0, 0, -2, 0))
    tab = paper_tables([healthy])
    pl = plant_constants(pp, 0.001, 1)
    runs = new_runs([[(3, DEGRADE, 1, 0, 0.6), (5, STUCK, 3, 0, 1.0)]], healthy.omega_r_bar**2, pl.spin, [(0, 0, 0)])
    ctrlrange, act = np.tile([0.0, 29.8], (6, 1)), np.arange(6)
    ctrl, xfrc = np.zeros(6), np.zeros(6)
    held = None
    for k in range(12):
        x = np.array([0.05 + 0.02 * k, -0.02, -1.9, 0.1, -0.05, 0.1, 0.1, 0, 0, 0, 0.1, 0])  # a moving state
        qpos, qvel = mujoco_state(x)
        control_step(0, k, tab, pl, runs, qpos, qvel, ctrlrange, act)
        if k == 5:
            held = runs.omega[0, 3]
        start = runs.omega[0].copy()
        plant_step(0, pl, runs, qvel, ctrl, xfrc, act)
        eta = np.array([1, 0.6 if k >= 3 else 1, 1, 1, 1, 1])
        np.testing.assert_allclose(ctrl, _expected_ctrl(pp, pl, start, runs, eta), rtol=1e-12)
        if k >= 5:
            assert runs.omega[0, 3] == held and runs.motor_in[0, 3] == held
        if k >= 6:
            assert runs.omega_cmd[0, 3] != held  # the controller's command moves on; the motor does not
