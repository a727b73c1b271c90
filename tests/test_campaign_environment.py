"""Campaigns with landing, wind, turbulence, sensor noise and yaw damping drawn per run."""

import json

import numpy as np
import pytest

from hexfail_mj import campaign
from hexfail_mj.results.landing import landing_metrics, landing_verdict
from hexfail_mj.sim.batch import Conditions, run_batch
from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios, run_campaign
from hexfail_mj.sim.flight import FlightConfig, fly
from hexfail_mj.sim.noise import DEFAULT

CFG = CampaignConfig(
    sets=((1, 3, 5), (1, 2)),
    runs=2,
    seed=8,
    duration_s=11.0,
    land=True,
    wind_speed_range_m_s=(1.0, 6.0),
    turbulence="moderate",
    noise=DEFAULT,
)


def test_environment_draws_leave_the_old_draws_alone():
    """Drawing winds and seeds does not move the offsets, kill times and torques of a campaign."""
    plain = draw_scenarios(CampaignConfig(sets=CFG.sets, runs=2, seed=8))
    env = draw_scenarios(CFG)
    assert [(s.at_s, s.x0, s.torque_nm) for s in plain] == [(s.at_s, s.x0, s.torque_nm) for s in env]
    speeds = [np.hypot(*s.wind_ned_m_s[:2]) for s in env]
    assert all(1.0 <= v <= 6.0 for v in speeds) and len({s.seed for s in env}) == len(env)


def test_landing_campaign_run_equals_single_flight():
    """Each run's gusts and sensor noise come from its own seed: a run flown in the batch (landing in
    moderate turbulence with the default sensors) and the same run flown by fly touch down identically."""
    scen = draw_scenarios(CFG)
    cond = Conditions(noise=DEFAULT)
    res = run_batch(scen, CFG.duration_s, threads=2, detect_delay_s=CFG.detect_delay_s, conditions=cond)
    for i, s in enumerate(scen):
        rec = fly(
            FlightConfig(
                failed=s.failed, at_s=s.at_s, duration_s=CFG.duration_s, x0=s.x0, detect_delay_s=CFG.detect_delay_s,
                disturbance_torque_nm=s.torque_nm, land=True, wind_ned_m_s=s.wind_ned_m_s, turbulence=s.turbulence,
                noise=DEFAULT, seed=s.seed,
            )
        )  # fmt: skip
        assert res.reasons[i] == rec.end_reason
        a, b = landing_metrics(res.touchdown[i], res.acc[i]), landing_metrics(rec.touchdown, rec.acc)
        assert landing_verdict(a, res.reasons[i]) == landing_verdict(b, rec.end_reason)
        for k, v in b.items():
            assert a[k] == (None if v is None else pytest.approx(v, rel=1e-6, abs=1e-9)), k


def test_environment_results_do_not_depend_on_the_thread_count():
    scen = draw_scenarios(CFG)
    one = run_batch(scen, 6.0, threads=1, conditions=Conditions(noise=DEFAULT))
    two = run_batch(scen, 6.0, threads=2, conditions=Conditions(noise=DEFAULT))
    np.testing.assert_array_equal(one.acc, two.acc)
    np.testing.assert_array_equal(one.touchdown, two.touchdown)


def test_landing_campaign_table(tmp_path, capsys):
    """campaign --land: per set the landing verdict counts, the success rate and the touchdown speed
    percentiles; the yaw-spinning set lands, the uncontrollable one crashes."""
    argv = ["--fail", "1,3,5", "--fail", "1,2", "--runs", "3", "--land", "--turbulence", "light", "--noise", "default",
            "--wind-speed-range", "0,4", "--yaw-damping", "0.016", "--out", str(tmp_path), "--json"]  # fmt: skip
    assert campaign.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    spin, unc = out["sets"]
    assert spin["landing"]["landed"] == 3 and spin["landing"]["success_rate"] == 1.0
    assert spin["landing"]["touchdown_speed_m_s"]["p95"] <= 1.0
    assert unc["landing"]["crashed"] == 3 and unc["landing"]["success_rate"] == 0.0
    # the detector table's success is the landing's (a landed vehicle's hover verdict is "lost")
    assert spin["success_rate"] == 1.0 and unc["success_rate"] == 0.0
    assert out["land"] and out["turbulence"] == "light" and out["yaw_damping_n_m_s"] == 0.016
    head = (tmp_path / "campaign.csv").read_text().splitlines()[0]
    assert "landing_success_rate" in head and "touchdown_speed_m_s_p95" in head
    assert "landing_verdict" in (tmp_path / "runs.csv").read_text().splitlines()[0]
    from hexfail_mj.results.campaign_report import table

    text = table(out["sets"])  # three tables within 100 columns (issue 19, item 9: one of 191)
    assert max(len(line) for line in text.splitlines()) <= 100
    heads = [text.splitlines()[i + 1] for i, line in enumerate(text.splitlines()) if line.endswith(":")]
    assert heads[0].split()[:3] == ["failed", "detector", "class"]
    assert heads[0].split()[-3:] == ["landed", "hard", "crashed"]
    assert heads[1].endswith("touchdown [m/s]") and heads[2].split()[2] == "success"


def test_run_campaign_reports_landings():
    res = run_campaign(CampaignConfig(sets=((1,),), runs=2, land=True, duration_s=11.0))
    assert [b["verdict"] for b in res.landings] == ["landed", "landed"]


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--land", "--descent-rate", "-1"], "--descent-rate -1: must be in (0, 5] m/s"),
        (["--land", "--duration", "3"], "--duration 3: the last landing starts at"),
        (["--wind-speed-range", "5,1"], "--wind-speed-range 5,1: must satisfy 0 <= A <= B <= 30 m/s"),
        (["--wind-speed-range", "x"], "--wind-speed-range 'x': expected two numbers A,B"),
        (["--yaw-damping", "-1"], "--yaw-damping -1: must be a finite number >= 0"),
        (["--noise", "nofile.json"], "--noise 'nofile.json': no such file"),
    ],
)
def test_environment_bad_input(tmp_path, capsys, argv, msg):
    assert campaign.main(["--fail", "1"] + argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_landing_campaign_figure():
    """campaign.png of a landing campaign: runs by landing verdict and the touchdown speed (a set that
    never touched down has no box)."""
    from hexfail_mj.viz.campaign_plot import campaign_figure

    land = {"landed": 2, "hard_landing": 0, "crashed": 0, "airborne": 0}
    rows = [
        {"failed": [1], "classification": "yaw_balanced", "landing": land},
        {"failed": [1, 2, 3], "classification": "uncontrollable", "landing": {**land, "landed": 0, "crashed": 2}},
    ]
    ms = [
        [{"touchdown_speed_m_s": 0.52, "max_tilt_deg": 1.0}] * 2,
        [{"touchdown_speed_m_s": None, "max_tilt_deg": 90.0}] * 2,
    ]
    fig = campaign_figure(rows, ms, "landing")
    assert [ax.get_xlabel() for ax in fig.axes][1] == "touchdown speed, vertical [m/s]"
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == [
        "landed",
        "hard landing",
        "crashed",
        "airborne",
    ]
