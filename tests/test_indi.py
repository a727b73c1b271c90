"""--controller indi (INDI compiled in the core): its hovers, Case 5's spin for 25 s, its cross-checks, its options."""

import numpy as np
import pytest

from hexfail_mj.allocators.indi import IndiReference, indi_tables
from hexfail_mj.analysis.profiles import PAPER, REALISTIC
from hexfail_mj.results.metrics import flight_metrics, verdict, verdict_of
from hexfail_mj.sim.flight import FlightConfig, FlightConfigError, finish_flight, fly, prepare_flight

#: The undamped realistic vehicle (no aerodynamic yaw damping: the spin grows without bound after 1,3,5).
UNDAMPED = REALISTIC.replace(yaw_damping=0.0)


@pytest.fixture(scope="module")
def flights():
    """The flights these tests share: healthy hovers (3 s) on both profiles, Case 5 for 25 s realistic with
    and without yaw damping and on Table 1's vehicle."""
    out = {}
    for name, p in (("paper", PAPER), ("realistic", REALISTIC)):
        rec = fly(FlightConfig(duration_s=3.0, airframe=p, controller="indi"))
        out[name] = (rec, flight_metrics(rec))
    for name, p in (("case5", REALISTIC), ("case5_undamped", UNDAMPED), ("case5_paper", PAPER)):
        rec = fly(FlightConfig(failed=(1, 3, 5), duration_s=25.0, airframe=p, controller="indi"))
        out[name] = (rec, flight_metrics(rec))
    return out


@pytest.mark.parametrize("name", ["paper", "realistic"])
def test_indi_holds_the_healthy_hover(flights, name):
    """The healthy hover recovers from PAPER_X0 on both profiles; realistic rotors (J_r = 8e-5, 26 ms) too,
    where Paparazzi's unfiltered G2 term limit-cycled the yaw loop (lost at 1.03 s before the fix)."""
    rec, m = flights[name]
    assert rec.end_reason == "duration" and verdict(rec, m) == "recovered"
    assert m["final_position_error_m"] < 0.02 and abs(m["final_yaw_rate_rad_s"]) < 0.01  # from 0.1 m at 0 s
    assert abs(rec.x[-1, 5]) < np.radians(0.5)  # the heading is held too


def test_indi_gives_up_yaw_in_case_5_and_holds_25_s(flights):
    """1,3,5 (the paper releases yaw, Eq 29): INDI drops the yaw row and controls the thrust axis while the
    vehicle spins (Sun et al.), 25 s without loss: damped to the steady spin M_psi / C, undamped past
    150 rad/s (Euler-angle errors lost it near 60 rad/s; without the hybrid terms near 60 too)."""
    for name in ("case5", "case5_undamped", "case5_paper"):
        rec, m = flights[name]
        assert rec.end_reason == "duration" and verdict(rec, m) == "yaw_sacrificed", name
        assert m["max_tilt_deg"] < 1.0 and m["final_position_error_m"] < 0.01, name
        assert not rec.omega_cmd[-1, [0, 2, 4]].any(), name  # the reported motors are commanded zero
    r_damped = flights["case5"][1]["final_yaw_rate_rad_s"]
    M_psi = 3 * REALISTIC.mixer()[3, 1] * flights["case5"][0].omega[-1, 1] ** 2  # motors 2,4,6 alike
    assert r_damped == pytest.approx(M_psi / REALISTIC.yaw_damping, rel=0.02)
    assert flights["case5_undamped"][1]["final_yaw_rate_rad_s"] < -150.0
    assert flights["case5_paper"][1]["final_yaw_rate_rad_s"] < -150.0


def test_indi_is_deterministic_under_noise():
    """Two identical flights (sensor noise and turbulence drawn from the seed) are bit-equal; INDI reads the
    noisy gyro, so a different seed flies differently."""
    from hexfail_mj.sim.noise import DEFAULT

    def run(seed):
        return fly(FlightConfig(failed=(1, 3, 5), at_s=0.5, duration_s=1.5, airframe=REALISTIC, controller="indi",
                                noise=DEFAULT, turbulence="light", seed=seed))  # fmt: skip

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.omega_cmd, b.omega_cmd)
    assert not np.array_equal(a.omega_cmd, c.omega_cmd)
    assert a.end_reason == "duration"


def test_compiled_indi_equals_the_numpy_reference():
    """The compiled kernel and allocators.indi.IndiReference (numpy, the same tables) fly the same flight to
    round-off: realistic rotors, 1,3,5 killed at 0.3 s, 0.6 s."""
    from hexfail_mj.sim.external import fly_external

    cfg = FlightConfig(failed=(1, 3, 5), at_s=0.3, duration_s=0.6, airframe=REALISTIC, controller="indi")
    compiled = fly(cfg)
    fs = prepare_flight(cfg, external=True)
    n = REALISTIC.n_rotors
    healthy = fs.planner.controller((), np.ones(n), {})
    failure = fs.planner.controller(cfg.rotor_indices, np.ones(n), {})
    ref = IndiReference(indi_tables([healthy, failure], REALISTIC, 1000.0))

    def make(failed, airframe):  # failed: the oracle's report, () and then (1, 3, 5)
        return lambda x, sp, t: ref.step(x, sp, 1 if failed else 0)

    j, reason, steps, _ = fly_external(fs, make)
    python = finish_flight(fs, j, reason, steps)
    assert python.end_reason == compiled.end_reason == "duration"
    assert np.allclose(python.omega_cmd, compiled.omega_cmd, rtol=1e-7, atol=1e-6)
    assert np.allclose(python.x, compiled.x, rtol=1e-7, atol=1e-9)
    assert np.abs(compiled.omega_cmd[-1] - compiled.omega_cmd[0]).max() > 100  # the failure moved the commands


def test_campaign_with_indi_equals_fly():
    """run_batch(controller="indi") flies the same runs as fly(FlightConfig(controller="indi")), run for run:
    INDI's state lives in each run's Runs.ctl row, whichever thread flies it."""
    from hexfail_mj.sim.batch import run_batch
    from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios

    cfg = CampaignConfig(sets=((1, 3, 5), (1,)), runs=1, seed=5, duration_s=3.0, airframe=REALISTIC)
    scen = draw_scenarios(cfg)
    res = run_batch(scen, duration_s=3.0, threads=2, p=REALISTIC, detect_delay_s=cfg.detect_delay_s, controller="indi")
    for i, s in enumerate(scen):
        rec = fly(FlightConfig(failed=s.failed, at_s=s.at_s, duration_s=3.0, x0=s.x0, airframe=REALISTIC,
                               detect_delay_s=cfg.detect_delay_s, disturbance_torque_nm=s.torque_nm,
                               controller="indi"))  # fmt: skip
        m = flight_metrics(rec)
        assert res.reasons[i] == rec.end_reason and verdict_of(res.metrics[i], res.reasons[i]) == verdict(rec, m)
        for k in ("max_tilt_deg", "final_position_error_m", "final_yaw_rate_rad_s"):
            assert res.metrics[i][k] == pytest.approx(m[k], rel=1e-9, abs=1e-12), (s.failed, k)


def test_indi_options(capsys, tmp_path):
    """Bad options: one line, exit 2; indi has no LQR to redesign; an unknown name is refused."""
    from hexfail_mj import campaign, compare
    from hexfail_mj.fly import main

    with pytest.raises(FlightConfigError, match="indi has no LQR"):
        FlightConfig(controller="indi", lqr="actuator").validate()
    with pytest.raises(FlightConfigError, match="must be one of paper, px4, none, indi or module:function"):
        FlightConfig(controller="indy").validate()
    assert main(["--controller", "indi", "--lqr", "actuator", "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "indi has no LQR" in err and len(err.strip().splitlines()) == 1
    assert main(["--controller", "indy", "--no-video"]) == 2
    capsys.readouterr()
    assert campaign.main(["--fail", "1", "--controller", "indi", "--lqr", "actuator", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--controller indi has no LQR" in err and len(err.strip().splitlines()) == 1
    assert compare.main(["--controllers", "paper,indy", "--no-video", "--out", str(tmp_path / "c")]) == 2
    assert "--controllers indy" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written
