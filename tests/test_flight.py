"""MuJoCo flights: fidelity against the paper's EOM, hover recovery per class, determinism."""

import mujoco
import numpy as np
import pytest

from hexfail_mj.analysis.airframe import PAPER
from hexfail_mj.analysis.classification import PAPER_CASES
from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.analysis.motors import MotorNumberError, rotor_indices
from hexfail_mj.analysis.simulate import PAPER_X0, simulate_lagged, simulate_nonlinear
from hexfail_mj.results.metrics import HOLD_M, flight_metrics, verdict
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, fly
from hexfail_mj.sim.model import load_model, rotor_ids

#: Table 1's thrust factor b [N s^2], arm l [m] and drag factor d [N m s^2] (every rotor alike).
TABLE1_B, TABLE1_L, TABLE1_D = 2.98e-5, 0.5, 1.140e-7


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("case", [0, 1, 3, 5])
def test_mujoco_matches_eom_rk4(p, case):
    """Same initial offset, same held controller at 1 kHz: MuJoCo (RK4, 1 ms) and
    scipy's DOP853 on A1-A12 agree to 1e-7 m over 2 s. The residual (~1e-8 m)
    is the drag and gyroscopic torque that MuJoCo holds over each 1 ms step."""
    failed = PAPER_CASES[case]
    rec = fly(FlightConfig(failed=failed, at_s=0.0, duration_s=2.0, x0=tuple(PAPER_X0), airframe=p, integrator="rk4"))
    c = make_controller(rotor_indices(failed, 6), p, setpoint=(0, 0, -2.0, 0))
    eom = simulate_nonlinear(c, p, PAPER_X0, 2.0, control_rate_hz=1000, rtol=1e-12, atol=1e-13)
    assert len(eom.t_s) == len(rec.t_s)
    np.testing.assert_allclose(rec.x[:, 0:3], eom.x[:, 0:3], atol=1e-7)
    np.testing.assert_allclose(wrap(rec.x[:, 3:6] - eom.x[:, 3:6]), 0, atol=1e-7)
    np.testing.assert_allclose(rec.x[:, 6:], eom.x[:, 6:], atol=1e-6)


def test_mujoco_euler_integrator_close_to_eom(p):
    """With MuJoCo's default (semi-implicit Euler) integrator, the default here,
    the first-order error at 1 ms stays below 1 mm over 2 s of Case 3."""
    rec = fly(FlightConfig(failed=(1, 3), at_s=0.0, duration_s=2.0, x0=tuple(PAPER_X0)))
    c = make_controller((0, 2), p, setpoint=(0, 0, -2.0, 0))
    eom = simulate_nonlinear(c, p, PAPER_X0, 2.0, control_rate_hz=1000, rtol=1e-10, atol=1e-12)
    err = np.abs(rec.x[:, 0:3] - eom.x[:, 0:3]).max()
    assert 1e-7 < err < 1e-3


@pytest.mark.parametrize(
    "rotors,case",
    [((0.0, 0.0), 0), ((0.0, 0.0), 3), ((0.0, 0.0), 5), ((3.357e-5, 0.0), 0), ((3.357e-5, 0.0), 3),
     ((3.357e-5, 0.0), 5), ((8.0e-5, 0.016), 3), ((8.0e-5, 0.016), 5)],
)  # fmt: skip
def test_lagged_motors_match_exact_integration_rk4(rotors, case):
    """First-order motors (tau = 30 ms), Section 5.1 offset, kill at 0, 2 s: MuJoCo (RK4, 1 ms) and scipy's
    DOP853 on A1-A12 with the rotor speeds in the state (simulate_lagged, rtol 1e-10), the controller held
    per 1 ms control step in both, agree to 0.05 mm and 0.005 deg, with a rotor inertia J_r and with the
    realistic profile's (J_r, yaw damping C). MuJoCo holds each step's thrusts at the exact step mean of
    b Omega^2 under the exponential response, Eq 16 at the step's mean dOmega_R/dt, and Eq 15 and -C r at the
    step's mean Omega_R and body rates (the rates' quadratic through the last three steps); the residual is
    the hold itself, second order in the step (halving it quarters the error): 0.029 mm and 0.0034 deg for
    Case 3 without J_r, 0.032 mm and 0.0034 deg with the realistic rotors. Before (issue 19, item 4): thrusts
    at the speed reached at the end of each step (half a step early) missed by 0.07-6 mm and 0.014-0.22 deg;
    with the thrust exact, Eq 15 and the damping at the step's initial rates missed by 0.011 deg (Case 3, J_r)
    and 0.069-0.13 deg (Cases 3 and 5, realistic rotors). RK4 isolates the plant's terms (Euler's own
    first-order error is 0.1-0.2 mm here)."""
    J_r, C = rotors
    p = PAPER.replace(motor_tau_s=0.03, J_r=J_r, yaw_damping=C)
    failed = PAPER_CASES[case]
    rec = fly(FlightConfig(failed=failed, at_s=0.0, duration_s=2.0, x0=tuple(PAPER_X0), airframe=p, integrator="rk4"))
    c = make_controller(rotor_indices(failed, 6), p, setpoint=(0, 0, -2.0, 0))
    eom = simulate_lagged(c, p, PAPER_X0, 2.0, control_rate_hz=1000, rtol=1e-10, atol=1e-12)
    assert len(eom.t_s) == len(rec.t_s)
    np.testing.assert_allclose(rec.omega, eom.omega, rtol=0, atol=0.5)  # the rotors lag alike [rad/s]
    np.testing.assert_allclose(rec.x[:, 0:3], eom.x[:, 0:3], rtol=0, atol=5e-5)
    np.testing.assert_allclose(np.degrees(wrap(rec.x[:, 3:6] - eom.x[:, 3:6])), 0, atol=0.005)


@pytest.fixture(scope="module")
def flights():
    """One 10 s flight per paper case, kill at 2 s (the fly defaults)."""
    return {case: fly(FlightConfig(failed=s)) for case, s in PAPER_CASES.items()}


def test_healthy_holds_hover(flights):
    """Case 0 from the Section 5.1 offset: back within 1 mm, heading held."""
    m = flight_metrics(flights[0])
    assert verdict(flights[0]) == "recovered"
    assert m["final_position_error_m"] < 1e-3 and m["max_tilt_deg"] < 5


@pytest.mark.parametrize("case", [1, 2])
def test_case1_2_hold_position_yaw_drifts(flights, case):
    """Cases 1/2: position held to 1 cm (the linearised loop is the healthy one for
    x, y, z, phi, theta), tilt under 5 degrees, heading left where it drifted."""
    rec = flights[case]
    m = flight_metrics(rec)
    assert m["final_position_error_m"] < 0.01 and m["max_tilt_deg"] < 5.0
    assert verdict(rec) == "yaw_sacrificed"
    np.testing.assert_array_equal(rec.omega[rec.t_s >= 2.0][:, [0, 3]], 0)  # motor 4 switched off too


@pytest.mark.parametrize("case", [3, 5])
def test_case3_5_hold_position_while_spinning_up(flights, p, case):
    """Cases 3/5: position held to 1 cm while r grows at the trim's torque / Izz
    (no yaw damping in the paper's model): -0.6 or -1 times (d/b) m g / Izz."""
    rec = flights[case]
    m = flight_metrics(rec)
    assert m["final_position_error_m"] < 0.01 and m["max_tilt_deg"] < 5.0
    factor = 0.6 if case == 3 else 1.0
    expected_r = -factor * TABLE1_D / TABLE1_B * p.weight / p.Izz * 8.0
    assert m["final_yaw_rate_rad_s"] == pytest.approx(expected_r, rel=0.02)
    assert verdict(rec) == "yaw_sacrificed"


@pytest.mark.parametrize("case", [4, 6, 7])
def test_uncontrollable_cases_are_lost(flights, case):
    """Cases 4, 6, 7: no allocation (or no trim); the best-effort controller
    cannot hold the hover point: more than HOLD_M away or crashed."""
    rec = flights[case]
    assert verdict(rec) == "lost"
    m = flight_metrics(rec)
    assert rec.end_reason != "duration" or m["final_position_error_m"] > 4 * HOLD_M


def test_case7_flips(flights):
    assert flights[7].end_reason in ("attitude_lost", "ground_contact")
    assert flights[7].t_s[-1] < 4.0


def test_kill_is_physical(p):
    """A dead actuator produces no force whatever is commanded."""
    model = load_model(p)
    rec = fly(FlightConfig(failed=(1,), duration_s=2.5), model=model)
    data = mujoco.MjData(model)
    data.ctrl[:] = 20.0
    mujoco.mj_forward(model, data)
    acts = rotor_ids(model)
    assert data.actuator_force[acts[0]] == 0.0 and data.actuator_force[acts[1]] == 20.0
    assert rec.events[0][1] == "kill" and rec.events[0][0] == pytest.approx(2.0)


def test_detect_delay_hurts(p):
    """Before detection the healthy allocation flies on five rotors: a larger excursion."""
    now = flight_metrics(fly(FlightConfig(failed=(1,), duration_s=5)))
    late = flight_metrics(fly(FlightConfig(failed=(1,), duration_s=5, detect_delay_s=0.1)))
    assert late["max_tilt_deg"] > now["max_tilt_deg"] + 1.0


def test_euler_and_rk4_same_verdicts(flights):
    """The default integrator does not change a verdict (Cases 3 and 4, 10 s; Euler's are the fixture's)."""
    for case in (3, 4):
        failed = PAPER_CASES[case]
        e = flights[case]
        r = fly(FlightConfig(failed=failed, integrator="rk4"))
        assert verdict(e) == verdict(r)
        assert abs(flight_metrics(e)["final_position_error_m"] - flight_metrics(r)["final_position_error_m"]) < 0.05


@pytest.fixture(scope="module")
def case5_4s():
    """Case 5, kill at 2 s, 4 s, recorded at the control rate: the record two tests read."""
    return fly(FlightConfig(failed=(1, 3, 5), duration_s=4.0))


def test_compiled_loop_state_and_law_equal_the_references(p, case5_4s):
    """The compiled loop's state conversion and control law equal the numpy references:
    the recorded command is reproduced from the recorded state (frames.paper_states)
    by Controller.rotor_speeds, before and after the kill, spinning or not."""
    from hexfail_mj.analysis.controller import make_controller

    rec = case5_4s
    healthy = make_controller((), p, setpoint=rec.setpoint)
    failed = make_controller((0, 2, 4), p, setpoint=rec.setpoint)
    for i, c in ((500, healthy), (1999, healthy), (2000, failed), (3999, failed)):
        np.testing.assert_allclose(rec.omega_cmd[i], c.rotor_speeds(rec.x[i]), rtol=1e-10, atol=1e-9)
    assert abs(rec.x[3999, 11]) > 10  # spinning fast by then


def test_determinism(p):
    cfg = FlightConfig(failed=(1, 3, 5), duration_s=3.0)
    a, b = fly(cfg), fly(cfg)
    for k, v in a.arrays().items():
        np.testing.assert_array_equal(v, b.arrays()[k], err_msg=k)
    assert a.events == b.events


def test_rotor_inertia_needs_motor_lag():
    """J_r = 3.357e-5 (Luukkonen 2011) with the paper's d: the yaw counter torque
    (Eq 16) of instantaneous rotors destabilises the sampled yaw loop; a 20 ms
    motor lag makes the same vehicle fly (see Airframe.J_r)."""
    with pytest.raises(FlightConfigError, match="a rotor inertia needs a motor lag"):
        FlightConfig(airframe=PAPER.replace(J_r=3.357e-5)).validate()
    instant = fly(FlightConfig(airframe=PAPER.replace(J_r=3.357e-5), duration_s=6.0, allow_unstable=True))
    lagged = fly(FlightConfig(airframe=PAPER.replace(J_r=3.357e-5, motor_tau_s=0.02), duration_s=6.0))
    assert verdict(instant) == "lost"
    assert flight_metrics(lagged)["final_position_error_m"] < 0.01


def test_motor_lag_slows_the_response():
    fast = fly(FlightConfig(failed=(1,), duration_s=3.0))
    slow = fly(FlightConfig(failed=(1,), duration_s=3.0, airframe=PAPER.replace(motor_tau_s=0.05)))
    assert flight_metrics(slow)["max_tilt_deg"] > flight_metrics(fast)["max_tilt_deg"]


def test_saturation_is_recorded():
    """Case 5 trims at 513 rad/s; with a 520 rad/s limit and the kill at the
    Section 5.1 offset the recovery transient saturates, and no rotor exceeds it."""
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.0, duration_s=3.0, airframe=PAPER.replace(omega_max=520.0)))
    assert flight_metrics(rec)["saturated_s"] > 0
    assert rec.omega.max() <= 520.0 + 1e-9


def test_trim_respects_rotor_limit():
    """With omega_max below what every Case 5 trim needs (513 rad/s), no trim exists."""
    from hexfail_mj.analysis.trim import NoHoverTrimError, find_trim

    with pytest.raises(NoHoverTrimError, match="rotor speeds <= 500"):
        find_trim((0, 2, 4), PAPER.replace(omega_max=500.0))


@pytest.mark.parametrize(
    "kw,msg",
    [
        (dict(at_s=-1.0), "at_s=-1.0: must be a finite number >= 0"),
        (dict(failed=(1,), at_s=11.0), "at_s=11.0: the kill must lie within the flight: 0 <= at_s <= 9.998 s"),
        (dict(integrator="rk45"), "integrator='rk45': must be one of euler, rk4"),
        (dict(duration_s=0.0), "duration_s=0.0: must be a finite number > 0"),
        (dict(duration_s=float("nan")), "duration_s=nan: must be a finite number > 0"),
        (dict(control_rate_hz=300.0), "control_rate_hz=300.0: must divide the physics rate 1000 Hz"),
        (dict(control_rate_hz=250.0), "control_rate_hz=250.0: the sampled loop of the paper's LQR is unstable at "
         "this rate (spectral radius 1.488); the slowest stable rate dividing 1000 Hz is 333.3 Hz"),
        (dict(airframe=PAPER.replace(motor_tau_s=1e-4)),
         "motor_tau_s=0.0001: must be 0 (instant motors) or >= the step"),
        (dict(record_rate_hz=300.0), "record_rate_hz=300.0: must divide the control rate 1000 Hz"),
        (dict(altitude_m=0.21), "altitude_m=0.21: must be above 0.256 m: below that, the start state"),
        # 1e9 + 2 samples x (pose 7 + velocity 6 + two rotor series 2 x 6 + paper state 12 floats, 1 flag byte)
        (dict(duration_s=1e6, max_record_bytes=2**30), f"duration_s=1000000.0: the record would need "
         f"{(10**9 + 2) * (8 * (7 + 6 + 12 + 12) + 1) / 2**30:.3g} GiB, over the limit of 1 GiB (max_record_bytes); "
         "record less often (record_rate_hz) or fly shorter"),
    ],
)  # fmt: skip
def test_config_errors(kw, msg):
    """One message per field, naming it, its value and its real range."""
    with pytest.raises(FlightConfigError) as e:
        FlightConfig(**kw).validate()
    assert str(e.value).startswith(msg)


def test_defaults_that_do_not_apply_are_not_checked():
    """A healthy flight shorter than the default kill time (2 s) flies, measured from the start."""
    cfg = FlightConfig(duration_s=1.0)
    cfg.validate()
    assert cfg.reference_s == 0.0 and verdict(fly(cfg)) == "recovered"


def test_sampled_loop_stability_matches_mujoco():
    """The ZOH analysis (analysis.sampling) says 333 Hz is stable and 250 Hz is not; MuJoCo agrees."""
    from hexfail_mj.analysis.lqr import design_lqr
    from hexfail_mj.analysis.sampling import sampled_spectral_radius

    K = design_lqr(p=PAPER).K
    assert sampled_spectral_radius(K, PAPER, 1000 / 3) < 1 < sampled_spectral_radius(K, PAPER, 250)
    assert verdict(fly(FlightConfig(control_rate_hz=1000 / 3, duration_s=4.0))) == "recovered"
    unstable = FlightConfig(control_rate_hz=250.0, duration_s=4.0, allow_unstable=True)  # fly it to show why
    assert fly(unstable).end_reason == "attitude_lost"


def test_sampled_loop_of_a_period_too_long_for_a_float():
    """Slower, the loop's growth over a period, |Phi - Gamma K| ~ e^(|s| T), grows without bound (1 Hz: 2.9e3);
    at 1e-38 Hz (a period of 1e38 s) it exceeds a float: the spectral radius is infinite, and the actuator-aware
    design refuses that rate with its own error (no NaN reaches an eigenvalue or Riccati solver)."""
    from hexfail_mj.analysis.actuator_lqr import design_actuator_lqr
    from hexfail_mj.analysis.lqr import NotStabilizableError, design_lqr
    from hexfail_mj.analysis.sampling import sampled_spectral_radius

    K = design_lqr(p=PAPER).K
    radii = [sampled_spectral_radius(K, PAPER, r) for r in (1.0, 1e-3, 1e-38)]
    assert 1 < radii[0] < radii[1] < np.inf and radii[2] == np.inf
    with pytest.raises(NotStabilizableError, match="no sampled design at 1e-05 Hz"):
        design_actuator_lqr(PAPER, 1e-5)


def test_record_rate_keeps_the_metrics(case5_4s):
    """Recording at 50 Hz keeps 1 sample in 20; the metrics, reduced at the control rate in the loop, are the same."""
    full = case5_4s
    thin = fly(FlightConfig(failed=(1, 3, 5), duration_s=4.0, record_rate_hz=50.0))
    assert len(thin.t_s) == 201 and thin.t_s[1] == pytest.approx(0.02)
    np.testing.assert_array_equal(thin.x, full.x[::20])
    assert flight_metrics(thin) == flight_metrics(full)


def test_loop_reduction_equals_the_record_reduced():
    """The metrics the loop reduced equal the record reduced afterwards (core.reduce.reduce_samples)."""
    from hexfail_mj.core.reduce import new_accumulators, reduce_samples, reduction_windows

    rec = fly(FlightConfig(failed=(1, 3), duration_s=5.0))
    after = rec.t_s >= rec.config.reference_s - 1e-9
    acc = new_accumulators(1)[0]
    reduce_samples(rec.t_s[after], np.ascontiguousarray(rec.x[after]), np.ascontiguousarray(rec.omega[after]),
                   rec.saturated[after], rec.setpoint, *reduction_windows(2.0, 5.0), acc)  # fmt: skip
    np.testing.assert_allclose(acc, rec.acc, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "failed,msg",
    [((0,), "motor 0 does not exist"), ((7,), "motor 7 does not exist"), ((2, 2), "motor 2 given twice"),
     ((1.0,), "integers 1..6")],
)  # fmt: skip
def test_motor_numbers_are_the_papers(failed, msg):
    """FlightConfig speaks motor numbers 1..6 (Eq 12-14): 0 and 7 do not exist, a repeat is refused."""
    with pytest.raises(MotorNumberError, match=msg):
        FlightConfig(failed=failed)


def test_failed_motors_are_the_numbered_ones():
    """FlightConfig(failed=(1, 3, 5)) kills MuJoCo's actuators rotor1, rotor3 and rotor5 (the MJCF names)."""
    model = load_model()
    fly(FlightConfig(failed=(1, 3, 5), at_s=0.1, duration_s=0.2), model=model)
    dead = [model.actuator(i).name for i in range(model.nu) if model.actuator_ctrlrange[i, 1] == 0.0]
    assert dead == ["rotor1", "rotor3", "rotor5"]
    assert FlightConfig(failed=(5, 1, 3)).failed == (1, 3, 5)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "rotor6") >= 0


def test_six_failed_motors_fly_and_fall():
    rec = fly(FlightConfig(failed=tuple(range(1, 7)), duration_s=4.0))
    assert rec.end_reason == "ground_contact" and verdict(rec) == "lost"


def test_ppnnpn_recovers_a_single_failure():
    """Du et al.'s PPNNPN layout keeps full control after motor 1 fails (analysis:
    "full"); MuJoCo flies it back to its point and heading."""
    from hexfail_mj.analysis.airframe import PAPER_PPNNPN

    rec = fly(FlightConfig(failed=(1,), airframe=PAPER_PPNNPN, duration_s=8.0))
    assert verdict(rec) == "recovered"
    assert flight_metrics(rec)["final_position_error_m"] < 0.01


def test_healthy_and_failed_flights_are_measured_over_the_same_window(p):
    """Both from the kill time (2 s): the healthy flight's 4 deg start tilt is reported as the state
    before the window, not as its max tilt; the state at the kill is the same for both (same start)."""
    healthy = flight_metrics(fly(FlightConfig(duration_s=6.0)))
    failed = flight_metrics(fly(FlightConfig(failed=(1, 3, 5), duration_s=6.0)))
    assert healthy["max_tilt_deg"] < 1.0 and healthy["kill_tilt_deg"] < 1.0
    assert healthy["kill_position_error_m"] == pytest.approx(failed["kill_position_error_m"], rel=1e-12)
    assert healthy["max_position_error_m"] < 1e-3  # the start offset decays: no deviation is caused


def test_a_drifting_heading_is_not_recovered():
    """A heading that ends within 3 deg, turning slower than 0.05 rad/s, but moved 2 deg over the tail
    (drifting through the band) is yaw_sacrificed; the same one settled is recovered."""
    import math

    from hexfail_mj.results.metrics import verdict_of

    held = {"final_position_error_m": 0.01, "max_position_error_m": 0.01, "final_yaw_rate_rad_s": 0.01,
            "tail_heading_error_rad": math.radians(2.0), "tail_heading_change_rad": math.radians(0.2),
            "tail_s": 2.0, "tail_heading_growth_rad": math.radians(0.2)}  # fmt: skip
    drifting = dict(held, tail_heading_change_rad=math.radians(2.0))
    assert verdict_of(held, "duration") == "recovered"
    assert verdict_of(drifting, "duration") == "yaw_sacrificed"
    assert verdict_of(dict(held, tail_heading_error_rad=math.radians(4.0)), "duration") == "yaw_sacrificed"
    # a short tail: 0.4 deg in 0.5 s away from the setpoint is a 0.8 deg/s drift (motor 1's), not settled;
    # the same 0.4 deg toward the setpoint is a heading still converging
    short = dict(held, tail_s=0.5, tail_heading_change_rad=math.radians(0.4))
    assert verdict_of(dict(short, tail_heading_growth_rad=math.radians(0.4)), "duration") == "yaw_sacrificed"
    assert verdict_of(dict(short, tail_heading_growth_rad=-math.radians(0.4)), "duration") == "recovered"


def test_short_flights_judge_a_yaw_drift_as_ten_second_ones_do():
    """Motor 1 drifts at 0.8 deg/s (yaw uncontrollable): yaw_sacrificed over 4 s as over 10 s, where the
    1-deg-across-the-tail rule alone passed the 4-s flight (its 0.5-s tail moved 0.4 deg)."""
    from hexfail_mj.results.metrics import verdict

    assert [verdict(fly(FlightConfig(failed=(1,), duration_s=T))) for T in (10.0, 4.0)] == ["yaw_sacrificed"] * 2
    assert verdict(fly(FlightConfig(duration_s=4.0))) == "recovered"


def test_a_given_gain_is_checked_too(p):
    """fly(cfg, K) refuses a gain whose sampled loop diverges at the control rate (here -K destabilises
    every mode the LQR damps); validate() can only check the default LQR."""
    from hexfail_mj.analysis.lqr import design_lqr

    K = design_lqr(p=p).K
    with pytest.raises(FlightConfigError, match="the sampled loop of this gain is unstable at 1000 Hz"):
        fly(FlightConfig(duration_s=0.5), K=-K)
    assert verdict(fly(FlightConfig(duration_s=3.0), K=K)) == "recovered"
