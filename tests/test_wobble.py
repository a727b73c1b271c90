"""Spin and wobble: the realistic profile, the EOM with motors against MuJoCo, the critical spin rate."""

import json
from pathlib import Path

import numpy as np
import pytest

from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.analysis.profiles import (
    PAPER,
    PROFILES,
    REALISTIC,
    YAW_DAMPING_ESTIMATE,
    profile,
    rotor_estimate,
)
from hexfail_mj.analysis.rotor_dynamics import critical_spin_rate, min_motor_tau_s
from hexfail_mj.analysis.simulate import PAPER_X0, simulate_lagged, simulate_nonlinear
from hexfail_mj.fly import main as fly_main
from hexfail_mj.results.metrics import tilt_deg, verdict
from hexfail_mj.sim.flight import FlightConfig, fly


def test_realistic_profile_is_the_documented_estimate():
    """The realistic profile is Table 1 with J_r and the motor lag of rotor_estimate() (RotorS Firefly scaled
    to Table 1's b: D^4 for the thrust factor, D^5 for the inertia, D for the time constant), nothing else."""
    est = rotor_estimate()
    s = (2.98e-5 / 8.54858e-6) ** 0.25
    assert est["scale"] == pytest.approx(s) and est["diameter_m"] == pytest.approx(0.2 * s)
    assert est["J_r"] == pytest.approx(0.005 * 0.2**2 / 12 * s**5)
    assert est["motor_tau_s"] == pytest.approx(0.01875 * s)
    assert REALISTIC.J_r == pytest.approx(est["J_r"], rel=0.01)
    assert REALISTIC.motor_tau_s == pytest.approx(est["motor_tau_s"], rel=0.02)
    assert REALISTIC == PAPER.replace(J_r=8.0e-5, motor_tau_s=0.026, yaw_damping=YAW_DAMPING_ESTIMATE)
    assert profile("paper") == PAPER and set(PROFILES) == {"paper", "realistic"}
    with pytest.raises(ValueError, match="profile 'x': choose one of paper, realistic"):
        profile("x")
    root = Path(__file__).resolve().parents[1]
    method = (root / "docs" / "method.md").read_text()
    rotors = (root / "docs" / "findings" / "realistic-rotors.md").read_text()
    J_text = f"{REALISTIC.J_r:.1e}".replace("e-0", "e-")  # 8.0e-5, as the docs write it
    assert f"profile {J_text}" in method and f"profile {REALISTIC.motor_tau_s * 1e3:g} ms" in method
    assert f"J_r = {J_text} kg·m² and a {REALISTIC.motor_tau_s * 1e3:g} ms motor time constant" in rotors


def test_profile_paper_reproduces_todays_trajectories(p):
    """--profile paper is the default flight exactly; with J_r = 0 switching the Eq 15/16 terms off changes
    no bit of the EOM trajectory (the terms are multiplied out, not re-derived)."""
    a = fly(FlightConfig(failed=(1, 3, 5), duration_s=3.0))
    b = fly(FlightConfig(failed=(1, 3, 5), duration_s=3.0, airframe=profile("paper")))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.omega, b.omega)
    c = make_controller((0, 2), p)
    kw = dict(t_end_s=2.0, rtol=1e-8, atol=1e-10, n_points=21)
    ref = simulate_nonlinear(c, p, **kw)
    off = simulate_nonlinear(c, p, gyroscopic=False, counter_torque=False, **kw)
    assert np.array_equal(ref.x, off.x)


def _wobble(t, x, z_set):
    tilt = tilt_deg(x)
    return np.sqrt(np.mean(tilt**2)), np.mean(z_set - x[:, 2])


def test_eom_and_mujoco_agree_on_the_wobble_realistic_case5():
    """Realistic profile, Case 5, failure at t = 0 from the Section 5.1 offset, 5 s: the EOM with
    first-order motors (A1-A12, Eq 15-16) and MuJoCo (RK4) agree on the RMS tilt and the mean altitude
    offset within 10 %."""
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.0, duration_s=5.0, airframe=REALISTIC, integrator="rk4"))
    c = make_controller((0, 2, 4), REALISTIC, setpoint=(0, 0, -2.0, 0))
    eom = simulate_lagged(c, REALISTIC, PAPER_X0, 5.0, n_points=5001)
    tilt_m, dz_m = _wobble(rec.t_s, rec.x, -2.0)
    tilt_e, dz_e = _wobble(eom.t_s, eom.x, -2.0)
    assert tilt_m > 0.3 and abs(dz_m) > 0.01  # there is something to agree on: the offset's decay, the sag
    assert tilt_e == pytest.approx(tilt_m, rel=0.1)
    assert dz_e == pytest.approx(dz_m, rel=0.1)


def test_spin_up_wobbles_apart_at_the_critical_spin_rate():
    """Realistic rotors without yaw damping, Case 5: the yaw-released trim spins the vehicle up; the attitude
    loop (frozen-r linearisation) turns unstable at |r| ~ 94 rad/s, and the MuJoCo flight starts to wobble
    (tilt above 1 deg) once |r| has passed it, then is lost; a 10 s flight never gets there."""
    undamped = REALISTIC.replace(yaw_damping=0.0)
    r_c = critical_spin_rate(undamped, (0, 2, 4))
    assert 80 < r_c < 110
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.0, duration_s=30.0, airframe=undamped, record_rate_hz=100))
    assert rec.end_reason == "attitude_lost"
    tilt = tilt_deg(rec.x)
    onset = np.flatnonzero((rec.t_s > 3.0) & (tilt > 1.0))[0]
    assert abs(rec.x[onset, 11]) > r_c
    assert np.all(tilt[(rec.t_s > 5.0) & (np.abs(rec.x[:, 11]) < r_c)] < 0.05)  # flat until then


def test_yaw_damping_keeps_the_realistic_spin_below_the_critical_rate():
    """The realistic profile (with its yaw damping), Case 5, 25 s: the spin settles at the relaxed-hover rate
    M_psi / C (the residual yaw torque of the yaw-released trim over the damping, Mueller & D'Andrea 2014),
    far below the critical spin rate, and the position is held."""
    rec = fly(FlightConfig(failed=(1, 3, 5), duration_s=25.0, airframe=REALISTIC, record_rate_hz=100))
    steady = make_controller((0, 2, 4), REALISTIC).trim.residual_yaw_torque / REALISTIC.yaw_damping
    assert rec.end_reason == "duration" and verdict(rec) == "yaw_sacrificed"
    assert rec.x[-1, 11] == pytest.approx(steady, rel=0.05)
    assert abs(rec.x[-1, 11]) < critical_spin_rate(REALISTIC, (0, 2, 4)) / 10


def test_lower_motor_lag_raises_the_critical_spin_rate():
    """The wobble is the motor lag's: the critical spin rate falls as tau grows (Table 1, J_r = 0)."""
    rates = [critical_spin_rate(PAPER.replace(motor_tau_s=t), (0, 2, 4)) for t in (0.01, 0.02, 0.05)]
    assert rates[0] > rates[1] > rates[2] > 0


def test_fly_profile_in_json(capsys):
    assert fly_main(["--fail", "1,3,5", "--duration", "3", "--no-video", "--json", "--profile", "realistic"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["profile"] == "realistic"
    assert out["params_differing_from_table1"] == {"J_r": 8e-05, "motor_tau_s": 0.026, "yaw_damping": 0.016}
    assert out["min_motor_tau_s"] == pytest.approx(min_motor_tau_s(REALISTIC)) and out["min_motor_tau_s"] > 0.026
    assert fly_main(["--duration", "2", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["profile"] == "paper" and out["params_differing_from_table1"] == {}
    assert out["min_motor_tau_s"] is None
    argv = ["--duration", "2", "--no-video", "--json", "--profile", "realistic", "--motor-tau", "0.05"]
    assert fly_main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["profile"] == "custom" and out["params_differing_from_table1"]["motor_tau_s"] == 0.05


def test_fly_bad_profile(capsys):
    assert fly_main(["--profile", "real", "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "--profile" in err and "realistic" in err and len(err.strip().splitlines()) == 1


def test_reproduce_sweep_writes_figures_and_table(tmp_path, capsys):
    from hexfail_mj.reproduce import _sweep

    _sweep(tmp_path, J_r_grid=(0.0, 1e-4), tau_grid=(0.03,), duration_s=4.0)
    assert (tmp_path / "wobble_case3.png").stat().st_size > 10_000
    assert (tmp_path / "wobble_case5.png").stat().st_size > 10_000
    rows = (tmp_path / "wobble.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 * 2  # header; 2 J_r x 2 cases x (MuJoCo, EOM)
    # a line on stderr per grid point, terminal or not (issue 19, item 9: the sweep was silent for minutes)
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("python -m hexfail_mj.reproduce: wobble sweep: 2 grid points")
    assert [e.split(" done")[0].split(": ")[-1] for e in err[1:]] == ["1 of 2 grid points", "2 of 2 grid points"]
    import matplotlib.image

    assert matplotlib.image.imread(tmp_path / "wobble_case3.png").shape[:2] == (820, 1300)  # was 414 x 1980


@pytest.mark.parametrize("J_r", [8e-5, 2e-4])
def test_healthy_yaw_loop_holds_above_the_counter_torque_limit(J_r):
    """Eq 16 with motor lag: the healthy yaw loop's fast pole (J_r K_r/(2 d Omega I_zz) + 1)/tau must stay
    under 2/T at 1 kHz. MuJoCo holds the healthy hover 10 % above that motor lag, and 10 % below it
    limit-cycles with clipped rotor commands and climbs metres (the z loop has no integral action)."""
    tau = min_motor_tau_s(PAPER.replace(J_r=J_r))
    held = fly(FlightConfig(duration_s=10.0, airframe=PAPER.replace(J_r=J_r, motor_tau_s=1.1 * tau)))
    climbs = fly(FlightConfig(duration_s=10.0, airframe=PAPER.replace(J_r=J_r, motor_tau_s=0.9 * tau)))
    assert np.abs(held.x[-1, 0:3] - held.setpoint[0:3]).max() < 0.01 and not held.saturated[-1000:].any()
    assert held.setpoint[2] - climbs.x[-1, 2] > 2.0 and climbs.saturated[-1000:].mean() > 0.1


def test_campaign_flies_the_realistic_profile(tmp_path, capsys):
    """campaign --profile realistic: the JSON names the profile, and a batch run equals the single flight
    with the same parameters (the healthy yaw limit cycle and Case 5 included)."""
    from test_campaign import _assert_batch_equals_fly

    from hexfail_mj import campaign
    from hexfail_mj.sim.campaign import CampaignConfig

    argv = ["--fail", "1,3,5", "--runs", "2", "--duration", "3", "--profile", "realistic", "--out", str(tmp_path)]
    assert campaign.main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["profile"] == "realistic"
    assert out["params_differing_from_table1"] == {"J_r": 8e-05, "motor_tau_s": 0.026, "yaw_damping": 0.016}
    _assert_batch_equals_fly(CampaignConfig(sets=((), (1, 3, 5)), runs=1, seed=2, duration_s=3.0), REALISTIC)


def test_realistic_video_has_its_own_default_name(tmp_path, monkeypatch):
    """The two profiles' videos of a failure sit side by side: fail-1-3-5.mp4 and fail-1-3-5-realistic.mp4."""
    from hexfail_mj.fly import _parse

    monkeypatch.chdir(tmp_path)
    assert str(_parse(["--fail", "1,3,5"])[2]) == "videos/fail-1-3-5.mp4"
    assert str(_parse(["--fail", "1,3,5", "--profile", "realistic"])[2]) == "videos/fail-1-3-5-realistic.mp4"


def test_compare_flies_every_controller_on_the_profile(tmp_path, capsys):
    """compare --profile realistic: the scenario names the profile, the files carry it, and the paper's
    controller flies the realistic flight fly flies."""
    from hexfail_mj.compare import main as compare_main

    argv = ["--fail", "1,3,5", "--controllers", "paper,none", "--duration", "3", "--profile", "realistic"]
    assert compare_main(argv + ["--no-video", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"]["profile"] == "realistic" and doc["plot"].endswith("fail-1-3-5-realistic.png")
    paper = doc["controllers"][0]["metrics"]
    rec = fly(FlightConfig(failed=(1, 3, 5), duration_s=3.0, airframe=REALISTIC))
    from hexfail_mj.results.metrics import flight_metrics

    assert paper["max_tilt_deg"] == pytest.approx(flight_metrics(rec)["max_tilt_deg"], rel=1e-9)
