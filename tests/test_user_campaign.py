"""Issue 22, item 3: campaigns of a user's Python controller, per run and batched, equal run for run to
the same flights through ``fly``; their errors in one line; the controller's file in the campaign's hash."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hexfail_mj import campaign
from hexfail_mj.cluster.shards import ShardStore, config_hash
from hexfail_mj.controllers import load_controller
from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios, fly_shard
from hexfail_mj.sim.flight import FlightConfig, fly
from hexfail_mj.sim.noise import DEFAULT

HERE = Path(__file__).parent
USER = f"{HERE / 'user_controller.py'}:make"
BATCHED = HERE / "batched_controller.py"
EXAMPLES = HERE.parent / "examples"
LOG = load_controller(f"{BATCHED}:paper_law").__globals__["LOG"]


def _fly_run(cfg: CampaignConfig, s, controller=None):
    """Run ``s`` of campaign ``cfg`` flown by ``fly``: the same scenario as a FlightConfig."""
    return fly(
        FlightConfig(
            failed=s.failed, at_s=s.at_s, duration_s=cfg.duration_s, x0=s.x0, detect_delay_s=cfg.detect_delay_s,
            disturbance_torque_nm=s.torque_nm, controller=controller or cfg.controller, failures=s.failures,
            detect=s.detect or "oracle", seed=s.seed, noise=cfg.noise,
        )
    )  # fmt: skip


def _campaign(controller, noise=None, duration_s=2.5, sets=((1,), "2:0.6", "4:stuck", "1,3@0.3")):
    cfg = CampaignConfig(sets=sets, runs=1, seed=4, duration_s=duration_s, controller=controller, noise=noise,
                         detect=("oracle", "residual"), kill_window_s=(0.8, 1.2))  # fmt: skip
    scen = draw_scenarios(cfg)
    return cfg, scen, fly_shard(cfg, scen, threads=2)


@pytest.fixture(scope="module")
def per_run():
    """The user's numpy paper law (tests/user_controller.py) under the default sensor noise: a total,
    a partial, a stuck and a sequential loss, each with the oracle and the residual detector."""
    cfg, scen, res = _campaign(USER, DEFAULT, duration_s=2.0)
    return cfg, scen, res, [_fly_run(cfg, s) for s in scen]


def test_campaign_of_a_user_controller_equals_fly_run_for_run(per_run):
    """Each run of the campaign is, bit for bit, the flight ``fly`` flies from its scenario (the estimate
    under noise, the reports of every failure kind and detector, the clipped commands); before, a
    campaign refused any controller but paper, px4 and none."""
    cfg, scen, res, recs = per_run
    assert len(scen) == 8
    for i, rec in enumerate(recs):
        assert res.reasons[i] == rec.end_reason
        np.testing.assert_array_equal(res.acc[i], rec.acc)
        assert res.detections[i] == list(rec.detections)
        assert res.clipped_commands[i] == rec.clipped_commands
    kinds = {k for d in res.detections for r in d for k in r["kinds"]}
    assert kinds == {"total", "partial", "stuck"}  # every kind reported, by some detector
    assert any(d["delay_s"] is not None and d["delay_s"] > 0.02 for r in res.detections[4:] for d in r)  # residual


def test_the_noise_reaches_the_campaigns_controller(per_run):
    """Under --noise default the runs differ from the noise-free ones, as a single flight's do."""
    cfg, scen, res, _ = per_run
    quiet = fly_shard(CampaignConfig(**{**_fields(cfg), "noise": None}), scen[:1], threads=1)
    assert not np.array_equal(quiet.acc[0], res.acc[0])


def _fields(cfg):
    import dataclasses

    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}


@pytest.fixture(scope="module")
def batched():
    """The same runs (noise-free) with the batched paper law, and with the per-run one."""
    LOG.clear()
    cfg, scen, res = _campaign(f"{BATCHED}:paper_law", duration_s=2.0)
    log = list(LOG)
    per = fly_shard(CampaignConfig(**{**_fields(cfg), "controller": USER}), scen, threads=2)
    return cfg, scen, res, log, per


def test_batched_controller_equals_per_run_and_fly(batched):
    """The batched form flies the per-run form's runs to round-off (the same numpy law, a row per run),
    and ``fly`` flies it as one run: that run of the campaign, bit for bit."""
    cfg, scen, res, _, per = batched
    assert res.reasons == per.reasons
    np.testing.assert_allclose(res.acc, per.acc, rtol=1e-9, atol=1e-9)
    assert res.detections == per.detections
    for i in (1, 6):
        rec = _fly_run(cfg, scen[i])
        np.testing.assert_array_equal(res.acc[i], rec.acc)


def test_batched_controller_is_called_once_per_control_step_with_the_live_runs(batched):
    """One report with every run and the empty reports, then one per change (the runs whose detector
    reported, with the cumulative report), and one command per control step (2001 of a 2 s flight at
    1 kHz) with the runs still flying: a run that ended is no longer passed."""
    cfg, scen, res, log, _ = batched
    first = log[0]
    assert first[0] == "report" and first[1] == list(range(8)) and all(r == () for r in first[2])
    commands = [e for e in log if e[0] == "command"]
    assert len(commands) == 2001 and commands[0][2] == 0.0 and commands[-1][2] == pytest.approx(2.0)
    told = {}
    for e in log[1:]:
        if e[0] == "report":
            for i, r in zip(e[1], e[2], strict=True):
                told.setdefault(i, []).append(r)
    # the sequential loss of motors 1 then 3 (run 3, the oracle): told twice, cumulatively
    assert [tuple(r) for r in told[3]] == [(1,), (1, 3)] and told[3][1].t_s > told[3][0].t_s
    assert told[1][0].kinds == ("partial",) and told[1][0].effectiveness == pytest.approx((0.6,))
    assert told[2][0].kinds == ("stuck",)
    ended = [i for i, r in enumerate(res.reasons) if r != "duration"]
    for i in ended:  # passed up to its end, never after
        last = max(e[2] for e in commands if i in e[1])
        assert last < 2.0 and all(i not in e[1] for e in commands if e[2] > last)


def test_batched_example_through_campaign(tmp_path, capsys):
    """examples/pd_batched.py (the PD template batched, n-rotor) flies a campaign on the octocopter from
    the command line; its runs are those of the per-run template (examples/pd_controller.py) to round-off."""
    out = tmp_path / "b"
    argv = ["--fail", "1", "--fail", "2:0.7", "--runs", "2", "--duration", "1.5", "--kill-window", "0.5,0.8",
            "--airframe", "octo-x", "--controller", f"{EXAMPLES / 'pd_batched.py'}:make_batch", "--out", str(out)]
    assert campaign.main(argv) == 0
    capsys.readouterr()
    rows = [json.loads(t) for t in next((out / "shards").glob("shard-*.jsonl")).read_text().splitlines()[1:]]
    cfg = campaign._parse(argv)[0]  # the command's campaign, flown per run with the template
    cfg = CampaignConfig(**{**_fields(cfg), "controller": f"{EXAMPLES / 'pd_controller.py'}:make"})
    per = fly_shard(cfg, draw_scenarios(cfg), threads=2)
    assert [r["end_reason"] for r in rows] == per.reasons and len(rows) == 4
    np.testing.assert_allclose([r["acc"] for r in rows], per.acc, rtol=1e-7, atol=1e-9)
    assert [r["clipped_commands"] for r in rows] == per.clipped_commands.tolist()


def test_campaign_errors_of_a_user_controller(tmp_path, capsys):
    """A controller that raises in a run: one line naming the user's file and line, the run, the flight
    time and the exception; exit 2; no campaign files. A batched one that returns a row too few, or
    offers no command, and a spec that does not import: one line, nothing written."""
    user = HERE / "user_controller.py"
    line = next(i for i, t in enumerate(user.read_text().splitlines(), 1) if '{}["gain"]' in t)
    base = ["--fail", "1", "--runs", "2", "--duration", "0.5", "--kill-window", "0.1,0.2"]
    out = tmp_path / "c"
    assert campaign.main(base + ["--controller", f"{user}:raising", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"python -m hexfail_mj.campaign: error: --controller '{user}:raising': run 0: command raised at "
                   f"t = 0.25 s (tests/user_controller.py:{line}): KeyError: 'gain'\n")  # fmt: skip
    assert not (out / "campaign.json").exists() and not list((out / "shards").glob("shard-*"))
    bline = next(i for i, t in enumerate(BATCHED.read_text().splitlines(), 1) if "X[:, 99]" in t)
    for name, message in [
        ("raising", f"runs 0, 1: command raised at t = 0.2 s (tests/batched_controller.py:{bline}): IndexError: "),
        ("one_row_short", "command returned an array of shape (1, 6), expected (2, 6) rotor speeds [rad/s]"),
        ("no_command", "make_batch returned object without a method report"),
    ]:
        out = tmp_path / name
        assert campaign.main(base + ["--controller", f"{BATCHED}:{name}", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"python -m hexfail_mj.campaign: error: --controller '{BATCHED}:{name}': ")
        assert message in err and err.count("\n") == 1, err
        assert not (out / "campaign.json").exists()
    # fly flies the batched form as one flight: its line names no run
    from hexfail_mj.fly import main as fly_main

    assert fly_main(["--controller", f"{BATCHED}:raising", "--fail", "1", "--duration", "0.5", "--at", "0.1",
                     "--no-video", "--json"]) == 2  # fmt: skip
    assert capsys.readouterr().err == (
        f"python -m hexfail_mj.fly: error: --controller '{BATCHED}:raising': command raised at t = 0.2 s "
        f"(tests/batched_controller.py:{bline}): IndexError: index 99 is out of bounds for axis 1 with size 12\n"
    )
    # the controller fixed, the same folder: flown (the failed campaign left no shard to resume)
    assert campaign.main(base + ["--controller", f"{BATCHED}:paper_law", "--out", str(out)]) == 0
    capsys.readouterr()
    assert campaign.main(base + ["--controller", f"{BATCHED}:nothing", "--out", str(tmp_path / "n")]) == 2
    assert capsys.readouterr().err.endswith("has no function 'nothing'\n")
    assert not (tmp_path / "n").exists()


def test_scheduler_refuses_a_controller_file(tmp_path, capsys):
    argv = ["--fail", "1", "--controller", USER, "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "o")]
    assert campaign.main(argv) == 2
    err = capsys.readouterr().err
    assert "with --scheduler: the cluster's workers import the controller" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_the_controllers_file_is_in_the_campaigns_hash(tmp_path):
    """A changed controller file is another campaign: its shards are not resumed."""
    ctl = tmp_path / "ctl.py"
    ctl.write_text("def make(failed, airframe):\n    return lambda x, sp, t: [400.0] * airframe.n_rotors\n")
    cfg = CampaignConfig(sets=((1,),), runs=2, controller=f"{ctl}:make")
    h = config_hash(cfg)
    store = ShardStore.open(tmp_path / "out", cfg, 2)
    store.begin()
    (store.folder / "shard-000000.jsonl").write_text("{}\n")  # a shard there (unread: refused before)
    ctl.write_text(ctl.read_text() + "# changed\n")
    from hexfail_mj.cluster import shards

    shards_before = shards.controller_digest(cfg.controller)
    assert config_hash(cfg) != h and shards_before is not None
    with pytest.raises(shards.ShardStoreError, match="controller_code"):
        ShardStore.open(tmp_path / "out", cfg, 2)


def test_dask_workers_import_the_controller_file_and_report_its_errors(tmp_path, capsys, monkeypatch):
    """On a local Dask cluster the workers import the controller by its path (given relative to here):
    the healthy run's shard flies and is kept, the other's error is the in-process one, naming the
    campaign's run (1, the first of its shard), the flight time and the user's line; exit 2."""
    monkeypatch.chdir(HERE.parent)
    line = next(i for i, t in enumerate(BATCHED.read_text().splitlines(), 1) if "no mixer without" in t)
    out = tmp_path / "d"
    argv = ["--fail", "none", "--fail", "1", "--runs", "1", "--duration", "0.5", "--kill-window", "0.1,0.2",
            "--shard-size", "1", "--controller", "tests/batched_controller.py:raising_when_told", "--out", str(out)]
    assert campaign.main(argv + ["--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(
        r"python -m hexfail_mj\.campaign: error: --controller 'tests/batched_controller\.py:raising_when_told': "
        rf"run 1: make raised at t = 0\.1\d\d s \(tests/batched_controller\.py:{line}\): ValueError: no mixer "
        rf"without motor 1; the shards finished before it are kept in {re.escape(str(out / 'shards'))}\n", err), err
    assert [f.name for f in (out / "shards").glob("shard-*")] == ["shard-000000.jsonl"]
    assert not (out / "campaign.json").exists()


def test_clipped_commands_are_counted_per_run(tmp_path, capsys):
    """A controller commanding motor 6 below 0 and motor 5 above omega_max: each run's clipped rotor
    commands in runs.csv, their sum in campaign.json, each equal to fly's count of the same run."""
    out = tmp_path / "k"
    argv = ["--fail", "none", "--runs", "2", "--duration", "0.3", "--out", str(out), "--json",
            "--controller", f"{HERE / 'user_controller.py'}:negative"]  # fmt: skip
    assert campaign.main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    lines = (out / "runs.csv").read_text().splitlines()
    assert lines[0].endswith(",clipped_commands")
    counts = [int(t.rsplit(",", 1)[1]) for t in lines[1:]]
    cfg = campaign._parse(argv)[0]
    assert counts == [_fly_run(cfg, s).clipped_commands for s in draw_scenarios(cfg)]
    assert counts[0] > 0 and summary["clipped_commands"] == sum(counts)


def test_indi_campaign_keeps_one_controller_per_run():
    """``--controller indi`` (a Python built-in whose filters are a flight's) flies each run with a
    controller of its own: each run is fly's (before, one factory for all runs mixed their filters)."""
    cfg = CampaignConfig(sets=((1,),), runs=2, seed=1, duration_s=1.0, kill_window_s=(0.3, 0.5), controller="indi")
    scen = draw_scenarios(cfg)
    res = fly_shard(cfg, scen, threads=2)
    for i, s in enumerate(scen):
        np.testing.assert_array_equal(res.acc[i], _fly_run(cfg, s).acc)
