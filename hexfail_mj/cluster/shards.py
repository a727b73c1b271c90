"""A campaign in shards: the plan, the configuration's hash, atomic shard files, resume.

A campaign draws its runs once from its seed
(:func:`hexfail_mj.sim.campaign.draw_scenarios`): run ``i`` is the i-th draw, its
*run id*. The plan cuts runs ``0 .. N-1`` into consecutive shards of
``size`` runs (the last one shorter); a shard is one call of
:func:`hexfail_mj.sim.batch.run_batch` on its runs, in this process or on a
Dask worker (:mod:`hexfail_mj.cluster.on_dask`). A run's result depends on
its scenario alone, not on the shard, thread or process that flies it, so
any executor gives the same numbers, bit for bit.

With a folder, every shard that ends is written at once, atomically, as
``<out>/shards/shard-NNNNNN.jsonl``, beside ``manifest.json`` (the
configuration, its hash, the shard size and a digest of the code that
flies the runs). Rerunning the same campaign loads the shards present and
flies only the others; a folder holding another configuration, another
shard size or another version of the physics is refused.

Why JSON lines and not Parquet: a shard is a few hundred rows of 38
accumulators (:mod:`hexfail_mj.core.reduce`) and an end reason, written once
and read once; JSON needs no pyarrow (a 40 MB wheel for that alone), any
tool reads it, and Python writes a float as its shortest round-trip repr,
so a stored run reads back bit-identical. The cost is size, 0.8 kB per run
(0.8 GB for 10^6 runs), where Parquet would take about a third.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import math
import os
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import closing
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..sim.batch import BatchResult

__all__ = [
    "TARGET_SHARD_SIM_S",
    "NOT_HASHED",
    "default_shard_size",
    "shard_plan",
    "config_record",
    "config_hash",
    "controller_digest",
    "code_digest",
    "process_info",
    "ShardStoreError",
    "ShardStore",
    "InProcess",
    "ShardedRun",
    "fly_shards",
]

#: Simulated seconds in a default shard: 2-4 s of one core here (125-250 sim-s per wall-s and thread).
TARGET_SHARD_SIM_S = 500.0

#: Fields of a campaign's configuration that do not change any run's result (so not in its hash).
NOT_HASHED = frozenset({"threads"})

#: Version of the shard files' layout.
FORMAT = 1


def default_shard_size(duration_s: float) -> int:
    """Runs per shard: :data:`TARGET_SHARD_SIM_S` simulated seconds of flights ``duration_s`` long."""
    return max(1, math.ceil(TARGET_SHARD_SIM_S / duration_s))


def shard_plan(n_runs: int, size: int) -> list[tuple[int, int]]:
    """Run-id ranges ``[a, b)`` of the shards: consecutive, ``size`` runs each, the last one shorter."""
    return [(a, min(a + size, n_runs)) for a in range(0, n_runs, size)]


def _plain(v):
    """A configuration value as JSON: dataclasses as dicts, tuples as lists, enums by name, arrays as lists."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, enum.Enum):
        return v.name
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (np.integer, np.floating, np.bool_)):
        return v.item()
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return repr(v)


def config_record(cfg) -> dict:
    """Every field of a campaign's configuration (a dataclass, nested ones too) as JSON values, but
    :data:`NOT_HASHED`: a field added later is covered without a change here. A Python controller of
    the user's adds ``controller_code``, a digest of its source file (:func:`controller_digest`): a
    changed controller is another campaign."""
    out = {k: v for k, v in _plain(cfg).items() if k not in NOT_HASHED}
    digest = controller_digest(getattr(cfg, "controller", "paper"))
    if digest is not None:
        out["controller_code"] = digest
    return out


def controller_digest(spec: str) -> str | None:
    """SHA-256 (16 hex digits) of the source file of the user's controller ``spec`` (``file.py:function``,
    or ``module:function``'s module file); None for a controller of the package."""
    import importlib.util

    if ":" not in spec:
        return None
    mod = spec.rpartition(":")[0]
    if mod.endswith(".py"):
        path = Path(mod)
    else:
        try:
            found = importlib.util.find_spec(mod)
        except (ImportError, ValueError):
            found = None
        if found is None or not found.origin or not Path(found.origin).is_file():
            return None
        path = Path(found.origin)
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    except OSError:
        return None


def config_hash(cfg) -> str:
    """SHA-256 of :func:`config_record` (canonical JSON; floats by their exact repr)."""
    text = json.dumps(config_record(cfg), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


#: Package sources that cannot change a run's result (rendering, this machinery, other commands).
NOT_IN_DIGEST = ("viz", "cluster", "fly.py", "analyze.py", "reproduce.py", "bench.py", "bench_user.py", "compare.py")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of the sources that may decide a run's result: every module of the package but
    :data:`NOT_IN_DIGEST` (so a module added later counts), and the MJCF."""
    from ..sim.model import model_dir

    pkg = Path(__file__).resolve().parent.parent
    files = sorted(f for f in pkg.rglob("*.py") if f.relative_to(pkg).parts[0] not in NOT_IN_DIGEST)
    files += sorted(model_dir().glob("*.xml"))
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(f.parent.parent)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def process_info() -> dict:
    """Who flew a shard: ``host:pid``, and how many times this process compiled the campaign's kernel
    instead of loading it from numba's cache (0 when the cache was warm)."""
    from ..core.batch_span import batch_spans

    return {
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "compiled": int(sum(sum(d.stats.cache_misses.values()) for d in batch_spans())),
        "code": code_digest(),
    }


class ShardStoreError(Exception):
    """A folder that holds shards of another campaign (the message is one line naming the option)."""


def _write_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all: a temporary file in the same folder, flushed, then renamed."""
    tmp = path.with_name(f".{path.name}.tmp.{os.getpid()}")
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _differences(there: dict, here: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(there) | set(here)):
        a, b = there.get(k), here.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k} {json.dumps(a)} there, {json.dumps(b)} here")
    return out


class ShardStore:
    """The shard files of one campaign in ``<out>/shards``.

    :meth:`open` checks a folder against a configuration and writes nothing;
    :meth:`begin` writes the manifest (after discarding what was there when
    ``fresh``), :meth:`write` one shard, :meth:`load` every shard present.
    """

    def __init__(self, out: Path, option: str, manifest: dict, fresh: bool):
        self.out, self.folder, self.option = Path(out), Path(out) / "shards", option
        self.manifest, self.fresh, self._begun = manifest, fresh, False

    @property
    def size(self) -> int:
        return self.manifest["shard_size"]

    @classmethod
    def open(cls, out, cfg, n_runs: int, size: int | None = None, fresh: bool = False, option: str = "--out"):
        """The store for ``cfg`` in ``out``: the shards already there if their manifest matches.

        ``size`` None: the stored shard size, else the default for the flight
        duration. Raises :class:`ShardStoreError` if ``out`` holds another
        configuration, another shard size or shards flown by other code (unless
        ``fresh``: then they are discarded by :meth:`begin`).
        """
        folder = Path(out) / "shards"
        manifest = {
            "format": FORMAT,
            "config_hash": config_hash(cfg),
            "code": code_digest(),
            "runs": n_runs,
            "shard_size": size,
            "config": config_record(cfg),
        }
        path = folder / "manifest.json"
        hint = f"give another {option}, or --fresh to discard them"
        # a manifest without a shard (a campaign that failed before its first shard ended: a Python
        # controller's error, say) holds nothing to protect: it is written anew
        if path.exists() and not fresh and any(folder.glob("shard-*.jsonl")):
            try:
                there = json.loads(path.read_text())
                there_size = int(there["shard_size"])
            except (OSError, ValueError, KeyError, TypeError):
                raise ShardStoreError(f"{option} {out}: {path} is unreadable; {hint}") from None
            if there.get("format") != FORMAT or there.get("config_hash") != manifest["config_hash"]:
                diff = _differences(there.get("config", {}), manifest["config"])
                what = "; ".join(diff[:3]) + ("; ..." if len(diff) > 3 else "") if diff else "another format"
                raise ShardStoreError(
                    f"{option} {out} holds shards of another campaign ({what}): rerun with its options, {hint}"
                )
            if there.get("code") != manifest["code"]:
                raise ShardStoreError(
                    f"{option} {out} holds shards flown by another version of hexfail_mj (code "
                    f"{there.get('code')}, this one {manifest['code']}): {hint}"
                )
            if size is not None and size != there_size:
                raise ShardStoreError(
                    f"--shard-size {size}: {option} {out} holds shards of {there_size} runs; "
                    f"give --shard-size {there_size} (or none), {hint}"
                )
            manifest["shard_size"] = there_size
        elif size is None:
            manifest["shard_size"] = default_shard_size(cfg.duration_s)
        return cls(out, option, manifest, fresh)

    def _path(self, index: int) -> Path:
        return self.folder / f"shard-{index:06d}.jsonl"

    def begin(self) -> None:
        """Discard the old shards if ``fresh``, then write the manifest (once)."""
        if self._begun:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.fresh:
            for f in self.folder.glob("shard-*.jsonl"):
                f.unlink()
        _write_atomic(self.folder / "manifest.json", json.dumps(self.manifest, indent=1) + "\n")
        self._begun = True

    def load(self, plan: list[tuple[int, int]]) -> tuple[dict[int, BatchResult], list[str]]:
        """The shards of ``plan`` present in the folder (none when ``fresh``), and a warning per
        shard file that could not be read (it is flown again)."""
        have, warnings = {}, []
        if self.fresh:
            return have, warnings
        for i, ab in enumerate(plan):
            path = self._path(i)
            if not path.exists():
                continue
            try:
                have[i] = self._read(path, i, ab)
            except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
                warnings.append(f"{path}: unreadable ({e}); flying its runs again")
        return have, warnings

    def _read(self, path: Path, index: int, ab: tuple[int, int]) -> BatchResult:
        lines = path.read_text().splitlines()
        head = json.loads(lines[0])
        if (
            head["shard"] != index
            or tuple(head["runs"]) != tuple(ab)
            or head["config_hash"] != self.manifest["config_hash"]
        ):
            raise ValueError("another shard's header")
        rows = [json.loads(s) for s in lines[1:]]
        if [r["run"] for r in rows] != list(range(*ab)):
            raise ValueError("runs missing")
        return BatchResult(
            acc=np.array([r["acc"] for r in rows], dtype=float),
            reasons=[r["end_reason"] for r in rows],
            touchdown=np.array([r["touchdown"] for r in rows], dtype=float) if "touchdown" in rows[0] else None,
            detections=[r.get("detections", []) for r in rows],
            clipped_commands=np.array([r["clipped_commands"] for r in rows], dtype=np.int64)
            if "clipped_commands" in rows[0]
            else None,
            wall_s=float(head["wall_s"]),
            done=np.ones(len(rows), dtype=np.bool_),
            interrupted=False,
            setpoint=np.array(head["setpoint"], dtype=float),
            period_s=float(head["period_s"]),
            duration_s=float(head["duration_s"]),
            physics_share=float(head["physics_share"]),
        )

    def write(self, index: int, ab: tuple[int, int], res: BatchResult, meta: dict) -> None:
        """Write one finished shard atomically: a header line, then one line per run (id, end
        reason, accumulators with every float exact)."""
        self.begin()
        head = {
            "shard": index,
            "runs": list(ab),
            "config_hash": self.manifest["config_hash"],
            "setpoint": res.setpoint.tolist(),
            "period_s": res.period_s,
            "duration_s": res.duration_s,
            "wall_s": res.wall_s,
            "physics_share": res.physics_share,
            **meta,
        }
        lines = [json.dumps(head)]
        for k, run in enumerate(range(*ab)):
            row = {"run": run, "end_reason": res.reasons[k], "acc": res.acc[k].tolist()}
            if res.touchdown is not None:  # a landing's touchdown state (NaN: none), for its metrics
                row["touchdown"] = [None if math.isnan(v) else v for v in res.touchdown[k].tolist()]
            if res.detections and res.detections[k]:  # what the run's controller learnt of its failures
                row["detections"] = res.detections[k]
            if res.clipped_commands is not None:  # a Python controller's clipped rotor commands
                row["clipped_commands"] = int(res.clipped_commands[k])
            lines.append(json.dumps(row))
        _write_atomic(self._path(index), "\n".join(lines) + "\n")


class InProcess:
    """Fly the shards one after the other in this process, each on ``fly(scenarios, progress, first_run)``
    (:func:`hexfail_mj.sim.campaign.fly_shard`: MuJoCo's batch, on its threads)."""

    name = "in-process"

    def __init__(self, fly: Callable):
        self.fly = fly

    def start(self) -> None:
        pass

    def run(self, todo, scenarios, report) -> Iterator[tuple[int, BatchResult, dict]]:
        """Yield ``(index, result, meta)`` per shard; a shard that Ctrl-C (or ``report(runs flown
        in the shard)``) stopped comes with ``result.interrupted`` set and ends the iteration."""
        for i, (a, b) in todo:
            res = self.fly(scenarios[a:b], lambda f, n=b - a: report(f * n), a)
            yield i, res, process_info()
            if res.interrupted:
                return
            report(0.0)

    def drain(self) -> list:
        return []

    def close(self) -> None:
        pass


@dataclasses.dataclass
class ShardedRun:
    """What :func:`fly_shards` returns.

    batch : every run of the campaign in run-id order (``done`` False for the runs of the
    shards not flown); size, total, loaded, flown : runs per shard, shards in the plan, shards
    read from the folder, shards flown to the end now; flown_sim_s : simulated time flown now
    [s] (interrupted shards included); start_s : wall time to start the executor (a LocalCluster's
    processes, a scheduler's connection) [s]; folder : where the shards are kept (None: not kept).
    """

    batch: BatchResult
    size: int
    total: int
    loaded: int
    flown: int
    flown_sim_s: float
    start_s: float
    folder: Path | None
    warnings: list


def _merge(parts: dict, plan, n: int, wall_s: float, interrupted: bool, duration_s: float) -> BatchResult:
    from ..core.reduce import new_accumulators
    from ..sim.flight import END_REASONS, hover_setpoint

    acc, done, reasons = new_accumulators(n), np.zeros(n, dtype=np.bool_), [END_REASONS[0]] * n
    first = next(iter(parts.values()), None)
    touchdown = None if first is None or first.touchdown is None else np.full((n, first.touchdown.shape[1]), np.nan)
    detections: list = [[] for _ in range(n)]
    clipped = None if first is None or first.clipped_commands is None else np.zeros(n, dtype=np.int64)
    for i, r in parts.items():
        a, b = plan[i]
        acc[a:b], done[a:b], reasons[a:b] = r.acc, r.done, r.reasons
        if clipped is not None:
            clipped[a:b] = r.clipped_commands
        if r.detections:
            detections[a:b] = r.detections
        if touchdown is not None:
            touchdown[a:b] = r.touchdown
    walls = sum(r.wall_s for r in parts.values())
    return BatchResult(
        acc=acc,
        reasons=reasons,
        wall_s=wall_s,
        done=done,
        interrupted=interrupted,
        setpoint=hover_setpoint(2.0) if first is None else first.setpoint,
        period_s=0.001 if first is None else first.period_s,
        duration_s=duration_s,
        physics_share=sum(r.physics_share * r.wall_s for r in parts.values()) / walls if walls > 0 else 0.0,
        touchdown=touchdown,
        detections=detections,
        clipped_commands=clipped,
    )


def fly_shards(scenarios, executor, *, size: int, duration_s: float, store=None, progress=None) -> ShardedRun:
    """Fly the shards of ``scenarios`` on ``executor`` (:class:`InProcess` or
    :class:`hexfail_mj.cluster.on_dask.OnDask`), skipping those ``store`` already holds.

    Each shard whose runs all ended is written to ``store`` as it returns.
    ``progress(fraction_of_runs)`` is called now and then; a KeyboardInterrupt
    (Ctrl-C, or raised by ``progress``) stops the campaign: the shards already
    finished are kept (on a cluster also those that finished meanwhile), and
    of an interrupted in-process shard the runs that had ended. A
    KeyboardInterrupt while the executor starts propagates, after the
    executor is closed: nothing was flown and ``store`` is left as it was.
    When ``store`` holds every shard, the executor is neither started nor run.
    """
    n = len(scenarios)
    plan = shard_plan(n, size)
    have, warnings = store.load(plan) if store is not None else ({}, [])
    parts: dict[int, BatchResult] = dict(have)
    todo = [(i, ab) for i, ab in enumerate(plan) if i not in have]
    state = {"runs": sum(plan[i][1] - plan[i][0] for i in have), "flown": 0, "sim_s": 0.0, "shown": 0.0, "start_s": 0.0}

    def report(runs_in_flight: float) -> None:  # runs flown in the shards not yet returned
        if progress is not None:  # never backwards (a shard flown again after its worker died)
            state["shown"] = max(state["shown"], min(1.0, (state["runs"] + runs_in_flight) / max(1, n)))
            progress(state["shown"])

    def keep(i: int, res: BatchResult, meta: dict) -> None:
        parts[i] = res
        state["sim_s"] += res.simulated_s
        if res.done.all():
            if store is not None:
                store.write(i, plan[i], res, meta)
            state["flown"] += 1
            state["runs"] += plan[i][1] - plan[i][0]

    interrupted, started = False, False
    t0 = time.perf_counter()
    try:
        if todo:
            # before anything is written: a cluster that cannot start, or Ctrl-C while it starts, leaves the
            # folder as it was
            executor.start()
            started = True
            state["start_s"] = time.perf_counter() - t0
            if store is not None:
                store.begin()
        report(0.0)
        if todo:  # every shard on disk: no executor is started, nothing is run on it
            with closing(executor.run(todo, scenarios, report)) as results:
                for i, res, meta in results:  # the executor reports after each shard
                    keep(i, res, meta)
                    if res.interrupted:
                        interrupted = True
                        break
    except KeyboardInterrupt:
        if todo and not started:
            raise  # nothing flown, nothing written: the caller says "interrupted"
        interrupted = True
        for i, res, meta in executor.drain():
            keep(i, res, meta)
    finally:
        executor.close()
    return ShardedRun(
        batch=_merge(parts, plan, n, time.perf_counter() - t0, interrupted, duration_s),
        size=size,
        total=len(plan),
        loaded=len(have),
        flown=state["flown"],
        flown_sim_s=state["sim_s"],
        start_s=state["start_s"],
        folder=store.folder if store is not None else None,
        warnings=warnings,
    )
