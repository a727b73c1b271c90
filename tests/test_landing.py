"""Emergency landing (a descending setpoint for the paper's regulator) and yaw damping."""

import dataclasses

import numpy as np
import pytest

from hexfail_mj.analysis.airframe import PAPER, YAW_DAMPING_ESTIMATE
from hexfail_mj.analysis.campaign_sets import representatives
from hexfail_mj.analysis.classification import analyze_set
from hexfail_mj.analysis.trim import find_trim
from hexfail_mj.results.landing import TIP_OVER_DEG, landing_metrics, landing_verdict, tip_over_angle_deg
from hexfail_mj.results.metrics import flight_metrics
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, fly, landing_duration_s
from hexfail_mj.sim.model import load_model

#: The campaign's perturbations (docs/method.md, "Campaign perturbations"): without them an
#: uncontrollable vehicle can balance on its unstable trim until it touches the floor.
PERTURBED = {"detect_delay_s": 0.02, "disturbance_torque_nm": (1e-3, -1e-3, 0.0)}


def _land(failed, **kw):
    cfg = FlightConfig(failed=failed, land=True, **kw)
    cfg = dataclasses.replace(cfg, duration_s=landing_duration_s(cfg))
    rec = fly(cfg)
    lm = landing_metrics(rec.touchdown, rec.acc)
    return rec, lm, landing_verdict(lm, rec.end_reason)


def test_healthy_touchdown_speed_is_the_descent_rate():
    """The healthy vehicle tracks the 0.5 m/s ramp: it touches down at the descent rate within 10 %,
    level, below the hover point, and the flight ends 1 s after the touchdown."""
    rec, lm, v = _land(())
    assert v == "landed"
    assert lm["touchdown_speed_m_s"] == pytest.approx(0.5, rel=0.1)
    assert lm["touchdown_tilt_deg"] < 1 and lm["drift_m"] < 0.01
    assert rec.end_reason == "ground_contact"
    assert rec.t_s[-1] == pytest.approx(lm["touchdown_t_s"] + 1.0, abs=2e-3)
    names = [e[1] for e in rec.events]
    assert names == ["land", "touchdown", "ground_contact"]


def test_descent_rate_sets_the_touchdown_speed_and_the_ramp_lag():
    """At 1 m/s the vehicle touches down at 1 m/s (10 %); the regulator has no integral action, so
    during the descent it lags the ramp by a constant distance: v_d times the LQR's velocity-to-
    position gain ratio K_w / K_z of the altitude loop (docs/method.md)."""
    from hexfail_mj.analysis.lqr import design_lqr

    rec, lm, v = _land((), descent_rate_m_s=1.0, altitude_m=12.0)
    assert lm["touchdown_speed_m_s"] == pytest.approx(1.0, rel=0.1) and v == "landed"
    K = design_lqr(p=PAPER).K
    lag = 1.0 * K[0, 8] / K[0, 2]
    i = np.searchsorted(rec.t_s, rec.config.land_start_s + 8.0)  # mid-descent, past the transient
    z_sp = rec.setpoint_at(rec.t_s[i])[2]
    assert rec.x[i, 2] - z_sp == pytest.approx(-lag, rel=0.02)


@pytest.mark.parametrize("failed", [()] + representatives(), ids=lambda s: ",".join(map(str, s)) or "none")
def test_landing_per_symmetry_class(failed):
    """One representative of each of the 12 symmetry classes of the 63 failure sets (and the healthy
    vehicle), with the campaign's perturbations, in still air: every yaw_balanced and yaw_spinning
    set lands (touchdown <= 1 m/s, tilt <= 15 deg), every uncontrollable one crashes."""
    cls = analyze_set(failed, subspace=False).classification if failed else "full"
    rec, lm, v = _land(failed, **PERTURBED)
    if cls == "uncontrollable":
        assert v == "crashed"
    else:
        assert v == "landed"
        assert lm["touchdown_speed_m_s"] <= 1.0 and lm["touchdown_tilt_deg"] <= 15.0


def test_tip_over_angle_is_the_landing_gears():
    """TIP_OVER_DEG is the static tip-over angle of the MJCF's three legs (atan(0.06 / 0.15))."""
    m = load_model()
    legs = [m.geom(n) for n in ("leg_front", "leg_left", "leg_right")]
    assert tip_over_angle_deg([g.pos for g in legs], legs[0].size[0]) == pytest.approx(TIP_OVER_DEG, abs=0.05)


def test_landing_verdict_table():
    base = {"touchdown_t_s": 5.0, "touchdown_speed_m_s": 0.5, "touchdown_tilt_deg": 2.0,
            "touchdown_horizontal_speed_m_s": 0.1, "final_tilt_deg": 1.0}  # fmt: skip
    assert landing_verdict(base, "ground_contact") == "landed"
    assert landing_verdict({**base, "touchdown_speed_m_s": 1.5}, "ground_contact") == "hard_landing"
    assert landing_verdict({**base, "touchdown_tilt_deg": 16.0}, "ground_contact") == "hard_landing"
    assert landing_verdict({**base, "touchdown_horizontal_speed_m_s": 0.6}, "ground_contact") == "hard_landing"
    assert landing_verdict({**base, "touchdown_speed_m_s": 3.1}, "ground_contact") == "crashed"
    assert landing_verdict({**base, "final_tilt_deg": 25.0}, "ground_contact") == "crashed"
    assert landing_verdict(base, "attitude_lost") == "crashed"
    assert landing_verdict({**base, "touchdown_t_s": None}, "duration") == "airborne"


def test_landing_config_errors():
    with pytest.raises(FlightConfigError, match="descent_rate_m_s"):
        FlightConfig(land=True, descent_rate_m_s=0.0).validate()
    with pytest.raises(FlightConfigError, match="the landing starts at 3 s"):
        FlightConfig(land=True, duration_s=3.0).validate()
    FlightConfig(land=False, descent_rate_m_s=-1.0).validate()  # a default that does not apply


def test_ground_effect_slows_the_touchdown():
    """Cheeseman-Bennett's factor 1/(1 - (R/4z)^2) (R = 0.19 m, rotors 0.21 m above the floor at
    touchdown: +5 %) brakes the last centimetres: a slower touchdown, same verdict."""
    _, off, v_off = _land(())
    _, on, v_on = _land((), ground_effect=True)
    assert on["touchdown_speed_m_s"] < off["touchdown_speed_m_s"] and v_on == v_off == "landed"


def test_yaw_damping_gives_the_closed_form_steady_spin():
    """With yaw damping C the 1,3,5 failure (Case 5) flown 120 s is not lost and its yaw rate settles at
    the relaxed-hover rate r = M_psi / C, M_psi the yaw-released trim's residual torque
    sum_i s_i d Omega_i^2 (Eq 14, 29): within 5 %."""
    p = PAPER.replace(yaw_damping=YAW_DAMPING_ESTIMATE)
    rec = fly(FlightConfig(failed=(1, 3, 5), duration_s=120.0, airframe=p, record_rate_hz=10.0))
    m = flight_metrics(rec)
    M_psi = find_trim((0, 2, 4), p).residual_yaw_torque
    assert M_psi == pytest.approx(-0.0901, abs=5e-4)
    assert rec.end_reason == "duration" and m["final_position_error_m"] < 0.01
    assert m["final_yaw_rate_rad_s"] == pytest.approx(M_psi / p.yaw_damping, rel=0.05)
    assert m["yaw_rate_growing"] is False


def test_fly_land_json(capsys):
    """fly --land: the JSON's landing block, its verdict as the flight's, and a flight as long as the landing."""
    import json

    from hexfail_mj.fly import main

    assert main(["--fail", "1,3", "--land", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    land = out["landing"]
    assert out["verdict"] == land["verdict"] == "landed" and out["end_reason"] == "ground_contact"
    assert set(land) >= {"touchdown_t_s", "touchdown_speed_m_s", "touchdown_tilt_deg", "touchdown_yaw_rate_rad_s",
                         "drift_m"}  # fmt: skip
    assert land["touchdown_speed_m_s"] == pytest.approx(0.5, rel=0.1) and land["touchdown_yaw_rate_rad_s"] < -10
    assert out["horizon_s"] == pytest.approx(land["touchdown_t_s"] + 1.0, abs=2e-3)


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--land", "--descent-rate", "0"], "--descent-rate 0: must be in (0, 5] m/s"),
        (["--land", "--land-after", "-1"], "--land-after -1: must be a finite number >= 0"),
        (["--land", "--duration", "2.5"], "--duration 2.5: the landing starts at 3 s"),
        (["--yaw-damping", "-1"], "--yaw-damping -1: must be a finite number >= 0"),
        (["--wind", "1,2"], "--wind '1,2': expected three numbers VX,VY,VZ"),
        (["--wind", "40,0,0"], "--wind (40.0, 0.0, 0.0): must be at most 30 m/s"),
        (["--turbulence", "heavy"], "argument --turbulence: invalid choice: 'heavy'"),
        (["--seed", "-2"], "--seed -2: must be >= 0"),
    ],
)
def test_environment_options_bad_input(tmp_path, capsys, monkeypatch, argv, msg):
    from hexfail_mj.fly import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_video_overlay_follows_the_descent():
    """The video of a landing (no rendering here): the setpoint marker descends with the landing's
    setpoint, the HUD says the altitude while descending and the touchdown after it, and the banner
    gives the touchdown."""
    from hexfail_mj.viz.video import hud_text, scene_decorations, verdict_banner

    rec, lm, v = _land((1, 3, 5))
    t_mid, t_after = rec.config.land_start_s + 2.0, lm["touchdown_t_s"] + 0.5

    def marker_z(t):
        return next(d for d in scene_decorations(rec, t, 30.0) if d.kind == "setpoint").points[0][2]

    assert marker_z(t_mid) == pytest.approx(2.0 - 0.5 * 2.0, abs=2e-3) and marker_z(t_after) < marker_z(t_mid)
    i = int(np.searchsorted(rec.t_s, t_mid + 1e-9, side="right")) - 1
    assert f"landing: altitude {-rec.x[i, 2]:.2f} m, sinking" in hud_text(rec, t_mid)
    assert "touchdown at" in hud_text(rec, t_after)
    assert verdict_banner(rec, v) == f"verdict: landed (touchdown at {lm['touchdown_t_s']:.2f} s, 0.52 m/s)"


def test_yaw_damping_mujoco_equals_the_eom():
    """The yaw damping term exists once in the core's body_wrench and once in the EOM's A12: MuJoCo (RK4)
    and scipy's integration of A1-A12 with the same C agree on Case 5's yaw rate over 2 s within 5e-5 rad/s
    and on its heading within 0.005 deg. MuJoCo holds -C r over each 1 ms step at the step's mean rate
    (extrapolated from the last three steps' rates); at the rate of the step's start, half a step's delay of
    the damping, they differed by 1.3e-3 rad/s and 0.05 deg (issue 19, item 4)."""
    from hexfail_mj.analysis.controller import make_controller
    from hexfail_mj.analysis.simulate import PAPER_X0, simulate_nonlinear

    p = PAPER.replace(yaw_damping=0.05)
    cfg = FlightConfig(failed=(1, 3, 5), at_s=0.0, duration_s=2.0, x0=tuple(PAPER_X0), airframe=p, integrator="rk4")
    rec = fly(cfg)
    c = make_controller((0, 2, 4), p, setpoint=(0, 0, -2.0, 0))
    eom = simulate_nonlinear(c, p, PAPER_X0, 2.0, control_rate_hz=1000, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(rec.x[:, 11], eom.x[:, 11], atol=5e-5)
    np.testing.assert_allclose(np.degrees(rec.x[:, 5] - eom.x[:, 5]), 0, atol=0.005)
    assert rec.x[-1, 11] == pytest.approx(eom.x[-1, 11], abs=1e-7)
    assert -2.0 < rec.x[-1, 11] < -1.5  # damped: -14.0 rad/s after 2 s without it


def test_fly_reports_the_steady_spin(capsys):
    """fly --yaw-damping: the JSON gives the closed-form relaxed-hover rate M_psi / C beside the flown one
    (Case 3, 60 s: 74 time constants I_zz / C)."""
    import json

    from hexfail_mj.fly import main

    assert main(["--fail", "1,3", "--yaw-damping", "0.016", "--duration", "60", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steady_yaw_rate_rad_s"] == pytest.approx(-0.05404 / 0.016, rel=1e-3)
    assert out["metrics"]["final_yaw_rate_rad_s"] == pytest.approx(out["steady_yaw_rate_rad_s"], rel=0.05)
