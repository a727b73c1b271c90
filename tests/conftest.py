"""Shared fixtures. MUJOCO_GL must be chosen before mujoco is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import pytest  # noqa: E402

from hexfail_mj.analysis.airframe import PAPER, Airframe  # noqa: E402


@pytest.fixture(scope="session")
def p() -> Airframe:
    """Table 1 parameters with the project's defaults."""
    return PAPER


@pytest.fixture(scope="session")
def K(p):
    from hexfail_mj.analysis.lqr import design_lqr

    return design_lqr(p=p).K


# Scheduling on every core (`make test`: pytest-xdist, `-n auto --dist loadgroup --no-loadscope-reorder`).
# A work unit goes to one worker whole. Tests that share a module-scoped fixture (a flight, a campaign, a video)
# are one unit, so it is made once; every other test function is a unit of its own (its parameters together),
# so that a long file no longer makes the tail of the run on one worker. A module that caches in Python
# (functools) stays one unit. Units of the slowest tests are sent first (FIRST, measured with --durations):
# a long test started last would keep one worker busy while the other idles.

#: Module fixtures cheap enough to make on each worker that uses them (they do not join tests into one unit).
SHARED_PER_WORKER = {"local_cluster", "tiny"}
#: Parametrized tests whose parameter values are units of their own: {function: parameters}.
SPLIT_BY = {"test_resume_from_every_state_ends_with_the_same_files": ("mode", "state")}
#: The slowest tests' units first (module::function), slowest first: docs/development.md's table.
FIRST = (
    "test_bench.py::test_bench_quick_json_shape",
    "test_simulate.py::test_reproduce_writes_figures",
    "test_compile.py::test_kernels_compiled_by_the_second_process_are_what_the_loop_calls_and_inlines",
    "test_cluster.py::test_scheduler_started_apart_with_ctrl_c_and_resume",
    "test_cluster.py::test_resume_from_every_state_ends_with_the_same_files",
    "test_cluster.py::test_two_local_workers_match_in_process",
    "test_cluster.py::test_ctrl_c_while_the_local_cluster_starts",
    "test_bench.py::test_precompile_reports_every_entry_point_and_a_second_run_compiles_nothing",
    "test_public_api.py::test_readme_python_example_runs",
    "test_user_campaign.py::test_dask_workers_import_the_controller_file_and_report_its_errors",
    "test_wobble.py::test_reproduce_sweep_writes_figures_and_table",
    "test_cluster.py::test_in_process_campaign_does_not_import_dask",
    "test_compare.py::test_compare_video_grid",
    "test_compile.py::test_every_flight_and_a_campaign_share_one_compiled_loop_per_variant",
    "test_user_campaign.py::test_campaign_of_a_user_controller_equals_fly_run_for_run",
    "test_compile.py::test_two_processes_compiling_at_once_leave_a_cache_both_signatures_load_from",
    "test_cluster.py::test_killed_worker_costs_only_its_shard",
    "test_actuator_lqr.py::test_critical_spin_rate_of_both_designs",
    "test_viewer.py::test_viewer_starts_and_steps_under_xvfb",
    "test_compare.py::test_documented_compare_table_is_what_the_controllers_fly",
    "test_video.py::test_render_video_after_mujoco_was_imported_first",
    "test_actuator_lqr.py::test_indi_case_1_held_by_the_bounded_inversion",
    "test_actuator_lqr.py::test_indi_holds_the_paper_vehicle_healthy_and_releases_yaw_in_case_5",
    "test_env.py::test_check_env_passes",
)


def _units(items):
    """Each item's unit name: module fixtures shared (connected components), else its function."""
    import re

    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            a = parent[a]
        return a

    keys = []
    for item in items:
        mod = item.nodeid.split("::")[0]
        fn = getattr(item, "originalname", item.name)
        src = getattr(getattr(item, "module", None), "__file__", None)
        if src and mod not in _cached_modules:
            _cached_modules[mod] = bool(re.search(r"lru_cache|functools\.cache|@cache\b", open(src).read()))
        if _cached_modules.get(mod):
            keys.append((mod, mod))
            continue
        unit = f"{mod}::{fn}"
        if fn in SPLIT_BY and hasattr(item, "callspec"):
            unit += "[" + "-".join(str(item.callspec.params.get(name)) for name in SPLIT_BY[fn]) + "]"
        defs = getattr(item, "_fixtureinfo", None)
        for name in item.fixturenames:
            fdefs = defs.name2fixturedefs.get(name) if defs else None
            if fdefs and fdefs[-1].scope == "module" and name not in SHARED_PER_WORKER:
                parent[find(unit)] = find(f"{mod}::fixture:{name}")
        keys.append((mod, unit))
    return [find(u) if not u == m else m for m, u in keys]


_cached_modules: dict = {}


def pytest_collection_modifyitems(config, items):
    # the units are made where the tests are collected: on each xdist worker, where xdist has set option.dist to
    # "no" and option.loadgroup to whether the run is --dist loadgroup (the controller schedules the workers' order)
    if not (getattr(config.option, "loadgroup", False) or getattr(config.option, "dist", "no") == "loadgroup"):
        return
    units = _units(items)
    rank = {}
    for item, unit in zip(items, units, strict=True):
        if not any(item.iter_markers("xdist_group")):
            item.add_marker(pytest.mark.xdist_group(unit))
        fn = item.nodeid.split("[")[0]
        r = next((i for i, f in enumerate(FIRST) if fn.endswith(f)), len(FIRST))
        rank[unit] = min(rank.get(unit, r), r)
    order = {u: i for i, u in enumerate(dict.fromkeys(units))}
    items[:] = [it for _, it in sorted(zip(units, items, strict=True), key=lambda t: (rank[t[0]], order[t[0]]))]
