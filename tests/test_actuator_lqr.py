"""The actuator-aware LQR (``--lqr actuator``): its model, its limit, its flights, the paper's path untouched."""

import numpy as np
import pytest

from hexfail_mj.analysis.actuator_lqr import augmented_model, design_actuator_lqr, lqr_gains
from hexfail_mj.analysis.airframe_file import load_airframe
from hexfail_mj.analysis.lqr import design_lqr
from hexfail_mj.analysis.profiles import PAPER, REALISTIC, profile
from hexfail_mj.controllers import controller_tables
from hexfail_mj.results.metrics import flight_metrics, verdict, verdict_of
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, fly, prepare_flight


def test_augmented_model_steady_state_is_appendix_a():
    """Rotors settled (Delta Omega = D u): the augmented model is Appendix A's B_FM (W_Omega D = W_k R_a M = I)."""
    A, B, _ = augmented_model(REALISTIC)
    A0, B0, _ = augmented_model(PAPER)
    Ar, Br = A[:12, 12:], B[12:]
    Aw = A[12:, 12:]
    steady = B[:12] - Ar @ np.linalg.solve(Aw, Br)  # the step response's final input matrix on Delta x
    assert np.allclose(steady, B0, rtol=1e-9, atol=1e-9)
    assert np.allclose(A[:12, :12], A0)


def test_counter_torque_is_37_times_the_drag_torque():
    """Eq 16 in the model: a yaw moment step accelerates the body at once by J_r/(2 d Omega tau) times the
    settled drag torque's rate (the ratio of docs/method.md, 37 for the realistic profile)."""
    A, B, omega_bar = augmented_model(REALISTIC)
    ratio = B[11, 3] / (1.0 / REALISTIC.Izz)
    closed = REALISTIC.J_r / (2.0 * REALISTIC.d[0] * omega_bar[0] * REALISTIC.motor_tau_s)
    assert ratio == pytest.approx(closed, rel=1e-9)
    assert 36 < ratio < 38
    _, B_no, _ = augmented_model(REALISTIC, counter_torque=False)
    assert B_no[11, 3] == 0.0


@pytest.mark.parametrize("rate", [None, 1e6])
@pytest.mark.parametrize("eps", [1.0, 0.1])
def test_reduces_to_the_paper_gain_as_tau_and_J_r_vanish(rate, eps):
    """tau, J_r -> 0 (and, sampled, the rate -> infinity): the law's gain with instantaneous rotors,
    (I + K_Omega D)^-1 K_x, tends to Section 5.1's K, linearly in tau; with R on the command alone
    (command_weight 1) K_x itself does and K_Omega vanishes."""
    K = design_lqr(p=PAPER).K
    errors = []
    for tau in (1e-3, 1e-4, 1e-5):
        p = PAPER.replace(motor_tau_s=tau, J_r=8e-5 * (tau / 0.026) ** 2)
        d = design_actuator_lqr(p, rate, command_weight=eps)
        errors.append(np.abs(d.K_instant - K).max() / np.abs(K).max())
        if eps == 1.0:
            assert np.abs(d.K_omega).max() < 10 * tau
            assert np.abs(d.K_x - K).max() / np.abs(K).max() < 2e-3
    assert errors[-1] < 1e-2
    assert errors[0] > 5 * errors[1] > 25 * errors[2]


def test_discrete_design_is_stable_and_its_rotor_gain_n_rotor():
    d = design_actuator_lqr(REALISTIC, 1000.0)
    assert np.all(np.abs(d.poles) < 1.0) and d.K_omega.shape == (4, 6)
    o = design_actuator_lqr(profile("realistic", load_airframe("octo-x")), 1000.0)  # any n: the octocopter
    assert o.K_omega.shape == (4, 8) and np.all(np.abs(o.poles) < 1.0)


def test_paper_path_unchanged():
    """lqr='paper' (the default): Section 5.1's gain, no rotor feedback in the tables, the same record."""
    cfg = FlightConfig(failed=(1, 3), duration_s=2.5, airframe=REALISTIC, at_s=2.0)
    fs = prepare_flight(cfg)
    tab = fs.tail[0]
    assert not tab.rotor_feedback and np.array_equal(tab.minus_K, -design_lqr(p=REALISTIC).K)
    assert np.all(tab.minus_K_omega == 0.0)
    a = fly(cfg)
    b = fly(FlightConfig(failed=(1, 3), duration_s=2.5, airframe=REALISTIC, at_s=2.0, lqr="paper"))
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.omega_cmd, b.omega_cmd)


def test_actuator_tables_carry_the_rotor_gain():
    cfg = FlightConfig(failed=(1,), duration_s=2.5, airframe=REALISTIC, lqr="actuator")
    tab = prepare_flight(cfg).tail[0]
    K_x, K_omega = lqr_gains(REALISTIC, "actuator", 1000.0)
    assert tab.rotor_feedback and np.array_equal(tab.minus_K, -K_x) and np.array_equal(tab.minus_K_omega, -K_omega)
    assert tab.omega_bar.shape == (2, 6) and tab.omega_bar[1, 0] == 0.0  # about the failure's trim after it
    assert np.allclose(tab.omega_bar[0], REALISTIC.hover_speed())


def test_realistic_healthy_hover_held_by_the_actuator_design_only():
    """Today's paper gain: the 1 kHz yaw loop limit-cycles (Eq 16) and the healthy vehicle climbs metres by the
    'kill' at 2 s; the actuator-aware gain holds it to the Section 5.1 offset's few cm and recovers."""
    held = fly(FlightConfig(duration_s=6.0, airframe=REALISTIC, lqr="actuator"))
    m = flight_metrics(held)
    assert verdict(held, m) == "recovered" and held.end_reason == "duration"
    assert m["kill_position_error_m"] < 0.09 and m["final_position_error_m"] < 0.01
    assert not held.saturated.any()
    climbed = fly(FlightConfig(duration_s=6.0, airframe=REALISTIC))
    assert flight_metrics(climbed)["kill_position_error_m"] > 1.0


def test_actuator_design_is_deterministic():
    cfg = FlightConfig(failed=(1, 3, 5), duration_s=3.0, airframe=REALISTIC, lqr="actuator")
    a, b = fly(cfg), fly(cfg)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.omega, b.omega)


def test_bad_lqr_config():
    with pytest.raises(FlightConfigError, match="lqr='pid': must be one of paper, actuator"):
        FlightConfig(lqr="pid").validate()
    with pytest.raises(FlightConfigError, match="built-in controllers"):
        FlightConfig(lqr="actuator", controller="tests/user_controller.py:make").validate()
    with pytest.raises(FlightConfigError, match="lqr must be paper"):
        prepare_flight(FlightConfig(lqr="actuator", airframe=REALISTIC), K=np.zeros((4, 12)))


@pytest.mark.parametrize("module", ["fly", "compare"])
def test_bad_lqr_option_one_line_exit_2(module, tmp_path, capsys, monkeypatch):
    import importlib

    monkeypatch.chdir(tmp_path)
    main = importlib.import_module(f"hexfail_mj.{module}").main
    assert main(["--lqr", "pid", "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "--lqr 'pid': choose one of paper, actuator" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_controller_tables_default_has_no_rotor_feedback():
    from hexfail_mj.analysis.controller import make_controller

    tab = controller_tables("paper", [make_controller((), REALISTIC)], REALISTIC)
    assert not tab.rotor_feedback


def test_paper_gain_limit_cycles_the_sampled_rotor_model_and_the_actuator_gain_does_not():
    """On the realistic rotors sampled at 1 kHz the paper's K has a pole at z < -1 (the 500 Hz yaw limit cycle of
    Eq 16, docs/method.md); the actuator-aware design's closed loop is inside the unit circle."""
    from hexfail_mj.analysis.actuator_lqr import sampled_cost

    A, B, _ = augmented_model(REALISTIC)
    Ad, Bd, *_ = sampled_cost(A, B, np.zeros_like(A), np.eye(4), 1e-3)
    paper = np.hstack([design_lqr(p=REALISTIC).K, np.zeros((4, 6))])
    z = np.linalg.eigvals(Ad - Bd @ paper)
    worst = z[np.argmax(np.abs(z))]
    assert abs(worst) > 1.5 and worst.real < 0 and abs(worst.imag) < 1e-9
    assert np.abs(np.linalg.eigvals(Ad - Bd @ design_actuator_lqr(REALISTIC).K)).max() < 1.0


def test_critical_spin_rate_of_both_designs():
    """The lagged loop's r_c (Case 5, continuous law): 94 rad/s with the paper's gain, 1.7 times that with the
    actuator-aware one (its attitude poles are no longer the motor lag's lightly damped pair)."""
    from hexfail_mj.analysis.rotor_dynamics import critical_spin_rate

    paper = critical_spin_rate(REALISTIC, (0, 2, 4))
    actuator = critical_spin_rate(REALISTIC, (0, 2, 4), lqr="actuator")
    assert paper == pytest.approx(94.2, abs=0.5)
    assert actuator == pytest.approx(161.9, abs=1.0)


def test_case5_without_yaw_damping_flies_25_s():
    """Case 5 (1,3,5) with realistic rotors and no yaw damping: the paper's gain turns over at 22 s; the
    actuator-aware one holds yaw_sacrificed over 25 s, as the paper's vehicle does."""
    p = REALISTIC.replace(yaw_damping=0.0)
    rec = fly(FlightConfig(failed=(1, 3, 5), duration_s=25.0, airframe=p, lqr="actuator"))
    m = flight_metrics(rec)
    assert verdict(rec, m) == "yaw_sacrificed" and rec.end_reason == "duration"
    assert m["max_tilt_deg"] < 1.0 and m["final_yaw_rate_rad_s"] < -150.0


def test_campaign_with_the_actuator_design_equals_single_flights():
    """run_batch(lqr="actuator") flies the same runs as fly(FlightConfig(lqr="actuator")): same verdicts and metrics."""
    from hexfail_mj.sim.batch import run_batch
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios

    cfg = CampaignConfig(sets=((1, 3, 5), ()), runs=1, seed=2, duration_s=3.0, airframe=REALISTIC, lqr="actuator")
    scen = draw_scenarios(cfg)
    res = run_batch(scen, duration_s=3.0, threads=2, p=REALISTIC, detect_delay_s=cfg.detect_delay_s, lqr="actuator")
    for i, s in enumerate(scen):
        rec = fly(FlightConfig(failed=s.failed, at_s=s.at_s, duration_s=3.0, x0=s.x0, airframe=REALISTIC,
                               detect_delay_s=cfg.detect_delay_s, disturbance_torque_nm=s.torque_nm, lqr="actuator"))
        m = flight_metrics(rec)
        assert res.reasons[i] == rec.end_reason and verdict_of(res.metrics[i], res.reasons[i]) == verdict(rec, m)
        for k in ("max_tilt_deg", "final_position_error_m", "final_yaw_rate_rad_s"):
            assert res.metrics[i][k] == pytest.approx(m[k], rel=1e-6, abs=1e-9), (s.failed, k)

