"""A second process that compiles some of a loop's kernels into numba's cache while this one compiles the rest.

numba compiles one function at a time, each callee while its caller is typed: a first flight's compile
(``python -m hexfail_mj.bench``, ``compile_s``) ran on one core of two. An entry point compiled with
``kernel(beside=...)`` (:func:`~hexfail_mj.core.loops.run_span`) names the callees it reaches last, with the
argument types it calls them with; when it compiles, :func:`start` hands those to a second Python process
(:func:`main`), which compiles them into the same cache, in the opposite order, while this process types the
control step. Each kernel's lock (:func:`~hexfail_mj.core.jit.kernel_lock`) decides who compiles it: the first
to reach it, the other then loads it from the cache (LLVM still inlines it,
:func:`~hexfail_mj.core.jit.kernel`), so the machine code is the same whoever compiled what
(``tests/test_compile.py``), and nothing is compiled twice. The second process is started only where there is
a second core (``os.sched_getaffinity``) and ``HEXFAIL_MJ_COMPILE_PROCESSES`` is not ``1``.
"""

from __future__ import annotations

import importlib
import os
import pickle
import subprocess
import sys
from pathlib import Path

__all__ = ["processes", "start", "finish", "main"]

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])
_MAIN = "import sys; from hexfail_mj.core.beside import main; sys.exit(main())"


def processes() -> int:
    """How many processes compile a loop: ``HEXFAIL_MJ_COMPILE_PROCESSES`` if set (1: this one alone), else 2
    where this process may run on two cores or more, else 1."""
    value = os.environ.get("HEXFAIL_MJ_COMPILE_PROCESSES", "").strip()
    if value.isdigit() and int(value) >= 1:
        return int(value)
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


def start(jobs) -> subprocess.Popen | None:
    """Start the second process on ``jobs`` (``[(kernel, argument types), ...]``, compiled in reverse
    order); None (nothing started) with one process (:func:`processes`), no jobs, or where Python cannot
    start one."""
    if processes() < 2 or not jobs:
        return None
    payload = pickle.dumps([(k.py_func.__module__, k.py_func.__qualname__, tuple(a)) for k, a in reversed(jobs)])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p))
    try:
        p = subprocess.Popen([sys.executable, "-c", _MAIN], stdin=subprocess.PIPE,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                             start_new_session=True)  # fmt: skip
        p.stdin.write(payload)
        p.stdin.close()
    except OSError:
        return None
    return p


def finish(p: subprocess.Popen | None) -> None:
    """End the second process once this one has compiled its entry point: by then every kernel it was
    given is in the cache or this process's (what it has left is loading them), so it is stopped."""
    if p is None:
        return
    if p.poll() is None:
        p.terminate()
    p.wait()


def main() -> int:
    """The second process: compile each (module, name, argument types) read from stdin (a pickle)."""
    jobs = pickle.loads(sys.stdin.buffer.read())
    for module, name, args in jobs:
        kernel = importlib.import_module(module)
        for part in name.split("."):
            kernel = getattr(kernel, part)
        kernel.compile(args)
    return 0
