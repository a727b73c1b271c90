"""A second process that compiles some of a loop's kernels into numba's cache while this one compiles the rest.

numba compiles one function at a time, each callee while its caller is typed: a first flight's compile
(``python -m hexfail_mj.bench``, ``compile_s``) ran on one core of two. An entry point compiled with
``kernel(beside=...)`` (:func:`~hexfail_mj.core.loops.run_span`) names callees, with the argument types it
calls them with; when it compiles, :func:`start` hands those to a second process, which compiles them into the
same cache while this one types the control step: first the controller's command, which this process reaches
about 2 s in, then from the loop's end backwards (the plant, the record, the metrics), which it reaches last.
Each kernel's lock (:func:`~hexfail_mj.core.jit.kernel_lock`) decides who compiles it: the first to reach it,
the other then loads it from the cache (LLVM still inlines it, :func:`~hexfail_mj.core.jit.kernel`), so the
machine code is the same whoever compiled what (``tests/test_compile.py``), and nothing is compiled twice. A
first ``fly --fail 1,3,5 --duration 1`` from an empty cache, three runs of each interleaved on this project's
2-core machine: 17.2-20.0 s in one process, 14.4-15.7 s with a second interpreter, 11.5-14.6 s with a fork
(:func:`start`). The second process is started only where there is a second core (``os.sched_getaffinity``)
and ``HEXFAIL_MJ_COMPILE_PROCESSES`` is not ``1``.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import pickle
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

__all__ = ["processes", "start", "finish", "main"]

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])
_MAIN = "import sys; from hexfail_mj.core.beside import main; sys.exit(main())"


def processes() -> int:
    """How many processes compile a loop, 1 or 2: ``HEXFAIL_MJ_COMPILE_PROCESSES`` if set (1: this one
    alone; more: 2, there is one second process), else 2 where this process may run on two cores or more."""
    value = os.environ.get("HEXFAIL_MJ_COMPILE_PROCESSES", "").strip()
    if value.isdigit() and int(value) >= 1:
        return min(int(value), 2)
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return 2 if cores >= 2 else 1


class _Forked:
    """The second process made by ``os.fork`` (what :func:`finish` needs of a ``subprocess.Popen``)."""

    def __init__(self, pid: int):
        self.pid, self.returncode = pid, None

    def poll(self):
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def terminate(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGTERM)

    def wait(self) -> int:
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self.returncode


def start(jobs):
    """Start the second process on ``jobs`` (``[(kernel, argument types), ...]``, compiled in this
    order); None (nothing started) with one process (:func:`processes`), no jobs, or where it cannot be
    started.

    A process with one thread forks: the copy has imported everything already and starts compiling at
    once (a new interpreter spent 1.8 s importing numba, MuJoCo and the core first). The copy only
    compiles and writes numba's cache, then leaves by ``os._exit`` (no exit handlers, no buffers of
    this process written twice). A process with other threads (a test runner's, Dask's) starts a new
    interpreter instead, since a fork copies only the calling thread and a lock another thread held
    would stay locked in the copy.
    """
    if processes() < 2 or not jobs:
        return None
    pid = _fork() if threading.active_count() == 1 else None
    if pid is not None:
        if pid == 0:  # the copy
            code = 1
            try:
                _compile(jobs)
                code = 0
            except BaseException:  # noqa: BLE001, S110 - a failed job only leaves it to this process
                pass
            finally:
                os._exit(code)
        return _Forked(pid)
    payload = pickle.dumps([(k.py_func.__module__, k.py_func.__qualname__, tuple(a)) for k, a in jobs])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p))
    try:
        p = subprocess.Popen([sys.executable, "-c", _MAIN], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, env=env, start_new_session=True)  # fmt: skip
        p.stdin.write(payload)
        p.stdin.close()
    except OSError:
        return None
    return p


def _fork() -> int | None:
    """``os.fork()``; None where there is none or it fails. Python 3.12 warns (DeprecationWarning) of a fork
    in a process with native threads (numpy's BLAS has a pool): the copy calls no BLAS."""
    if not hasattr(os, "fork"):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return os.fork()
        except OSError:
            return None


def finish(p) -> None:
    """End the second process once this one has compiled its entry point: by then every kernel it was
    given is in the cache or this process's (what it has left is loading them), so it is stopped."""
    if p is None:
        return
    if p.poll() is None:
        p.terminate()
    p.wait()


def _compile(jobs) -> None:
    for kernel, args in jobs:
        kernel.compile(args)


def main() -> int:
    """The second process as a new interpreter: compile each (module, name, argument types) read from stdin
    (a pickle)."""
    jobs = []
    for module, name, args in pickle.loads(sys.stdin.buffer.read()):
        kernel = importlib.import_module(module)
        for part in name.split("."):
            kernel = getattr(kernel, part)
        jobs.append((kernel, args))
    _compile(jobs)
    return 0
