"""The benchmark runs and reports every figure (its numbers are not checked: machines are noisy)."""

import json

from hexfail_mj.bench import main


def test_bench_quick_json_shape(capsys):
    assert main(["--quick", "--json"]) == 0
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
    assert out["video"]["frames"] == 301 and all(v > 0 for v in out["video"].values())


def test_bench_bad_input(capsys):
    assert main(["--repeats", "0"]) == 2
    assert "--repeats must be >= 1" in capsys.readouterr().err
