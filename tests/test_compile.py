"""How the core compiles: one specialisation per kernel and loop variant (:mod:`hexfail_mj.core.features`), the
hot kernels inlined into the loop, and numba's cache safe with two processes compiling at once."""

import json
import os
import re
import subprocess
import sys
import textwrap

import numpy as np

from hexfail_mj.core import jit


def test_only_the_entry_point_called_from_c_has_a_c_wrapper():
    """numba's C wrapper of an entry point takes every field of its NamedTuples as an argument and costs
    compile time: batch_span (called by MuJoCo's batch) has one, run_span (called from Python) and the
    Python copy of an internal kernel have only the CPython wrapper, internal kernels neither."""
    from hexfail_mj.core.batch_span import batch_spans
    from hexfail_mj.core.loops import run_span
    from hexfail_mj.core.step import control_step

    def wrappers(d):
        opts = d.targetoptions
        return not opts.get("no_cpython_wrapper", False), not opts.get("no_cfunc_wrapper", False)

    assert [wrappers(b) for b in batch_spans()] == [(True, True), (True, True)]
    assert wrappers(run_span) == (True, False)
    assert wrappers(control_step) == (False, False)
    assert wrappers(control_step.from_python()) == (True, False)


def test_every_flight_and_a_campaign_share_one_compiled_loop_per_variant():
    """The paper controller's flight, a landing, PX4's, INDI's, a re-planning flight with the residual
    detector and a campaign of the paper's and of PX4's fly one compilation of each kernel per loop variant
    (:mod:`hexfail_mj.core.features`: the paper's flight, every feature): constants passed between kernels
    do not specialise them (numba made run_span(0, ...) and run_span(i, ...) two compilations of the loop,
    desaturate five), and the two signatures of a kernel differ in the Features type alone. In a fresh
    process: other tests call kernels from Python with other argument types."""
    code = """
        import importlib, pkgutil, re
        import hexfail_mj.core as core
        from hexfail_mj.analysis.failures import parse_failures
        from hexfail_mj.sim.batch import run_batch
        from hexfail_mj.sim.campaign import CampaignConfig, draw_scenarios
        from hexfail_mj.core import jit
        from hexfail_mj.core.batch_span import batch_spans
        from hexfail_mj.core.loops import run_span
        from hexfail_mj.sim.flight import FlightConfig, fly

        fly(FlightConfig(failed=(1, 3, 5), at_s=0.1, duration_s=0.3))
        fly(FlightConfig(failed=(1, 3, 5), at_s=0.1, duration_s=0.3, land=True, land_after_s=0.1))
        fly(FlightConfig(failed=(1,), controller="px4", at_s=0.1, duration_s=0.3))
        fly(FlightConfig(failed=(1,), controller="indi", at_s=0.1, duration_s=0.3))
        fly(FlightConfig(failures=parse_failures("1@0.05:0.5,3@0.1"), detect="residual", duration_s=0.3))
        cfg = CampaignConfig(sets=((1, 3, 5),), runs=2, seed=0, duration_s=0.3, kill_window_s=(0.1, 0.2))
        run_batch(draw_scenarios(cfg), duration_s=0.3)
        run_batch(draw_scenarios(cfg), duration_s=0.3, controller="px4")
        many, variants = {}, {}
        for m in pkgutil.iter_modules(core.__path__):
            mod = importlib.import_module(f"hexfail_mj.core.{m.name}")
            for name, v in vars(mod).items():
                if isinstance(v, jit._Kernel) and v.py_func.__module__ == mod.__name__ and len(v.signatures) > 1:
                    many[f"{m.name}.{name}"] = len(v.signatures)
                    variants[name] = len({re.sub(r"Features\\([^)]*\\)", "F", str(s)) for s in v.signatures})
        print(len(run_span.signatures), [len(b.signatures) for b in batch_spans()], many["loops.run_span"],
              set(variants.values()))
    """
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "2 [1, 1] 2 {1}"


def _mangled(fn) -> str:
    """The start of numba's (Itanium) mangled name of the functions compiled from Python function ``fn``
    (or of every function of module ``fn``)."""
    dotted = fn.__name__ if isinstance(fn, type(os)) else f"{fn.__module__}.{fn.__qualname__}"
    return "_ZN" + "".join(f"{len(p)}{p}" for p in dotted.split("."))


def test_the_hot_kernels_are_inlined_into_the_compiled_loop():
    """Every ``kernel(inline=True)`` is marked ``alwaysinline`` for LLVM, which inlines it into the loop:
    the loop's code calls none of them (an out-of-line call passes each array of Runs field by field),
    nor the selection of an optional part (:func:`hexfail_mj.core.features.when`), in both loop variants.
    The marks are on the code that callers link, so they hold for kernels loaded from numba's cache too.
    The control: the loop with every feature does call ``detect`` and ``sense``, ordinary kernels."""
    from hexfail_mj.core import controllers, detector, features, indi, loops, paper_controller, reduce, sensors, step
    from hexfail_mj.sim.flight import FlightConfig, fly

    fly(FlightConfig(failed=(1, 3, 5), at_s=0.05, duration_s=0.1))
    fly(FlightConfig(failed=(1,), controller="indi", at_s=0.05, duration_s=0.1))
    inline = [
        v.py_func
        for mod in (controllers, indi, loops, paper_controller, reduce, step)
        for v in vars(mod).values()
        if isinstance(v, jit._Kernel) and v.py_func.__module__ == mod.__name__ and v._always_inline
    ]
    assert {f.__name__ for f in inline} >= {"control_step", "plant_step", "command_at", "measure", "indi_command_at"}
    calls = {}
    for sig, cres in loops.run_span.overloads.items():
        plant = next(str(t) for t in sig if str(t).startswith("Plant("))
        ir = str(cres.library._get_module_for_linking().get_function(cres.fndesc.mangled_name))
        variant = "paper flight" if "Features(none x 5)" in plant else "every feature"
        calls[variant] = re.findall(r"call [^@]*@(\S+)\(", ir)
    assert sorted(calls) == ["every feature", "paper flight"]
    for variant, names in calls.items():
        for fn in inline:
            assert not [c for c in names if c.startswith(_mangled(fn))], (variant, fn.__name__)
        assert not [c for c in names if c.startswith(_mangled(features))], variant
    for fn in (detector.detect, sensors.sense):
        assert [c for c in calls["every feature"] if c.startswith(_mangled(fn))], fn.__name__
        assert not [c for c in calls["paper flight"] if c.startswith(_mangled(fn))], fn.__name__


def test_an_internal_kernel_called_from_python_gives_what_compiled_code_gets():
    """A kernel compiled for compiled callers alone (no CPython wrapper) still runs from Python, through
    its copy with the wrapper."""
    from hexfail_mj.core.state import rotation

    assert isinstance(rotation, jit._Internal) and rotation.targetoptions["no_cpython_wrapper"]
    q = np.array([0.0, 0.0, 0.0, np.cos(0.3), 0.0, 0.0, np.sin(0.3)])  # yaw 0.6 rad about z
    R = np.zeros((3, 3))
    rotation(q, R)
    c, s = np.cos(0.6), np.sin(0.6)
    np.testing.assert_allclose(R, [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-15)


_MODULE = """
import numpy as np
from hexfail_mj.core.jit import kernel

@kernel
def scaled(x, a):
    return x[0] * a

@kernel(python=True)
def twice(x, a):
    return 2.0 * scaled(x, a)
"""


def _run(code, tmp_path, **kw):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)  # fmt: skip


def test_a_compilation_holds_its_kernels_lock(tmp_path):
    """While a kernel compiles, another process cannot take that kernel's lock (it would wait): two
    processes never write numba's index of one kernel at once. The caller's lock is held while its callee
    compiles, the callee's is free before and after, and other kernels' locks are free throughout."""
    (tmp_path / "lockmod.py").write_text(_MODULE)
    code = """
        import os, subprocess, sys
        from numba.core import event
        from hexfail_mj.core import jit
        import numpy as np, lockmod
        seen = []
        probe = ("import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\\ntry:\\n"
                 "    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)\\nexcept BlockingIOError:\\n    sys.exit(7)")
        def held(kernel):
            return subprocess.run([sys.executable, "-c", probe, jit._lock_path(kernel)]).returncode
        class Probe(event.Listener):
            def on_start(self, e):
                seen.append((e.data["dispatcher"].py_func.__name__, held(lockmod.twice), held(lockmod.scaled)))
            def on_end(self, e):
                pass
        event.register("numba:compile", Probe())
        assert lockmod.twice(np.array([1.5]), 2.0) == 6.0
        print(seen, held(lockmod.twice), held(lockmod.scaled))
    """
    p = _run(code, tmp_path)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    # twice compiles holding its own lock (scaled's free), then scaled inside it, holding both
    assert out.strip() == "[('twice', 7, 0), ('scaled', 7, 7)] 0 0"


def test_kernels_compiled_by_the_second_process_are_what_the_loop_calls_and_inlines(tmp_path):
    """The kernels :mod:`hexfail_mj.core.beside` compiles for a loop, each for the argument types
    ``run_span`` names for it (``loops._compiled_beside``), are the ones the loop calls: compiled first by the
    second process (a new interpreter: this one has a second thread) into a cache that lacks them, the loop
    and its control step then load each of them (a cache hit, no compilation of their own, one signature),
    LLVM inlines those marked inline all the same (the loop's code calls none of them), and the flight's
    record is the one of a loop compiled in one process, bit for bit. The cache is a copy of this
    installation's without the loop, its control step and those kernels, so that only they compile."""
    import shutil

    cache = tmp_path / "cache" / f"hexfail_mj-{os.path.basename(jit.CACHE_DIR).rsplit('-', 1)[1]}"
    if os.path.isdir(jit.CACHE_DIR):
        shutil.copytree(jit.CACHE_DIR, cache, ignore=shutil.ignore_patterns("locks"))
    code = """
        import json, os, re, sys, threading, time, numba, numpy as np
        from pathlib import Path
        from numba.core import event
        from hexfail_mj.core import beside, jit, loops
        from hexfail_mj.core.step import control_step
        from hexfail_mj.sim.flight import FlightConfig, finish_flight, prepare_flight
        fs = prepare_flight(FlightConfig(failed=(1, 3, 5), at_s=0.05, duration_s=0.2))
        head = (fs.model._address, fs.data._address, fs.split)
        args = (0, *head, 0, fs.n_steps + 1, fs.n_steps, 0, *fs.tail)
        jobs = loops._compiled_beside(tuple(numba.typeof(a) for a in args))
        for kernel in [loops.run_span, control_step] + [k for k, _ in jobs]:
            fn = kernel.py_func
            for f in Path(jit.CACHE_DIR).rglob(f"{fn.__module__.rsplit('.', 1)[1]}.{fn.__qualname__}-*"):
                f.unlink()
        os.environ["HEXFAIL_MJ_COMPILE_PROCESSES"] = "2"
        threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
        child = beside.start(jobs)
        assert not isinstance(child, beside._Forked) and child.wait() == 0
        os.environ["HEXFAIL_MJ_COMPILE_PROCESSES"] = "1"
        compiled = []
        class Seen(event.Listener):
            def on_start(self, e):
                compiled.append(e.data["dispatcher"].py_func.__name__)
            def on_end(self, e):
                pass
        event.register("numba:compile", Seen())
        j, reason, steps = loops.fly_loop(*head, fs.n_steps, *fs.tail)
        rec = finish_flight(fs, j, reason, steps)
        (cres,) = loops.run_span.overloads.values()
        ir = str(cres.library._get_module_for_linking().get_function(cres.fndesc.mangled_name))
        calls = re.findall(r"call [^@]*@(\\S+)\\(", ir)
        out = {"compiled": compiled, "jobs": {}}
        for kernel, a in jobs:
            fn = kernel.py_func
            mangled = "_ZN" + "".join(f"{len(p)}{p}" for p in f"{fn.__module__}.{fn.__qualname__}".split("."))
            out["jobs"][fn.__name__] = [kernel.signatures == [a], sum(kernel.stats.cache_hits.values()),
                                        kernel._always_inline, any(c.startswith(mangled) for c in calls)]
        np.savez(sys.argv[1], x=rec.x, omega=rec.omega, acc=rec.acc)
        print(json.dumps(out))
    """
    out = tmp_path / "flight.npz"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code), str(out)], env=env, capture_output=True,
                       text=True, timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout)
    assert {"run_span", "control_step"} <= set(seen["compiled"])
    assert not set(seen["jobs"]) & set(seen["compiled"])
    assert sorted(seen["jobs"]) == sorted(["command_at", "add_residual", "clipped_speeds", "measure", "record",
                                           "plant_step", "end_reason", "landing_end"])  # fmt: skip
    for name, (one_signature, hits, inline, called) in seen["jobs"].items():
        assert one_signature and hits == 1 and not (inline and called), name  # loaded; inlined where marked
    assert {n for n, v in seen["jobs"].items() if v[2]} >= {"command_at", "measure", "plant_step", "end_reason"}
    from hexfail_mj.sim.flight import FlightConfig, fly

    want = fly(FlightConfig(failed=(1, 3, 5), at_s=0.05, duration_s=0.2))
    got = np.load(out)
    for name in ("x", "omega", "acc"):
        np.testing.assert_array_equal(got[name], getattr(want, name), err_msg=name)


def test_two_processes_compiling_at_once_leave_a_cache_both_signatures_load_from(tmp_path):
    """Two processes compile the same kernels for different argument types into one empty cache at the
    same time; a third then loads both compilations and compiles nothing."""
    (tmp_path / "racemod.py").write_text(_MODULE)
    one = """
        import numpy as np, racemod
        x = np.array([3], dtype=np.{dtype})
        print(racemod.twice(x, 2.0))
    """
    procs = [_run(one.format(dtype=t), tmp_path) for t in ("float64", "int64")]
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
        assert float(out) == 12.0
    check = """
        import numpy as np, racemod
        a = racemod.twice(np.array([3.0]), 2.0)
        b = racemod.twice(np.array([3], dtype=np.int64), 2.0)
        print(a, b, sum(racemod.twice.stats.cache_misses.values()), sum(racemod.twice.stats.cache_hits.values()))
    """
    p = _run(check, tmp_path)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert out.split() == ["12.0", "12.0", "0", "2"]


def test_the_paper_flights_loop_flies_as_the_loop_with_every_feature():
    """The loop compiled without the optional parts (:data:`~hexfail_mj.core.features.PAPER_FLIGHT`) is the
    loop with every part for a flight that uses none of them: the same record, bit for bit (a landing in
    wind, with lagged rotors and a disturbance torque, so that every part the paper's flight keeps runs,
    to the touchdown)."""
    from hexfail_mj.analysis.profiles import profile
    from hexfail_mj.core.features import EVERY_FEATURE, PAPER_FLIGHT
    from hexfail_mj.core.loops import fly_loop
    from hexfail_mj.sim.flight import FlightConfig, finish_flight, prepare_flight

    cfg = FlightConfig(failed=(1, 3, 5), at_s=0.2, duration_s=6.0, land=True, land_after_s=0.2,
                       wind_ned_m_s=(2.0, -1.0, 0.0), disturbance_torque_nm=(0.0, 0.0, 0.01),
                       airframe=profile("realistic"))  # fmt: skip
    records, features = [], []
    for forced in (None, EVERY_FEATURE):
        fs = prepare_flight(cfg)
        if forced is not None:
            fs.tail = (fs.tail[0], fs.tail[1]._replace(features=forced)) + fs.tail[2:]
        features.append(fs.tail[1].features)
        j, reason, steps = fly_loop(fs.model._address, fs.data._address, fs.split, fs.n_steps, *fs.tail)
        records.append(finish_flight(fs, j, reason, steps))
    assert features == [PAPER_FLIGHT, EVERY_FEATURE]
    a, b = records
    assert a.end_reason == b.end_reason and np.isfinite(a.touchdown).all()  # it touched down
    for name in ("t_s", "x", "omega", "omega_cmd", "acc", "touchdown"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_loop_that_lacks_a_part_the_flight_uses_raises():
    """Plant.features must come from features_for: a flight with sensor noise flown by the paper flight's
    loop (compiled without the sensor model) stops with RuntimeError naming the part, rather than fly the
    true state."""
    import pytest

    from hexfail_mj.core.features import PAPER_FLIGHT
    from hexfail_mj.core.loops import fly_loop
    from hexfail_mj.sim.flight import FlightConfig, prepare_flight
    from hexfail_mj.sim.noise import load_noise

    fs = prepare_flight(FlightConfig(failed=(1,), at_s=0.05, duration_s=0.1, noise=load_noise("default")))
    assert fs.tail[1].features != PAPER_FLIGHT
    fs.tail = (fs.tail[0], fs.tail[1]._replace(features=PAPER_FLIGHT)) + fs.tail[2:]
    with pytest.raises(RuntimeError, match=r"^sense: this flight loop is compiled without sensors"):
        fly_loop(fs.model._address, fs.data._address, fs.split, fs.n_steps, *fs.tail)
