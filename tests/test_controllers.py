"""The controller interface: built-in paper / px4 / none in the compiled core, and a user's Python controller."""

import json
from pathlib import Path

import numpy as np
import pytest

from hexfail_mj.analysis.airframe import PAPER
from hexfail_mj.controllers import px4_effectiveness, px4_tables
from hexfail_mj.fly import main as fly_main
from hexfail_mj.results.metrics import flight_metrics, verdict
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, fly

#: Table 1's thrust factor b [N s^2], arm l [m] and drag factor d [N m s^2] (every rotor alike).
TABLE1_B, TABLE1_L, TABLE1_D = 2.98e-5, 0.5, 1.140e-7

USER = Path(__file__).parent / "user_controller.py"


def test_px4_effectiveness_is_the_paper_mixer():
    """PX4's effectiveness of the hexacopter is the paper's W-bar (Eq 24) per unit thrust fraction:
    rows (roll, pitch, yaw) = (M_phi, M_theta, M_psi) rows and thrust z = -T row, times omega_max^2."""
    p = PAPER
    B = px4_effectiveness(p)
    W = p.mixer() * p.omega_max**2
    np.testing.assert_allclose(B[[0, 1, 2, 5]], np.vstack([W[1], W[2], W[3], -W[0]]), rtol=1e-12, atol=1e-12)


def test_px4_tables_remove_the_failed_columns_keeping_the_healthy_scale():
    """CA_FAILURE_MODE = 1: a failed motor's mix row is zero, the normalisation that of the healthy vehicle;
    the healthy hover is 1/6 of the weight per motor, the failed one (motor 1 out) the paper's Case 1 trim
    (motor 4 off, Eq 24-29: the other four at m g / 4)."""
    p = PAPER
    t = px4_tables([(), (0,)], p)
    hover = t.mix[:, :, 5] * (-p.weight * t.scale[5])
    np.testing.assert_allclose(hover[0], p.weight / 6 / (TABLE1_B * p.omega_max**2), rtol=1e-12)
    np.testing.assert_array_equal(t.mix[1, 0], 0.0)
    np.testing.assert_allclose(hover[1], np.array([0, 1, 1, 0, 1, 1]) * p.weight / 4 / (TABLE1_B * p.omega_max**2),
                               atol=1e-12)  # fmt: skip


def test_px4_keeps_the_healthy_hover_and_none_never_switches():
    """Without a failure px4 flies close to the paper's healthy trajectory (same LQR and hover; PX4 maps
    the wrench linearly to thrusts, the paper linearly to Omega_r = Omega^(1/2), Figure 4) and recovers;
    none records no switch and loses a single failure that the paper holds."""
    base = dict(at_s=1.0, duration_s=3.0)
    paper = fly(FlightConfig(**base))
    px4 = fly(FlightConfig(controller="px4", **base))
    assert np.abs(px4.x[:, :3] - paper.x[:, :3]).max() < 0.02  # second-order terms of the 0.1 m offset
    assert 1e-6 < np.abs(px4.x - paper.x).max()  # a different law, not the same code
    assert verdict(px4) == "recovered"
    none = fly(FlightConfig(failed=(1,), controller="none", at_s=1.0, duration_s=6.0))
    assert [e[1] for e in none.events][:1] == ["kill"] and "switch" not in [e[1] for e in none.events]
    assert verdict(none) == "lost"
    assert verdict(fly(FlightConfig(failed=(1,), at_s=1.0, duration_s=6.0))) == "yaw_sacrificed"


def test_user_python_controller_from_a_file_flies_the_paper_trajectory():
    """tests/user_controller.py's numpy paper law, called from Python once per control step, flies the
    same flight as the compiled paper controller (to 1e-9 m), and is configured once per failure set."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("user_controller_probe", USER)
    cfg = dict(failed=(1, 3, 5), at_s=0.5, duration_s=1.5, detect_delay_s=0.02)
    ref = fly(FlightConfig(**cfg))
    rec = fly(FlightConfig(controller=f"{USER}:make", **cfg))
    np.testing.assert_allclose(rec.x, ref.x, atol=1e-9)
    np.testing.assert_allclose(rec.omega_cmd, ref.omega_cmd, rtol=1e-9, atol=1e-6)
    assert flight_metrics(rec)["max_position_error_m"] == pytest.approx(flight_metrics(ref)["max_position_error_m"])
    assert [e[1] for e in rec.events] == ["kill", "switch"]
    assert spec is not None


def test_fly_cli_controllers(tmp_path, capsys):
    assert fly_main(["--fail", "1", "--controller", "px4", "--no-video", "--json", "--duration", "3", "--at", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "px4" and out["px4_airmode"] == 0
    assert fly_main(["--controller", f"{USER}:make", "--no-video", "--json", "--duration", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "recovered"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--controller", "pid"], "--controller pid: must be one of paper, px4, none, indi or module:function"),
        (["--controller", "px4", "--px4-airmode", "3"], "--px4-airmode 3: must be 0, 1 or 2 (PX4's MC_AIRMODE)"),
        (["--controller", "no_such_module_x:make"], "--controller 'no_such_module_x:make': cannot import"),
        (["--controller", f"{USER}:nothing"], f"--controller '{USER}:nothing': '{USER}' has no function 'nothing'"),
        (["--controller", f"{USER}:broken"], f"--controller '{USER}:broken': command returned an array of shape (3,), "
                                             "expected 6 rotor speeds"),
    ],
)
def test_fly_cli_bad_controller(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert fly_main(argv + ["--no-video", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_flight_config_refuses_bad_controller():
    with pytest.raises(FlightConfigError, match="controller='lqr'"):
        FlightConfig(controller="lqr").validate()


@pytest.mark.parametrize("controller", ["px4", "none"])
def test_campaign_controller_equals_single_flight(controller):
    """campaign --controller flies the same compiled controller as fly: same verdicts and metrics per draw."""
    from hexfail_mj.sim.batch import run_batch
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios

    cfg = CampaignConfig(sets=((1,), (1, 3, 5)), runs=2, seed=4, duration_s=3.0, controller=controller)
    scen = draw_scenarios(cfg)
    res = run_batch(scen, cfg.duration_s, 2, detect_delay_s=cfg.detect_delay_s, controller=controller)
    for i, s in enumerate(scen):
        rec = fly(
            FlightConfig(failed=s.failed, at_s=s.at_s, duration_s=cfg.duration_s, x0=s.x0, controller=controller,
                         detect_delay_s=cfg.detect_delay_s, disturbance_torque_nm=s.torque_nm)
        )  # fmt: skip
        m = flight_metrics(rec)
        assert res.reasons[i] == rec.end_reason
        for key in ("max_position_error_m", "final_position_error_m", "max_tilt_deg", "final_yaw_rate_rad_s"):
            assert res.metrics[i][key] == pytest.approx(m[key], rel=1e-6, abs=1e-9), (controller, s.failed, key)


def test_campaign_cli_controller(tmp_path, capsys):
    from hexfail_mj.campaign import main as campaign_main

    out = tmp_path / "c"
    argv = ["--fail", "1", "--runs", "2", "--duration", "3", "--out", str(out), "--json", "--threads", "1"]
    assert campaign_main(argv + ["--controller", "px4"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["controller"] == "px4" and summary["sets"][0]["runs"] == 2
    assert campaign_main(argv + ["--controller", "pid"]) == 2
    assert (
        "--controller 'pid': not a built-in controller (paper, px4, none, indi, paper-actuator) nor module:function"
        in capsys.readouterr().err
    )  # campaigns fly Python controllers too (issue 22)


def test_px4_airmode_1_hovers_case_3_on_the_balanced_boundary_trim():
    """Case 3 (motors 1 and 3 out): the only yaw-balanced hover is rotors 2 and 5 carrying m g / 2 each with 4
    and 6 idle (Eq 24-29: moments about the 2-5 line and yaw balance force T4 = T6 = 0). PX4's allocation
    with MC_AIRMODE 1 settles there and does not spin (the paper's yaw-released trim spins up, Case 3)."""
    p = PAPER
    rec = fly(FlightConfig(failed=(1, 3), controller="px4", px4_airmode=1))
    m = flight_metrics(rec)
    assert abs(m["final_yaw_rate_rad_s"]) < 0.05 and m["final_position_error_m"] < 1e-3
    two_rotor = np.sqrt(p.weight / 2 / TABLE1_B)
    np.testing.assert_allclose(rec.omega[-1, [1, 4]], two_rotor, rtol=1e-3)
    assert rec.omega[-1, [3, 5]].max() < 0.05 * two_rotor
    paper = flight_metrics(fly(FlightConfig(failed=(1, 3))))
    assert paper["final_yaw_rate_rad_s"] < -30


def test_px4_airmode_0_gives_up_roll_where_the_idle_motor_would_go_negative():
    """Case 1 (motor 1 out): at the hover motor 4 is idle (the balanced trim), and a roll moment that needs it
    below zero is given up by MC_AIRMODE 0 (the roll desaturation, before yaw, until motor 4 is at zero),
    while MC_AIRMODE 1 and 2 keep it and give way in yaw instead: why the README's table has px4 (MC_AIRMODE 0)
    lose Case 1. The opposite roll, which raises motor 4, is allocated exactly by all three."""
    from hexfail_mj.core.px4_mixer import px4_mix

    p = PAPER
    t = px4_tables([(), (0,)], p)
    B = px4_effectiveness(p)
    B[:, 0] = 0.0
    roll = 0.2  # N m, needs motor 4 (mix entry < 0) below zero
    assert t.mix[1, 3, 0] < 0
    c = np.array([roll, 0, 0, 0, 0, -p.weight]) * t.scale
    u = {a: np.empty(6) for a in (0, 1, 2)}
    for a in u:
        px4_mix(t.mix[1], c, a, t.lo, t.hi, u[a])
        assert u[a].min() >= 0.0  # motor 4 back at zero, whatever the airmode
    assert abs((B @ u[0])[0]) < 1e-9  # roll given up
    for a in (1, 2):
        w = B @ u[a]
        assert w[0] == pytest.approx(roll, rel=1e-9) and w[2] < 0  # roll kept, a yaw moment let through
    c[0] = -c[0]
    for a in u:
        px4_mix(t.mix[1], c, a, t.lo, t.hi, u[a])
        np.testing.assert_allclose((B @ u[a])[[0, 1, 2, 5]], [-roll, 0, 0, -p.weight], atol=1e-9)
