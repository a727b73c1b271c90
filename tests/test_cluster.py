"""Campaigns in shards: in-process, on a local Dask cluster and on a running scheduler, resumed after Ctrl-C.

Every test compares with one in-process campaign (the reference): a run's result depends on its scenario
only, so the same seed must give the same runs.csv, byte for byte (its metrics are written exactly),
whatever shards, workers or threads fly it. Every cluster here binds 127.0.0.1 only.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from hexfail_mj import campaign
from hexfail_mj.cluster.on_dask import EVENT_TOPIC
from hexfail_mj.cluster.shards import config_hash, default_shard_size, shard_plan
from hexfail_mj.sim.campaign import run_campaign

#: 24 runs in 4 shards of 6 that cut across the sets; motor 1 and 1,3,5 fly 10 s, 1,2,3 crash at once.
ARGS = ["--fail", "1", "--fail", "1,3,5", "--fail", "1,2,3", "--runs", "8", "--duration", "10", "--seed", "7"]
SHARDS = ["--shard-size", "6"]


def _campaign(out, *extra, rc=0):
    assert campaign.main(ARGS + ["--out", str(out), "--json", *extra]) == rc
    return json.loads((out / "campaign.json").read_text())


def _same_results(a, b):
    """Byte-identical runs.csv and campaign.csv; the same per-set summary."""
    assert (a / "runs.csv").read_bytes() == (b / "runs.csv").read_bytes()
    assert (a / "campaign.csv").read_bytes() == (b / "campaign.csv").read_bytes()
    ja, jb = (json.loads((d / "campaign.json").read_text()) for d in (a, b))
    assert ja["sets"] == jb["sets"] and ja["by_acai_sign"] == jb["by_acai_sign"]


def _headers(out):
    return {int(f.stem[6:]): json.loads(f.read_text().splitlines()[0]) for f in (out / "shards").glob("shard-*.jsonl")}


def _interrupt_after(frac):
    """A progress bar that raises KeyboardInterrupt (what Ctrl-C does) once more than ``frac`` of the runs
    have flown (in-process: at the first report of the next shard)."""

    def bar():
        def f(x):
            if x > frac:
                raise KeyboardInterrupt

        return f

    return bar


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("in-process")
    assert campaign.main(ARGS + SHARDS + ["--out", str(out), "--json"]) == 0
    return out


def test_reference_is_sharded_and_exact(reference):
    """4 shard files of 6 runs whose headers name the campaign's hash; runs.csv: one row per run id, in order,
    each metric written so that it reads back as the same float."""
    from hexfail_mj.sim.campaign import CampaignConfig

    summary = json.loads((reference / "campaign.json").read_text())
    assert summary["shards"] == {"size": 6, "total": 4, "loaded": 0, "flown": 4}
    assert summary["executor"] == "in-process"
    cfg = CampaignConfig(sets=((1,), (1, 3, 5), (1, 2, 3)), runs=8, seed=7, duration_s=10.0)
    heads = _headers(reference)
    assert sorted(heads) == [0, 1, 2, 3]
    assert [tuple(h["runs"]) for _, h in sorted(heads.items())] == shard_plan(24, 6)
    assert {h["config_hash"] for h in heads.values()} == {config_hash(cfg)}
    rows = (reference / "runs.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == list(range(24))
    res = run_campaign(cfg)  # the API, no folder: the same numbers as the file
    for line, m in zip(rows[1:], res.metrics, strict=True):
        assert [float(x) for x in line.split(",")[6:] if x] == [float(v) for v in m.values() if v is not None]


def test_default_shard_is_500_simulated_seconds():
    assert default_shard_size(10.0) == 50 and default_shard_size(4.0) == 125 and default_shard_size(600.0) == 1


def test_two_local_workers_match_in_process(reference, tmp_path, monkeypatch):
    """--workers 2: a LocalCluster of two single-threaded processes gives byte-identical results, and its
    workers load the compiled core from numba's cache (no shard compiled); the progress bar ends at 1."""
    seen = []
    monkeypatch.setattr(campaign, "_progress_bar", lambda: seen.append)
    out = tmp_path / "two"
    summary = _campaign(out, *SHARDS, "--workers", "2")
    assert seen[0] == 0 and seen[-1] == 1 and all(0 <= a <= b <= 1 for a, b in zip(seen, seen[1:], strict=False))
    assert summary["executor"] == "LocalCluster, 2 workers" and summary["shards"]["flown"] == 4
    _same_results(reference, out)
    heads = _headers(out)
    assert all(h["compiled"] == 0 for h in heads.values())
    assert len({h["worker"] for h in heads.values()}) == 2  # both workers flew


def test_resume_flies_only_the_missing_shards(reference, tmp_path, monkeypatch, capsys):
    """Ctrl-C after the first shard (6 of 24 runs) has ended, in the second: exit 130, the first kept; the same
    command then loads it, flies the other 3 and ends with the reference's results; the kept file is not rewritten."""
    out = tmp_path / "resumed"
    monkeypatch.setattr(campaign, "_progress_bar", _interrupt_after(6 / 24))
    summary = _campaign(out, *SHARDS, rc=130)
    assert summary["interrupted"] and summary["shards"] == {"size": 6, "total": 4, "loaded": 0, "flown": 1}
    assert "1 of 4 shards kept in" in capsys.readouterr().err
    assert sorted(_headers(out)) == [0]
    first = out / "shards" / "shard-000000.jsonl"
    before = first.stat().st_mtime_ns, first.read_bytes()
    monkeypatch.undo()
    summary = _campaign(out)  # no --shard-size: the folder's
    assert summary["shards"] == {"size": 6, "total": 4, "loaded": 1, "flown": 3} and not summary["interrupted"]
    assert "resuming: 1 of 4 shards already flown" in capsys.readouterr().err
    assert (first.stat().st_mtime_ns, first.read_bytes()) == before
    _same_results(reference, out)
    rate = summary["sim_s_per_wall_s"]
    summary = _campaign(out)  # all there: nothing flown, the same files, the rate of the runs flown before
    assert summary["shards"]["flown"] == 0 and (summary["sim_s_per_wall_s"], summary["sim_s_per_wall_s_of"]) == (
        rate,
        "earlier",
    )
    _same_results(reference, out)


@pytest.fixture(scope="module")
def local_cluster():
    """A LocalCluster of two single-threaded worker processes on 127.0.0.1, and a client of the test's own; its
    scheduler's HTTP routes on a free port (not Dask's 8787, which another cluster on the machine may hold).
    Its workers (and the one started again after a kill) are forked from a forkserver that imported Dask and
    hexfail_mj once, as a campaign's own LocalCluster's are (hexfail_mj.cluster.on_dask.HOST)."""
    import multiprocessing

    import dask
    from distributed import Client, LocalCluster
    from distributed.utils import get_mp_context

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        get_mp_context()  # Dask's forkserver preload, set once, which the next line replaces
        multiprocessing.set_forkserver_preload(["distributed", "hexfail_mj.cluster.on_dask", "hexfail_mj.sim.campaign"])
        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
        ) as cluster, Client(cluster) as client:  # fmt: skip
            yield cluster, client


def test_killed_worker_costs_only_its_shard(reference, tmp_path, local_cluster):
    """SIGKILL the worker that starts shard 0 (of 2, 12 runs each): Dask flies it again on another worker, and
    the campaign ends complete, with the reference's results (which shards of another size gave)."""
    cluster, client = local_cluster
    killed = []

    def kill_first(event):
        _, msg = event
        if msg["event"] == "start" and msg["shard"] == 0 and not killed:
            killed.append(msg["pid"])
            os.kill(msg["pid"], signal.SIGKILL)

    out = tmp_path / "killed"
    client.subscribe_topic(EVENT_TOPIC, kill_first)
    try:
        summary = _campaign(out, "--shard-size", "12", "--scheduler", cluster.scheduler_address)
    finally:
        client.unsubscribe_topic(EVENT_TOPIC)
    events = [msg for _, msg in client.get_events(EVENT_TOPIC)]
    assert killed and summary["shards"] == {"size": 12, "total": 2, "loaded": 0, "flown": 2}
    starts = [e["pid"] for e in events if e["event"] == "start" and e["shard"] == 0]
    ends = [e["pid"] for e in events if e["event"] == "end" and e["shard"] == 0]
    assert len(starts) == 2 and starts[0] == killed[0] and len(ends) == 1 and ends[0] != killed[0]
    _same_results(reference, out)


def test_error_on_a_worker_stops_the_campaign(local_cluster):
    """A shard that raises on its worker (rotors limited to 1 rad/s: no hover trim, found when the worker sets up
    the controller) stops the campaign with that error, named by shard."""
    from hexfail_mj.analysis.airframe import PAPER
    from hexfail_mj.cluster.on_dask import ClusterError
    from hexfail_mj.sim.campaign import CampaignConfig

    cfg = CampaignConfig(sets=((1,),), runs=2, duration_s=0.1, airframe=PAPER.replace(omega_max=1.0))
    with pytest.raises(ClusterError, match=r"^shard 0: NoHoverTrimError: no hover trim with rotors none failed"):
        run_campaign(cfg, scheduler=local_cluster[0].scheduler_address)


def _wait_for(path, proc, what):
    for _ in range(600):  # 60 s at most
        if path.exists() and path.stat().st_size > 0:
            return
        assert proc.poll() is None, f"{what} exited: {proc.returncode}"
        time.sleep(0.1)
    raise AssertionError(f"{what} did not start")


def test_scheduler_started_apart_with_ctrl_c_and_resume(reference, tmp_path, monkeypatch, capsys):
    """`dask scheduler` and `dask worker` started by the test on 127.0.0.1; --scheduler flies the campaign there.
    Ctrl-C after the first shard keeps the shards that finished (exit 130; one worker thread flies one shard at
    a time, so more than 6 of 24 runs flown means shard 0 has returned); the same command flies only the
    others, and the results are the reference's; the worker flew every shard with the cached core."""
    sched_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [
        subprocess.Popen(
            dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--dashboard-address",
                    "127.0.0.1:0", "--scheduler-file", str(sched_file)], stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL
        )
    ]  # fmt: skip
    try:
        _wait_for(sched_file, procs[0], "dask scheduler")
        procs.append(
            subprocess.Popen(
                dask + ["worker", "--scheduler-file", str(sched_file), "--host", "127.0.0.1", "--nthreads", "1",
                        "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            )
        )  # fmt: skip
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        out = tmp_path / "remote"
        monkeypatch.setattr(campaign, "_progress_bar", _interrupt_after(6 / 24))
        summary = _campaign(out, *SHARDS, "--scheduler", address, rc=130)
        kept = summary["shards"]["flown"]
        assert 1 <= kept < 4 and summary["executor"] == address
        assert f"{kept} of 4 shards kept in" in capsys.readouterr().err
        assert len(_headers(out)) == kept
        monkeypatch.undo()
        summary = _campaign(out, "--scheduler", address)
        assert summary["shards"] == {"size": 6, "total": 4, "loaded": kept, "flown": 4 - kept}
        _same_results(reference, out)
        heads = _headers(out)
        assert len({h["worker"] for h in heads.values()}) == 1 and all(h["compiled"] == 0 for h in heads.values())
    finally:  # the worker first, gone before its scheduler (else it waits 8 s for a scheduler to say goodbye to)
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_changed_configuration_is_refused(tmp_path, capsys):
    """A folder keeps the shards of one campaign: another seed, or another shard size, is refused (exit 2, one
    line, the folder unchanged); --fresh discards the old shards and flies the new campaign (in one shard of the
    default size: 500 simulated seconds are 193 runs of 2.6 s)."""
    out = tmp_path / "c"
    small = ["--fail", "1", "--runs", "2", "--duration", "2.6", "--kill-window", "1,1.5", "--out", str(out)]
    assert campaign.main(small + ["--shard-size", "1"]) == 0
    files = {f: f.read_bytes() for f in out.rglob("*") if f.is_file()}
    capsys.readouterr()
    assert campaign.main(small + ["--seed", "3"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"python -m hexfail_mj.campaign: error: --out {out} holds shards of another campaign (seed 0 there, 3 here):"
        " rerun with its options, give another --out, or --fresh to discard them\n"
    )
    assert campaign.main(small + ["--shard-size", "2"]) == 2
    assert f"--shard-size 2: --out {out} holds shards of 1 runs; give --shard-size 1 (or none)" in (
        capsys.readouterr().err
    )
    assert {f: f.read_bytes() for f in out.rglob("*") if f.is_file()} == files
    assert campaign.main(small + ["--seed", "3", "--fresh", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["seed"] == 3 and summary["shards"] == {"size": 193, "total": 1, "loaded": 0, "flown": 1}


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--shard-size", "0"], "--shard-size 0: must be between 1 and 100000"),
        (["--workers", "-1"], "--workers -1: must be between 1 and 256 (or 0: no cluster)"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"],
         "--workers and --scheduler: give one (a local cluster, or the scheduler of a running one)"),
        (["--scheduler", "127.0.0.1"], "--scheduler '127.0.0.1': expected an address like tcp://HOST:PORT"),
    ],
)  # fmt: skip
def test_bad_cluster_options(tmp_path, capsys, argv, msg):
    assert campaign.main(["--fail", "1"] + argv + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler(tmp_path, capsys):
    """Nothing listens on 127.0.0.1:1: one line naming --scheduler, exit 2, no shard written."""
    import dask.config
    import distributed  # noqa: F401 - its defaults first: set() of a key under a missing "distributed" deletes
    # the whole "distributed" section on exit, the defaults that the import loaded meanwhile with it (later
    # Dask tests in this worker process then fail on KeyError 'distributed')

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert campaign.main(["--fail", "1", "--out", str(tmp_path), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m hexfail_mj.campaign: error: --scheduler tcp://127.0.0.1:1: no scheduler answers")
    assert err.count("\n") == 1 and not (tmp_path / "shards").exists()


def test_in_process_campaign_does_not_import_dask(tmp_path):
    """Dask takes a second to import: a campaign without --workers/--scheduler never imports it."""
    code = (
        "import sys; from hexfail_mj import campaign; "
        f"rc = campaign.main(['--fail', '1', '--runs', '1', '--duration', '0.5', '--kill-window', '0.2,0.2', "
        f"'--out', {str(tmp_path)!r}]); "
        "print(rc, sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[-1] == "0 []"


def test_landing_campaign_resumes_with_its_touchdowns(tmp_path, capsys):
    """A landing campaign's shards keep each run's touchdown: the rerun that loads every shard writes the same
    runs.csv (landing columns included) as the run that flew them, and as one flown in other shards."""
    land = ["--fail", "1", "--runs", "3", "--land", "--seed", "2", "--json"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert campaign.main(land + ["--out", str(a), "--shard-size", "2"]) == 0
    first = (a / "runs.csv").read_bytes()
    assert b"landing_touchdown_speed_m_s" in first.splitlines()[0]
    assert campaign.main(land + ["--out", str(a), "--shard-size", "2"]) == 0
    summary = json.loads((a / "campaign.json").read_text())
    assert summary["shards"]["loaded"] == 2 and summary["shards"]["flown"] == 0
    assert (a / "runs.csv").read_bytes() == first
    assert campaign.main(land + ["--out", str(b), "--shard-size", "3"]) == 0
    assert (b / "runs.csv").read_bytes() == first
    capsys.readouterr()


# ------------------------------------------------------------------ resume in every state, on every executor

#: 6 runs of 1 s in 3 shards of 2 (shard 1 holds a run of each set): a resume's states in a few seconds.
TINY = ["--fail", "1", "--fail", "1,2", "--runs", "3", "--duration", "1", "--kill-window", "0.2,0.4", "--seed", "5",
        "--shard-size", "2", "--json"]  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny campaign flown in-process into a fresh folder: the reference of every resume."""
    out = tmp_path_factory.mktemp("tiny")
    assert campaign.main(TINY + ["--out", str(out)]) == 0
    return out


def _prepare(state, ref, out):
    """``out`` as a run of the tiny campaign left it: nothing, shard 0 alone (Ctrl-C), every shard, or every
    shard with shard 1 cut in the middle of a line (a disk that lost its tail); without runs.csv and
    campaign.csv, which the resume must write again."""
    if state == "nothing":
        return
    shutil.copytree(ref, out)
    for name in ("runs.csv", "campaign.csv"):
        (out / name).unlink()
    shard = out / "shards" / "shard-000001.jsonl"
    if state == "some":
        for i in (1, 2):
            (out / "shards" / f"shard-{i:06d}.jsonl").unlink()
    elif state == "truncated":
        data = shard.read_bytes()
        shard.write_bytes(data[: len(data) // 2])


#: (shards loaded, shards flown) of a resume from each state.
RESUMED = {"nothing": (0, 3), "some": (1, 2), "all": (3, 0), "truncated": (2, 1)}


@pytest.mark.parametrize("mode", ["in-process", "workers", "scheduler"])
@pytest.mark.parametrize("state", list(RESUMED))
def test_resume_from_every_state_ends_with_the_same_files(tiny, tmp_path, capsys, request, state, mode):
    """The same command, rerun from any state of its folder, in-process, with --workers 2 or on a scheduler:
    exit 0, runs.csv and campaign.csv byte-identical to a campaign flown at once. A truncated shard file is
    named on stderr and flown again (its runs as before); when every shard is on disk no cluster starts, and
    campaign.json keeps the rate of the earlier run (sim_s_per_wall_s_of "earlier"), not 0."""
    out = tmp_path / "o"
    _prepare(state, tiny, out)
    executor = {"in-process": [], "workers": ["--workers", "2"]}.get(mode)
    if mode == "scheduler":  # the module's cluster, started for these tests only
        executor = ["--scheduler", request.getfixturevalue("local_cluster")[0].scheduler_address]
    capsys.readouterr()
    assert campaign.main(TINY + ["--out", str(out), *executor]) == 0
    err = capsys.readouterr().err
    summary = json.loads((out / "campaign.json").read_text())
    loaded, flown = RESUMED[state]
    assert summary["shards"] == {"size": 2, "total": 3, "loaded": loaded, "flown": flown}
    assert not summary["interrupted"]
    for name in ("runs.csv", "campaign.csv"):
        assert (out / name).read_bytes() == (tiny / name).read_bytes(), name
    shard = out / "shards" / "shard-000001.jsonl"
    if state == "truncated":
        assert f"python -m hexfail_mj.campaign: {shard}: unreadable (" in err and "flying its runs again" in err
        assert shard.read_text().splitlines()[1:] == (tiny / "shards" / shard.name).read_text().splitlines()[1:]
    else:
        assert "unreadable" not in err
    earlier = json.loads((tiny / "campaign.json").read_text())
    assert earlier["sim_s_per_wall_s"] > 0 and earlier["sim_s_per_wall_s_of"] == "now"
    if state == "all":
        assert summary["sim_s_per_wall_s"] == earlier["sim_s_per_wall_s"]
        assert summary["sim_s_per_wall_s_of"] == "earlier" and summary["executor_start_s"] == 0
    else:
        assert summary["sim_s_per_wall_s"] > 0 and summary["sim_s_per_wall_s_of"] == "now"


def test_nothing_flown_and_no_earlier_rate(tiny, tmp_path):
    """Every shard on disk but no campaign.json to take the rate from: sim_s_per_wall_s is null, not 0."""
    out = tmp_path / "o"
    _prepare("all", tiny, out)
    (out / "campaign.json").unlink()
    assert campaign.main(TINY + ["--out", str(out)]) == 0
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["shards"]["flown"] == 0
    assert summary["sim_s_per_wall_s"] is None and summary["sim_s_per_wall_s_of"] is None


def test_ctrl_c_while_the_local_cluster_starts(tmp_path):
    """The terminal's Ctrl-C (SIGINT to the campaign's whole process group) while --workers 2 starts its
    LocalCluster: one line on stderr, exit 130, nothing written in --out, and no process of the cluster left.
    The campaign runs in a session of its own, as under a terminal, and with SIGINT's default action, as a
    terminal gives it: a shell starts a background job (``make test &``) with SIGINT ignored, which every
    child inherits and Python then keeps (it would finish the campaign); it starts no process before the
    cluster, so its first child python running Dask's LocalCluster (or multiprocessing's) marks the start."""
    import psutil

    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "hexfail_mj.campaign", *TINY, "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    try:
        me, cluster = psutil.Process(proc.pid), []
        for _ in range(6000):  # 60 s at most
            if proc.poll() is not None:
                break
            cluster = [c for c in me.children(recursive=True) if _of_the_cluster(c)]
            if cluster:
                break
            time.sleep(0.01)
        assert cluster, f"no cluster process started (exit {proc.poll()})"
        sessions = {_session(c.pid) for c in cluster} - {None}
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert (proc.returncode, stderr, stdout) == (130, "python -m hexfail_mj.campaign: interrupted\n", "")
    assert list(out.rglob("*")) == []
    left = [p for p in psutil.process_iter() if _session(p.pid) in sessions | {proc.pid} and _running(p)]
    _, alive = psutil.wait_procs(left, timeout=30)  # the cluster's processes end with it
    assert [p.pid for p in alive if _running(p)] == []


def _of_the_cluster(process) -> bool:
    import psutil

    try:
        line = " ".join(process.cmdline())
    except psutil.Error:  # gone meanwhile
        return False
    return "LocalCluster" in line or "multiprocessing" in line


def _running(process) -> bool:
    """Whether ``process`` still runs (an ended process whose parent died waits as a zombie for init)."""
    import psutil

    try:
        return process.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _session(pid):
    try:
        return os.getsid(pid)
    except OSError:
        return None
