"""Fly a campaign's shards on a Dask cluster: a ``LocalCluster`` of processes, or an existing scheduler.

Imported only for ``campaign --workers N`` or ``--scheduler tcp://HOST:PORT``
(``distributed`` takes a second to import; the optional extra
``hexfail_mj[cluster]``). Each shard is one Dask task,
:func:`fly_remote`: the shard's scenarios go to a worker, which flies them
with :func:`hexfail_mj.sim.campaign.fly_shard` (MuJoCo's batch, ``threads`` threads)
and sends back the :class:`~hexfail_mj.sim.batch.BatchResult`; this process
writes it (:mod:`hexfail_mj.cluster.shards`), so the workers need no shared
file system. A worker that dies mid-shard loses that shard only: the
scheduler runs it again on another worker (up to Dask's
``distributed.scheduler.allowed-failures``, 3 by default). Every shard logs a
``start``, ``progress`` and ``end`` event, with the worker's pid, on the topic
:data:`EVENT_TOPIC` (``Client.get_events``): the progress bar follows the
shards in flight.

Workers must run the same hexfail_mj (each shard reports a digest of the
code that decides a run's result, and a mismatch stops the campaign) and load
the compiled core from their own numba cache: a worker whose cache is cold
compiles once, on its first shard (``compiled`` in the shard's header).

A Python controller of the user's (``--controller file.py:make``) is imported
by each worker from the file's absolute path: the local cluster's workers
share this machine's files (``--scheduler`` refuses a file: give an installed
``module:function``). Its errors come back from the worker as a value and are
raised here, the one line of an in-process campaign.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid

from .shards import code_digest, process_info

__all__ = ["ClusterError", "SchedulerUnreachable", "OnDask", "fly_remote", "EVENT_TOPIC"]

#: The Dask event topic of the shards' start and end.
EVENT_TOPIC = "hexfail_mj-shard"


class ClusterError(RuntimeError):
    """A shard failed on the cluster (its workers kept dying, or the task raised)."""


class SchedulerUnreachable(ClusterError):
    """``--scheduler`` names no scheduler that answers."""


#: Least wall time between two progress events of a shard [s].
PROGRESS_EVERY_S = 0.5


def fly_remote(cfg, scenarios, threads: int, index: int, token: str = "", first_run: int = 0):
    """The Dask task of shard ``index`` of campaign ``token``: fly ``scenarios`` of ``cfg``; returns the
    :class:`~hexfail_mj.sim.batch.BatchResult` and :func:`~hexfail_mj.cluster.shards.process_info`.

    A Python controller's error (:class:`~hexfail_mj.controllers.ControllerError`) is returned, not
    raised (no worker's error log): the result None, its line in the info's ``controller_error``.
    Logs the events ``start``, ``progress`` (the shard's fraction flown, every
    :data:`PROGRESS_EVERY_S` at most) and ``end`` on :data:`EVENT_TOPIC`.
    """
    from distributed import get_worker

    from ..sim.campaign import fly_shard

    worker, last = get_worker(), [time.monotonic()]

    def log(event: str, **more) -> None:
        worker.log_event(EVENT_TOPIC, {"event": event, "shard": index, "token": token, "pid": os.getpid(), **more})

    def progress(frac: float) -> None:
        if time.monotonic() - last[0] >= PROGRESS_EVERY_S:
            last[0] = time.monotonic()
            log("progress", fraction=frac)

    from ..controllers import ControllerError

    log("start")
    try:
        res = fly_shard(cfg, scenarios, threads, progress=progress, first_run=first_run)
    except ControllerError as e:  # a Python controller's error: returned, for the client to show in one line
        log("end")
        return None, {**process_info(), "controller_error": str(e)}
    log("end")
    return res, process_info()


def _resolved(cfg):
    """``cfg`` with a Python controller's file as an absolute path: the workers import it by path."""
    import dataclasses
    from pathlib import Path

    mod, _, attr = cfg.controller.rpartition(":")
    if not mod.endswith(".py"):
        return cfg
    return dataclasses.replace(cfg, controller=f"{Path(mod).resolve()}:{attr}")


#: The process that runs a campaign's LocalCluster (``python -c HOST N SYS_PATH``): it prints the
#: scheduler's address, then keeps the cluster until its stdin ends (the campaign closed it, or died).
#: No dashboard; the scheduler's own HTTP routes (health, metrics) on a free port of 127.0.0.1, not
#: Dask's 8787 (taken by any other cluster on the machine: a warning of four lines, then another port).
#: The workers are forked from a forkserver that imported Dask and the package once (Dask's default
#: spawns each, which imports them again: 2-3 s of CPU per worker), after the nanny's pre-spawn
#: environment (OMP_NUM_THREADS=1 and the like) is set: the forkserver starts with the first worker.
HOST = r"""
import json, logging, multiprocessing, os, sys
sys.path[:] = json.loads(sys.argv[2])
import dask
from distributed.utils import get_mp_context
dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
get_mp_context()  # Dask's forkserver preload, set once, which the next line replaces
multiprocessing.set_forkserver_preload(["distributed", "hexfail_mj.cluster.on_dask", "hexfail_mj.sim.campaign"])
from distributed import LocalCluster
with LocalCluster(n_workers=int(sys.argv[1]), threads_per_worker=1, processes=True, host="127.0.0.1",
                  dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                  silence_logs=logging.ERROR) as cluster:
    try:
        print(cluster.scheduler_address, flush=True)
    except OSError:  # the campaign is gone
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    else:
        sys.stdin.read()
"""

#: Longest wait for the LocalCluster's process to stop the cluster and exit [s] (then it is killed).
HOST_EXIT_S = 60.0


class OnDask:
    """Shards as Dask tasks on ``workers`` local processes (a ``LocalCluster`` bound to 127.0.0.1,
    one thread each) or on the cluster whose scheduler is at ``scheduler``, from :meth:`start` on
    (a campaign whose shards are all on disk starts no cluster).

    The LocalCluster runs in a process of its own (:data:`HOST`) in a session of its own: the
    terminal's Ctrl-C, sent to every process of its foreground group, reaches only the campaign,
    which stops the cluster. (In this process, the worker processes it spawns, importing, would
    each die of it with a traceback, and the cluster's start would fail with more.)
    """

    def __init__(self, cfg, workers: int = 0, scheduler: str | None = None, threads: int = 1):
        self.cfg, self.threads, self.workers, self.scheduler = _resolved(cfg), threads, workers, scheduler
        self.spec = cfg.controller  # as the user gave it (the workers get the file's absolute path)
        self.host, self.client, self.futures, self.partial = None, None, {}, {}
        self.token = uuid.uuid4().hex[:8]
        self.name = scheduler or f"LocalCluster, {workers} worker{'s' if workers != 1 else ''}"

    def start(self) -> None:
        """Connect to the scheduler (:class:`SchedulerUnreachable` if none answers within Dask's
        ``distributed.comm.timeouts.connect``, 30 s by default), or start the LocalCluster."""
        from distributed import Client

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as e:
                raise SchedulerUnreachable(f"--scheduler {self.scheduler}: no scheduler answers ({e})") from None
        else:
            self.host = subprocess.Popen(
                [sys.executable, "-c", HOST, str(self.workers), json.dumps(sys.path)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                start_new_session=True,
            )
            address = self.host.stdout.readline().strip()  # Ctrl-C here: close() stops the cluster
            if not address:
                raise ClusterError(f"the LocalCluster did not start (its process exited {self.host.wait()})")
            self.client = Client(address, set_as_default=False)
        self.client.subscribe_topic(EVENT_TOPIC, self._on_event)

    def _on_event(self, event) -> None:
        """(In the client's thread.) Note how far a shard of this campaign has flown."""
        msg = event[1]
        if msg.get("token") == self.token and msg.get("event") == "progress":
            self.partial[msg["shard"]] = msg["fraction"]

    def _result(self, fut, index: int):
        from ..controllers import ControllerError

        try:
            res, meta = fut.result()
        except Exception as e:  # noqa: BLE001 - the task's own error, or KilledWorker after the retries
            raise ClusterError(f"shard {index}: {type(e).__name__}: {e}") from None
        if "controller_error" in meta:  # a Python controller failed in a run: its one line, with the spec as given
            raise ControllerError(meta["controller_error"].replace(repr(self.cfg.controller), repr(self.spec), 1))
        if meta["code"] != code_digest():
            raise ClusterError(
                f"shard {index}: worker {meta['worker']} runs another hexfail_mj (code {meta['code']}, "
                f"here {code_digest()}): install the same version on every worker"
            )
        return index, res, meta

    def run(self, todo, scenarios, report):
        """Submit every shard of ``todo`` and yield ``(index, result, meta)`` as each returns;
        ``report(runs)`` is told, now and then, how many runs of the shards in flight have flown."""
        from distributed import as_completed

        if not todo:
            return
        sizes = dict(todo)
        for i, (a, b) in todo:
            fut = self.client.submit(
                fly_remote,
                self.cfg,
                scenarios[a:b],
                self.threads,
                i,
                self.token,
                a,
                key=f"hexfail_mj-shard-{self.token}-{i}",
            )
            self.futures[fut] = i
        pending = as_completed(list(self.futures), loop=self.client.loop)
        while not pending.is_empty():
            ready = pending.next_batch(block=False)
            for fut in ready:
                i = self.futures.pop(fut)
                yield self._result(fut, i)
            flying = set(self.futures.values())
            report(sum(f * (sizes[i][1] - sizes[i][0]) for i, f in list(self.partial.items()) if i in flying))
            if not ready:
                time.sleep(0.1)

    def drain(self) -> list:
        """The shards that finished on the cluster but were not yet taken (after Ctrl-C)."""
        out = []
        for fut, i in list(self.futures.items()):
            if fut.status == "finished":
                del self.futures[fut]
                try:
                    out.append(self._result(fut, i))
                except ClusterError:
                    pass
        return out

    def close(self) -> None:
        """Cancel the shards still queued or flying, then disconnect (and stop the LocalCluster: its
        process, told by the end of its stdin, closes the cluster, finishing its start first)."""
        try:
            if self.client is not None:
                self.client.unsubscribe_topic(EVENT_TOPIC)
                if self.futures:
                    self.client.cancel(list(self.futures))
                self.client.close()
        finally:
            if self.host is not None:
                host, self.host = self.host, None
                try:
                    host.communicate(timeout=HOST_EXIT_S)  # closes its stdin, reads its stdout to the end
                except subprocess.TimeoutExpired:
                    os.killpg(host.pid, signal.SIGKILL)
                    host.communicate()
