"""Partial, stuck and sequential failures, the detection models and the --fail grammar."""

import json
import os

import numpy as np
import pytest

from hexfail_mj.analysis.failures import Failure, FailureSpecError, format_failures, parse_detector, parse_failures
from hexfail_mj.analysis.trim import find_trim
from hexfail_mj.fly import main
from hexfail_mj.results.metrics import flight_metrics, verdict
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, fly


def test_grammar():
    """Each form of the issue, and the normalised kinds (0 is a total loss; stuck has effectiveness 1)."""
    assert parse_failures("1,3,5", at_s=2.0) == tuple(Failure(m, 2.0) for m in (1, 3, 5))
    assert parse_failures("2:0.6") == (Failure(2, 2.0, "partial", 0.6),)
    assert parse_failures("4:stuck", at_s=1.0) == (Failure(4, 1.0, "stuck", 1.0),)
    assert parse_failures("4@5.5,1@2.0") == (Failure(1, 2.0), Failure(4, 5.5))
    assert parse_failures("1@2:0.5,3@4") == (Failure(1, 2.0, "partial", 0.5), Failure(3, 4.0))
    assert parse_failures("2:0")[0].kind == "total"
    assert parse_failures("none") == () == parse_failures("")
    spec = "1@2:0.5,3@4,4@5:stuck"
    assert format_failures(parse_failures(spec)) == spec
    assert parse_detector("oracle") == ("oracle", 0.0) and parse_detector("oracle:0.02") == ("oracle", 0.02)
    assert parse_detector("residual") == ("residual", 0.0) and parse_detector("none") == ("none", 0.0)
    with pytest.raises(FailureSpecError, match="only oracle takes a delay"):
        parse_detector("residual:0.1")


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--fail", "2:1.5"], "--fail '2:1.5': effectiveness 1.5 must be in [0, 1) (0 total loss, 0.6 keeps 60 %)"),
        (["--fail", "2:-1"], "--fail '2:-1': effectiveness -1 must be in [0, 1) (0 total loss, 0.6 keeps 60 %)"),
        (["--fail", "1@-3"], "--fail '1@-3': time -3 s must be >= 0"),
        (["--fail", "1@2@3"], "--fail '1@2@3': one '@TIME' at most (MOTOR[@TIME][:ETA|:stuck])"),
        (["--fail", "2:stuck:0.5"], "--fail '2:stuck:0.5': one ':' at most (MOTOR[@TIME][:ETA|:stuck])"),
        (["--fail", "1@2,1@3"], "--fail '1@2,1@3': motor 1 given twice"),
        (["--fail", "2:x"], "--fail '2:x': effectiveness 'x' is not a number"),
        (["--fail", "1@20"], "--fail 1@20: every failure must lie within the flight: time <= 9.998 s"),
        (["--detect", "oracle:-1"], "--detect 'oracle:-1': delay -1 must be a finite number >= 0 s"),
        (["--detect", "kalman"], "--detect 'kalman': choose oracle[:DELAY_S], residual or none"),
        (["--detect", "none", "--detect-delay", "0.1"], "--detect-delay is the oracle's delay"),
    ],
)
def test_bad_specs_one_line_exit_2(tmp_path, capsys, argv, msg):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main(argv + ["--no-video"]) == 2
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert msg in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_config_forms_agree():
    """FlightConfig(failed=, at_s=) is the total-loss spelling of failures=; a spec string parses; the
    oracle's delay can be given either way; contradictions are refused."""
    a = FlightConfig(failed=(1, 3, 5), at_s=1.5)
    b = FlightConfig(failures="1,3,5", at_s=1.5)
    assert a.failure_list == b.failure_list == tuple(Failure(m, 1.5) for m in (1, 3, 5))
    c = FlightConfig(failures="4@5,1@2")
    assert c.failed == (1, 4) and c.at_s == 2.0
    assert FlightConfig(detect="oracle:0.03").detect_delay_s == 0.03
    with pytest.raises(FlightConfigError, match="failed="):
        FlightConfig(failed=(2,), failures="1@2")
    with pytest.raises(FlightConfigError, match="detect="):
        FlightConfig(detect="oracle:0.1", detect_delay_s=0.2)


def test_total_loss_spec_flies_todays_trajectory():
    """A total loss given as a spec flies exactly the trajectory of FlightConfig(failed=...)."""
    a = fly(FlightConfig(failed=(1,), at_s=1.0, duration_s=2.0, detect_delay_s=0.01))
    b = fly(FlightConfig(failures="1@1", duration_s=2.0, detect="oracle:0.01"))
    np.testing.assert_array_equal(a.x, b.x)
    assert a.events == b.events and a.detections == b.detections


def _plan_after(rec, t_s):
    """The 'switch' event's detail at t_s."""
    return [d for t, name, d in rec.events if name == "switch" and abs(t - t_s) < 1e-9]


def test_sequential_1_then_4_is_case_1_then_case_2(capsys):
    """--fail 1@2,4@5: the oracle re-plans at 2 s for Case 1 (balanced trim, Eq 40, motor 4 forced off)
    and at 5 s for Case 2 (the same trim: the motor that dies was already off); position held, heading
    sacrificed."""
    assert main(["--fail", "1@2,4@5", "--duration", "8", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "yaw_sacrificed"
    assert out["metrics"]["final_position_error_m"] < 0.01
    assert out["failures"] == [
        {"motor": 1, "t_s": 2.0, "kind": "total", "effectiveness": 0.0},
        {"motor": 4, "t_s": 5.0, "kind": "total", "effectiveness": 0.0},
    ]
    assert [(d["t_s"], d["motors"], d["delay_s"]) for d in out["detections"]] == [(2.0, [1], 0.0), (5.0, [4], 0.0)]
    rec = fly(FlightConfig(failures="1@2,4@5", duration_s=8.0))
    assert _plan_after(rec, 2.0) == _plan_after(rec, 5.0) == ["balanced trim, eq40"]
    case1 = find_trim((0,), rec.config.airframe)
    assert list(rec.active_rotors_after) == list(case1.active)  # motors 2, 3, 5, 6 spin: Case 2's trim


def test_sequential_1_then_3_replans_case_1_to_case_3():
    """--fail 1@2,3@5: Case 1's balanced trim until 5 s, then Case 3's yaw-released one (0, 562, 0, 398,
    398, 398 rad/s; README): the heading spins up, the position is held."""
    rec = fly(FlightConfig(failures="1@2,3@5", duration_s=8.0))
    m = flight_metrics(rec)
    assert _plan_after(rec, 2.0) == ["balanced trim, eq40"] and _plan_after(rec, 5.0) == ["released trim, eq40"]
    assert verdict(rec, m) == "yaw_sacrificed" and m["final_position_error_m"] < 0.01
    assert abs(m["final_yaw_rate_rad_s"]) > 5 and m["yaw_rate_growing"]
    case3 = find_trim((0, 2), rec.config.airframe)
    k = np.searchsorted(rec.t_s, 7.9)
    np.testing.assert_allclose(rec.omega_cmd[k][[0, 2]], 0.0)  # the dead motors are not commanded
    assert list(rec.active_rotors_after) == list(case3.active)


def test_no_detection_is_lost_where_the_oracle_holds():
    """--detect none: the healthy allocation keeps commanding motors 1, 3, 5 and the vehicle falls; the
    oracle's re-plan (Case 5) holds position."""
    lost = fly(FlightConfig(failed=(1, 3, 5), duration_s=5.0, detect="none"))
    held = fly(FlightConfig(failed=(1, 3, 5), duration_s=5.0, detect="oracle"))
    assert verdict(lost) == "lost" and lost.detections == ()
    assert verdict(held) == "yaw_sacrificed" and flight_metrics(held)["final_position_error_m"] < 0.01
    np.testing.assert_allclose(lost.omega_cmd[-1][[0, 2, 4]] > 0, True)  # still commanded


def test_partial_loss_with_the_oracle_is_replanned_with_eta():
    """Motor 2 at 60 %: the oracle's plan trims with the reduced column (R_a = diag(1, 0.6, 1, ...),
    Eq 31): the produced thrusts eta b Omega^2 hover, and the flight recovers."""
    rec = fly(FlightConfig(failures="2:0.6", duration_s=6.0))
    p = rec.config.airframe
    assert verdict(rec) == "recovered"
    assert rec.detections[0]["effectiveness"] == [0.6] and rec.detections[0]["kinds"] == ["partial"]
    eta = np.array([1, 0.6, 1, 1, 1, 1.0])
    trim = find_trim((), p, effectiveness=eta)
    mixer = p.mixer()
    np.testing.assert_allclose(mixer @ (eta * trim.omega_sq), [p.weight, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(rec.omega[-1], trim.omega, rtol=1e-3)


def test_stuck_motor_holds_its_speed():
    """Motor 4 stuck at 2 s: it keeps the speed it had, whatever is commanded; the oracle's plan trims
    the others around its fixed wrench."""
    rec = fly(FlightConfig(failures="4:stuck", duration_s=5.0, x0=(0.3, 0, 0.2, 0.05, -0.05, 0.1) + (0,) * 6))
    k = np.searchsorted(rec.t_s, 2.0)
    assert np.ptp(rec.omega[k:, 3]) == 0.0 and np.ptp(rec.omega[:k, 3]) > 0
    assert verdict(rec) == "recovered"


@pytest.mark.parametrize("layout", ["paper", "paper-ppnnpn"])
def test_residual_finds_every_single_total_failure_within_0_1_s(layout):
    """The residual detector names the failed motor within 0.1 s of flight time, for each motor of
    both layouts, and reports a total loss (eta 0)."""
    for m in range(1, 7):
        rec = fly(FlightConfig(failures=f"{m}@1.0", duration_s=1.3, detect="residual", airframe=layout))
        assert len(rec.detections) == 1, (layout, m, rec.detections)
        d = rec.detections[0]
        assert d["motors"] == [m] and d["effectiveness"] == [0.0] and 0 < d["delay_s"] <= 0.1, (layout, m, d)


def test_residual_with_a_20_ms_motor_lag():
    """With first-order motors (tau = 20 ms) the detector (which models the lag) still names a single total
    loss, later than without lag: 74 ms against 39 ms (docs/method.md)."""
    from hexfail_mj.analysis.airframe import PAPER

    lagged = fly(
        FlightConfig(failures="1@1.0", duration_s=1.3, detect="residual", airframe=PAPER.replace(motor_tau_s=0.02))
    )
    plain = fly(FlightConfig(failures="1@1.0", duration_s=1.3, detect="residual"))
    (d,), (d0,) = lagged.detections, plain.detections
    assert d["motors"] == [1] and d["effectiveness"] == [0.0]
    assert d["delay_s"] == pytest.approx(0.074, abs=0.0015) and d0["delay_s"] == pytest.approx(0.039, abs=0.0015)


@pytest.mark.parametrize("motor", [2, 5])
def test_residual_estimates_a_half_loss_within_0_1(motor):
    """A 50 % loss: found, the right motor, eta within +-0.1 of 0.5; the flight then recovers."""
    rec = fly(FlightConfig(failures=f"{motor}@1.0:0.5", duration_s=4.0, detect="residual"))
    (d,) = rec.detections
    assert d["motors"] == [motor] and d["effectiveness"][0] == pytest.approx(0.5, abs=0.1)
    assert verdict(rec) == "recovered"


def test_residual_then_second_failure_replans_again():
    """Sequential failures under the residual detector: motor 1, then motor 3 (spinning in Case 1's
    trim), each found; the second re-plan from the then-current set gives Case 3's released trim.
    Motor 4 failing after motor 1 is not reported: Case 1's trim has it off, and a motor that is not
    spinning shows no residual (docs/method.md); nothing is lost by that."""
    rec = fly(FlightConfig(failures="1@1,3@2", duration_s=3.0, detect="residual"))
    assert [d["motors"] for d in rec.detections] == [[1], [3]]
    assert all(0 < d["delay_s"] <= 0.1 for d in rec.detections)
    assert [d for _, name, d in rec.events if name == "switch"] == ["balanced trim, eq40", "released trim, eq40"]
    rec = fly(FlightConfig(failures="1@1,4@2", duration_s=3.0, detect="residual"))
    assert [d["motors"] for d in rec.detections] == [[1]] and verdict(rec) == "yaw_sacrificed"


def test_residual_isolates_simultaneous_failures():
    """Cases 3 and 5 at once: the smallest set of mixer columns that explains the residual is the failed
    set ({1, 3}, {1, 3, 5}); the re-plan then holds position as the oracle's does."""
    for spec in ("1,3", "1,3,5"):
        rec = fly(FlightConfig(failures=spec, duration_s=3.0, detect="residual"))
        (d,) = rec.detections
        assert d["motors"] == [int(m) for m in spec.split(",")] and d["effectiveness"] == [0.0] * len(d["motors"])
        assert d["delay_s"] <= 0.1 and verdict(rec) == "yaw_sacrificed"


def test_no_false_alarm_in_50_healthy_campaign_runs(tmp_path, capsys):
    """50 healthy runs with the campaign's default perturbations (initial offset, kill window, body
    torque 1e-3 N m): the residual detector reports nothing; 20 runs of motor 1 failing: every one
    found, none missed."""
    from hexfail_mj import campaign

    argv = ["--fail", "none", "--runs", "50", "--duration", "3", "--detect", "residual", "--out", str(tmp_path / "a")]
    assert campaign.main(argv + ["--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["sets"]
    assert row["runs"] == 50 and row["false_alarms"] == 0 and row["recovered"] == 50
    argv = ["--fail", "1", "--runs", "20", "--duration", "3", "--detect", "residual", "--detect", "none"]
    assert campaign.main(argv + ["--out", str(tmp_path / "b"), "--json"]) == 0
    residual, none = json.loads(capsys.readouterr().out)["sets"]
    assert residual["detector"] == "residual" and residual["missed"] == 0 and residual["false_alarms"] == 0
    assert residual["detection_delay_s"]["p95"] <= 0.1 and residual["success_rate"] == 1.0
    assert none["detector"] == "none" and none["missed"] == 20 and none["lost"] == 20
    assert none["missed_runs"] == 20 and residual["missed_runs"] == 0
    # the printed tables fit in 100 columns (issue 19, item 9: the one table was 191 wide) and keep every
    # figure; campaign.csv has the missed runs beside the missed motors
    from hexfail_mj.results.campaign_report import table

    text = table([residual, none])
    assert max(len(line) for line in text.splitlines()) <= 100
    d = residual["detection_delay_s"]
    delay = f"{1000 * d['p50']:.0f}/{1000 * d['p95']:.0f}"
    assert [line for line in text.splitlines() if line.startswith("1 ")][-2:] == [
        f"1       residual     100%  {delay:>18}                 0/0             0",
        "1       none           0%                   -               20/20             0",
    ]
    head, res_line, none_line = (tmp_path / "b" / "campaign.csv").read_text().splitlines()
    cols = head.split(",")
    assert none_line.split(",")[cols.index("missed_runs")] == "20" and res_line.split(",")[cols.index("missed")] == "0"


def test_missed_detections_count_runs_and_motors():
    """A campaign row tells missed motors from missed runs (issue 19, item 9: "missed 40" counted the motors
    of 20 runs of a two-motor set): 2 runs of 1,2 never detected are 2 runs and 4 motors, and the table shows
    both."""
    from hexfail_mj.analysis.failures import total_failures
    from hexfail_mj.results.campaign_summary import _detection_stats

    class Run:
        failure_list = total_failures((1, 2), 1.0)

    row = _detection_stats("none", [Run(), Run()], [[], []])
    assert row["missed"] == 4 and row["missed_runs"] == 2


def test_campaign_draws_effectiveness_and_second_failure_times():
    """--effectiveness-range and --second-failure-window: each run's failures are partial with eta in the
    range, the second motor fails within the window after the first; the default draws are unchanged."""
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios

    base = CampaignConfig(sets=((1, 3),), runs=20, seed=2)
    cfg = CampaignConfig(sets=((1, 3),), runs=20, seed=2, effectiveness_range=(0.3, 0.9),
                         second_failure_window_s=(0.5, 1.5))  # fmt: skip
    assert cfg.kind == "partial"
    for s, s0 in zip(draw_scenarios(cfg), draw_scenarios(base), strict=True):
        first, second = s.failure_list
        assert s.at_s == s0.at_s and s.x0 == s0.x0 and s0.failures == ()
        assert first.t_s == s.at_s and 0.5 - 1e-9 <= second.t_s - first.t_s <= 1.5 + 1e-9
        assert all(f.kind == "partial" and 0.3 <= f.effectiveness <= 0.9 for f in (first, second))


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--fail", "1", "--detect", "bogus"], "--detect 'bogus': choose oracle[:DELAY_S], residual or none"),
        (["--fail", "1", "--effectiveness-range", "0.5,1.2"], "--effectiveness-range 0.5,1.2: must be 0 <= A <= B < 1"),
        (["--fail", "1", "--effectiveness-range", "x"], "--effectiveness-range 'x': expected two numbers A,B"),
        (["--fail", "1,3", "--second-failure-window", "2,9"], "--second-failure-window 2,9: must be 0 <= A <= B"),
        (["--fail", "1", "--kind", "stuck", "--effectiveness-range", "0.2,0.4"], "contradicts --kind stuck"),
    ],
)
def test_campaign_bad_failure_options(tmp_path, capsys, argv, msg):
    from hexfail_mj import campaign

    assert campaign.main(argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "spec,detect,T,tol", [("2@0:0.6", "oracle", 1.5, 1e-7), ("4@0:stuck", "oracle", 1.5, 1e-7),
                          ("1@0", "none", 0.8, 1e-5)]
)  # fmt: skip
def test_each_failure_kind_in_mujoco_matches_the_eom(p, spec, detect, T, tol):
    """The same event in MuJoCo (RK4, 1 ms) and in scipy's integration of A1-A12, flown by the same held
    controller from the Section 5.1 offset, agree to 1e-7 m over 1.5 s (as for total loss,
    tests/test_flight.py): a partial loss (thrust and torque x eta, the oracle's re-trim with R_a =
    diag(.., 0.6, ..)), a motor stuck at its hover speed (the re-trim around its fixed wrench), and a
    total loss the controller never learns of (the healthy allocation keeps commanding it)."""
    from hexfail_mj.analysis.controller import make_controller
    from hexfail_mj.analysis.simulate import PAPER_X0, simulate_nonlinear

    rec = fly(FlightConfig(failures=spec, duration_s=T, x0=tuple(PAPER_X0), integrator="rk4", detect=detect))
    assert rec.end_reason == "duration"
    (f,) = rec.failures
    healthy = make_controller((), p, setpoint=(0, 0, -2.0, 0))
    eta, stuck = np.ones(6), None
    if f.kind == "partial":
        eta[f.index] = f.effectiveness
        c = make_controller((), p, setpoint=(0, 0, -2.0, 0), effectiveness=eta)
    elif f.kind == "stuck":
        w = float(healthy.omega_r_bar[f.index] ** 2)  # the speed it had: the hover trim's
        stuck = {f.index: w}
        c = make_controller((f.index,), p, setpoint=(0, 0, -2.0, 0), stuck={f.index: w * w})
    else:
        eta[f.index] = 0.0
        c = healthy
    eom = simulate_nonlinear(c, p, PAPER_X0, T, control_rate_hz=1000, rtol=1e-12, atol=1e-13,
                             effectiveness=eta, stuck_omega=stuck)  # fmt: skip
    assert len(eom.t_s) == len(rec.t_s)
    np.testing.assert_allclose(rec.x[:, 0:3], eom.x[:, 0:3], atol=tol)
    np.testing.assert_allclose(rec.x[:, 6:], eom.x[:, 6:], atol=10 * tol)
    np.testing.assert_allclose(rec.omega, eom.omega, rtol=1e-6, atol=1e-4)  # rad/s, of ~400


def test_hud_shows_each_failure_and_detection_as_it_happens():
    """The video's HUD: sequential failures appear at their own times (a partial one with its
    effectiveness), each detection once the controller has made it; the rotors drawn red are those
    failed by then."""
    from hexfail_mj.viz.video import failed_by, hud_text

    rec = fly(FlightConfig(failures="2@0.5:0.5,4@1.0", duration_s=1.5, detect="residual"))
    d1, d2 = rec.detections
    assert "first failure at 0.50 s" in hud_text(rec, 0.2) and "controller: healthy (residual)" in hud_text(rec, 0.2)
    mid = hud_text(rec, d1["t_s"] + 0.001)
    assert "m2 50% 0.50 s" in mid and "m4" not in mid.splitlines()[1]
    assert f"found: m2 {d1['effectiveness'][0]:.2f} at {d1['t_s']:.2f} s" in mid
    end = hud_text(rec, 1.49)
    assert "m2 50% 0.50 s; m4 dead 1.00 s" in end and f"m4 0.00 at {d2['t_s']:.2f} s" in end
    assert failed_by(rec, 0.7) == {1} and failed_by(rec, 1.2) == {1, 3}
    none = fly(FlightConfig(failed=(1,), at_s=0.5, duration_s=1.0, detect="none"))
    assert "controller: healthy, never told" in hud_text(none, 0.9)


def test_batch_runs_with_new_failures_equal_single_flights():
    """Partial, stuck and sequential failures under the residual detector, flown on the Batch and by fly:
    the same detections, end reasons and metrics (one control step, one detector, one planner); and
    the Batch's results do not depend on the thread count."""
    from hexfail_mj.results.metrics import verdict_of
    from hexfail_mj.sim.batch import run_batch
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios

    cfg = CampaignConfig(sets=((2,), (1, 3)), runs=2, seed=5, duration_s=3.0, effectiveness_range=(0.3, 0.7),
                         second_failure_window_s=(0.2, 0.5))  # fmt: skip
    scen = draw_scenarios(cfg)
    scen.append(scen[0].__class__((4,), 1.0, scen[0].x0, failures=(Failure(4, 1.0, "stuck", 1.0),)))
    res = run_batch(scen, 3.0, threads=2, detect="residual", detect_delay_s=0.0)
    one = run_batch(scen, 3.0, threads=1, detect="residual", detect_delay_s=0.0)
    assert one.detections == res.detections and one.metrics == res.metrics
    assert sum(len(d) for d in res.detections) >= 4
    for i, s in enumerate(scen):
        rec = fly(FlightConfig(failures=s.failure_list, duration_s=3.0, x0=s.x0, detect="residual",
                               disturbance_torque_nm=s.torque_nm))  # fmt: skip
        m = flight_metrics(rec)
        assert list(rec.detections) == res.detections[i]
        assert res.reasons[i] == rec.end_reason and verdict_of(res.metrics[i], res.reasons[i]) == verdict(rec, m)
        for k, v in m.items():
            if v is None or isinstance(v, bool):
                assert res.metrics[i][k] == v
            else:
                assert res.metrics[i][k] == pytest.approx(v, rel=1e-6, abs=1e-9), (s, k)


def test_log_keeps_failures_and_detections(tmp_path):
    """An .npz log carries the failures and detections as the JSON has them."""
    from hexfail_mj.results.record_io import read_npz, write_log

    rec = fly(FlightConfig(failures="1@0.5:0.5", duration_s=1.0, detect="residual"))
    z = read_npz(write_log(rec, tmp_path / "r.npz"))
    assert json.loads(str(z["failures"])) == [f.as_dict() for f in rec.failures]
    assert json.loads(str(z["detections"])) == list(rec.detections) and len(rec.detections) == 1


def test_campaign_takes_the_fail_grammar(tmp_path, capsys):
    """campaign --fail accepts fly's specs (times after each run's drawn kill time), one row per spec,
    apart from the plain set of the same motor; a spec whose failures cannot happen within the flight
    is refused."""
    from hexfail_mj import campaign

    argv = ["--fail", "2:0.6", "--fail", "2", "--fail", "1,3@0.5", "--runs", "3", "--duration", "4"]
    assert campaign.main(argv + ["--detect", "residual", "--out", str(tmp_path), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["sets"]
    assert [(r.get("spec"), r["failed"]) for r in rows] == [("2@0:0.6", [2]), (None, [2]), ("1@0,3@0.5", [1, 3])]
    partial, total, sequential = rows
    assert partial["recovered"] == 3 and partial["missed"] == 0 and total["yaw_sacrificed"] == 3
    assert sequential["missed"] == 0 and sequential["lost"] == 0
    assert campaign.main(["--fail", "1@9", "--out", str(tmp_path / "o")]) == 2
    assert "--fail 1@9: its last failure (9 s after a kill at up to 2.5 s)" in capsys.readouterr().err


def test_detect_delay_is_the_oracles_delay(capsys):
    """--detect-delay D and --detect oracle:D fly the same flight; the detection comes D after the kill."""
    outs = []
    for argv in (["--detect-delay", "0.05"], ["--detect", "oracle:0.05"]):
        assert main(["--fail", "1", "--duration", "3", "--no-video", "--json"] + argv) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["metrics"] == outs[1]["metrics"]
    assert [(d["t_s"], d["delay_s"]) for d in outs[0]["detections"]] == [(2.05, 0.05)]


def test_px4_replans_at_each_detection_in_fly_and_in_campaigns():
    """PX4's allocation re-plans at each detection without the motors believed lost (CA_FAILURE_MODE = 1
    generalised): a sequential loss flies the simultaneous one's flight until the second failure, then the
    allocation without both; a partial loss, which PX4's allocation has no model of, keeps the healthy
    allocation (the flight never told of it). A campaign re-plans PX4 the same way (before, it refused
    partial, stuck and sequential losses and the residual detector for px4): run for run it is ``fly``'s
    flight. A total loss under PX4 reports the oracle's detection as the paper's does."""
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios, fly_shard

    seq = fly(FlightConfig(controller="px4", failures="1@0.3,3@0.5", duration_s=0.8))
    one = fly(FlightConfig(controller="px4", failed=(1,), at_s=0.3, duration_s=0.8))
    assert [(d["t_s"], d["motors"]) for d in seq.detections] == [(0.3, [1]), (0.5, [3])]
    assert [e[2] for e in seq.events if e[1] == "switch"] == [
        "PX4 allocation without motor(s) 1", "PX4 allocation without motor(s) 1,3"
    ]
    k = int(np.searchsorted(seq.t_s, 0.5))
    np.testing.assert_array_equal(seq.x[: k + 1], one.x[: k + 1])
    assert seq.omega_cmd[-1, [0, 2]].max() == 0.0 and one.omega_cmd[-1, 2] > 100.0  # motor 3 no longer commanded
    partial = fly(FlightConfig(controller="px4", failures="2:0.6", at_s=0.3, duration_s=0.8))
    untold = fly(FlightConfig(controller="px4", failures="2:0.6", at_s=0.3, duration_s=0.8, detect="none"))
    assert partial.detections[0]["kinds"] == ["partial"] and untold.detections == ()
    np.testing.assert_array_equal(partial.x, untold.x)
    cfg = CampaignConfig(sets=("1,3@0.3", "4:stuck"), runs=1, seed=4, duration_s=1.5, controller="px4",
                         detect=("oracle", "residual"), kill_window_s=(0.4, 0.6))  # fmt: skip
    scen = draw_scenarios(cfg)
    res = fly_shard(cfg, scen, threads=2)
    for i, s in enumerate(scen):
        rec = fly(FlightConfig(failed=s.failed, at_s=s.at_s, duration_s=cfg.duration_s, x0=s.x0, controller="px4",
                               disturbance_torque_nm=s.torque_nm, failures=s.failures, detect=s.detect or "oracle",
                               seed=s.seed))  # fmt: skip
        assert res.reasons[i] == rec.end_reason and res.detections[i] == list(rec.detections)
        np.testing.assert_array_equal(res.acc[i], rec.acc)
    # the oracle re-plans every run, the residual detector the sequential loss (a motor stuck near its hover
    # speed leaves no residual to find within the flight)
    assert [bool(d) for d in res.detections] == [True, True, True, False]
    rec = fly(FlightConfig(failed=(1,), duration_s=3.0, controller="px4", detect_delay_s=0.02))
    assert [(d["t_s"], d["motors"], d["delay_s"]) for d in rec.detections] == [(2.02, [1], 0.02)]


def test_detect_none_is_the_none_controller():
    """--detect none (the failure model) and --controller none (the baseline) fly the same flight for a
    total loss: the healthy allocation, never switched."""
    a = fly(FlightConfig(failed=(1,), at_s=0.5, duration_s=1.5, detect="none"))
    b = fly(FlightConfig(failed=(1,), at_s=0.5, duration_s=1.5, controller="none"))
    np.testing.assert_array_equal(a.x, b.x)
    assert a.detections == b.detections == ()


def test_resumed_campaign_keeps_the_detections(tmp_path, capsys):
    """A campaign's shards keep each run's detections: run again on the same --out, every shard is loaded,
    not flown, and the detection columns are the same."""
    from hexfail_mj import campaign

    argv = ["--fail", "1,3", "--runs", "4", "--duration", "3", "--detect", "residual", "--detect", "oracle:0.03",
            "--shard-size", "3", "--out", str(tmp_path), "--json"]  # fmt: skip
    assert campaign.main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert campaign.main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["shards"]["loaded"] == again["shards"]["total"] == 3 and again["shards"]["flown"] == 0
    keys = ("detector", "detection_delay_s", "missed", "false_alarms", "success_rate")
    assert [{k: r[k] for k in keys} for r in again["sets"]] == [{k: r[k] for k in keys} for r in first["sets"]]
    residual, oracle = first["sets"]
    assert residual["missed"] == 0 and oracle["detection_delay_s"] == {"p50": 0.03, "p95": 0.03}
