"""The benchmark runs and reports every figure (its numbers are not checked: machines are noisy)."""

import json

from hexfail_mj import bench
from hexfail_mj.bench import main


def test_bench_quick_json_shape(capsys, monkeypatch, tmp_path):
    """Every figure is reported; and the cold start it measures is what a user meets: with an empty
    numba cache the core compiles and one line on stderr says so; the next process loads the cached
    machine code and says nothing (the cache is keyed by the core's sources). One cold compile serves
    both (each costs a minute on a loaded machine), so the bench's is flown in a folder seen here."""
    said = []
    cold_start = bench.compile_and_startup
    monkeypatch.setattr(
        bench, "compile_and_startup", lambda **kw: cold_start(cache_dir=tmp_path / "cache", stderr=said, **kw)
    )
    assert main(["--quick", "--json"]) == 0  # its fly processes exit 0 (a failed one raises)
    first, second = said
    assert "compiling the flight core once" in first
    assert "compiling" not in second
    assert any((tmp_path / "cache").rglob("*.nbi"))
    out = json.loads(capsys.readouterr().out)
    keys = {"bare_step_us", "closed_loop_step_us", "closed_loop_ratio", "campaign", "video", "analysis_all_s"}
    keys |= {"flight_setup_ms", "flight_us_per_step", "real_time_factor", "analysis_cli_s"}
    keys |= {"c_step_us", "c_step_timers_us", "closed_loop_vs_c", "compile_s", "startup_s"}
    assert keys <= set(out)
    assert [c["n_sims"] for c in out["campaign"]] == [32, 64]
    assert [(c["airframe"], c["n_sims"]) for c in out["campaign_octo"]] == [("octo-x", 32)]  # n rotors as data
    assert {"closed_loop_step_us", "c_step_us", "closed_loop_vs_c"} <= set(out["closed_loop_octo"])
    controllers = out["closed_loop_controllers"]  # each compiled controller's loop against the C loop
    assert set(controllers) == {"paper", "paper-actuator", "px4", "none", "indi", "indi-realistic"}
    assert all(c["closed_loop_vs_c"] > 0 for c in controllers.values())
    assert {
        "n_sims",
        "sim_s_per_wall_s",
        "ceiling_sim_s_per_wall_s",
        "ratio",
        "physics_share",
        "ratio_nstep",
        "ratio_flying",
        "ceiling_nstep_sim_s_per_wall_s",
        "ceiling_flying_sim_s_per_wall_s",
    } <= set(out["campaign"][0])
    assert {"physics_s", "render_s", "encode_s", "total_s"} <= set(out["video"])
    u = out["user_campaign"]  # a user controller's campaign, per run and batched, against the compiled one
    assert u["n_runs"] == 16 and set(u["step_us"]) == {"paper", "per_run", "batched"}
    assert {"per_run_vs_paper", "batched_vs_paper", "per_run_vs_batched"} <= set(u)
    assert out["video"]["frames"] == 91 and all(v > 0 for v in out["video"].values())  # --quick: 3 s at 30 fps
    assert set(out["compile_s"]) == {"fly"} and out["startup_s"] > 0  # --quick: fly's cold start alone
    assert {"cold_fly_s", "cold_vs_warm"} <= set(out)


def test_bench_bad_input(capsys):
    assert main(["--repeats", "0"]) == 2
    assert "--repeats must be >= 1" in capsys.readouterr().err


def test_precompile_reports_every_entry_point_and_a_second_run_compiles_nothing():
    """``python -m hexfail_mj.precompile --json`` (what ``bench`` times per entry point, ``compile_s``):
    both loops of :mod:`hexfail_mj.core.features` and both campaign kernels; run again, everything loads
    from numba's cache. The suite's cache is warm after ``make install`` (its precompile was the first
    run): then this run is the second, and compiles nothing; in a cache it finds cold, it runs twice."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "hexfail_mj.precompile", "--json"]
    runs = [subprocess.run(cmd, capture_output=True, text=True, timeout=900)]
    assert runs[0].returncode == 0, runs[0].stderr
    if any(v["compiled"] for v in json.loads(runs[0].stdout).values()):
        runs.append(subprocess.run(cmd, capture_output=True, text=True, timeout=900))
        assert runs[1].returncode == 0, runs[1].stderr
    first, again = json.loads(runs[0].stdout), json.loads(runs[-1].stdout)
    assert list(first) == list(again) == ["fly", "replan", "python_controller", "python_controller_noise",
                                          "eom_command", "campaign", "campaign_every_feature"]  # fmt: skip
    assert not any(v["compiled"] for v in again.values())
    assert "loading the flight core from numba's cache" in runs[-1].stderr
