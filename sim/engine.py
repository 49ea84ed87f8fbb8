"""The experiment engine: trials in batches on Dask distributed, rows on disk as batches finish, resumable.

- Backends: in-process (``--workers 1``), a ``LocalCluster`` of worker
  processes with one thread each (``--workers N``, the default 2), or any
  running cluster (``--scheduler tcp://HOST:8786``: dask-jobqueue on Slurm or
  PBS, dask-kubernetes, or ``dask scheduler`` and ``dask worker`` by hand).
- Deterministic: a trial's rows are a function of (seed, cell, trial index)
  only, never of the backend, the worker count or the order of completion.
- Tasks are batches of trials; each worker process builds a map and its
  rasters once. The share of the run spent outside trials (scheduling,
  transfer, waiting for the client) is reported as ``scheduler_overhead_pct``.
- Loss-free and resumable: each finished batch is one file under
  ``DIR/parts`` (written to a temporary name, then renamed), so Ctrl-C, a
  SIGTERM or a killed worker loses at most the batches in flight (Dask reruns
  a lost worker's batches elsewhere, with identical rows); rerunning the same
  command skips what is on disk and says how many rows it resumed. A different
  experiment into a folder holding another one is refused unless ``--force``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from qrnav_prob.errors import QrnavError
from qrnav_prob.settings import to_dict

from .provenance import environment, environment_digest, mixed_environments
from .replay import write_replay
from .trials import Cell, cell_map, trial_rows

SPEC_FILE = "experiment.json"
PARTS = "parts"
REPLAYS = "replays"
REPLAY_CHOICES = ("none", "failures", "all")
BATCH_SHARE = 3  # a batch takes 1/(workers * BATCH_SHARE) of what is left: big first, single trials last


@dataclass
class RunStats:
    rows_resumed: int = 0
    rows_run: int = 0
    batches: int = 0
    compute_s: float = 0.0  # inside the trials, summed over workers
    overhead_s: float = 0.0  # submit-to-result time outside the trials
    failures: int = 0  # rows of ours that are not a success (an error included)
    baseline_failures: int = 0  # ... of the original system's
    dashboard: str | None = None
    interrupted: bool = False
    backend: str = "in-process"
    environment: dict = field(default_factory=dict)  # this run's installation and commit (``provenance``)
    worker_settings: dict = field(default_factory=dict)  # a worker's ``worker_settings()`` (dask runs)
    row_environments: list[str] = field(default_factory=list)  # the installations of the rows returned
    errors: list = field(default_factory=list)

    @property
    def scheduler_overhead_pct(self) -> float:
        return round(100.0 * self.overhead_s / self.compute_s, 3) if self.compute_s > 0 else 0.0


def fingerprint(cells: dict[str, Cell], seed: int) -> dict:
    """What defines an experiment's rows: its cells' configurations and the seed (not the trial count)."""
    return {"seed": seed, "cells": {name: {"scenario": to_dict(c.scenario), "estimators": list(c.estimators),
                                           "policies": list(c.policies), "baseline": c.baseline,
                                           "exact_every": c.exact_every, "exact_cell_m": c.exact_cell_m}
                                    for name, c in cells.items()}}


def _digest(spec: dict) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def prepare_out(out: Path, spec: dict, force: bool, env: dict) -> None:
    """Refuse to mix experiments in one folder (unless force, which clears it); record this one's spec and
    installation (``provenance.environment``)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / SPEC_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except ValueError:
            old = {}
        if old.get("digest") != _digest(spec):
            if not force:
                raise QrnavError("--out", f"{out} holds another experiment (spec {old.get('digest', '?')}, this one "
                                          f"{_digest(spec)}): choose another folder, or --force to replace it")
            shutil.rmtree(out / PARTS, ignore_errors=True)
    path.write_text(json.dumps({"digest": _digest(spec), "spec": spec, "environment": env}, indent=1))


def read_parts(out: Path) -> dict[tuple[str, int], list[dict]]:
    """Rows already on disk, by (cell, trial)."""
    done: dict[tuple[str, int], list[dict]] = {}
    folder = out / PARTS
    if not folder.is_dir():
        return done
    for f in sorted(folder.glob("*.jsonl")):
        for line in f.read_text().splitlines():
            row = json.loads(line)
            done.setdefault((row["cell"], row["trial"]), []).append(row)
    return done


def run_batch(name: str, cell: Cell, seed: int, indices: list[int], record: set,
              replays: str = "none") -> tuple[list[dict], float]:
    """One task: the rows of some trials of one cell, and the seconds spent in them; with ``replays`` (failures or
    all) the chosen runs of ours carry their replay (``_replay``) back to the client, which writes it."""
    t0 = time.perf_counter()
    rows = []
    for i in indices:
        if STOP.is_set():
            raise KeyboardInterrupt
        for row in trial_rows(cell, seed, i, record=i in record, replay=replays != "none"):
            row["cell"] = name
            row["environment"] = environment_digest()  # this process's: on a cluster, the worker's
            if replays == "failures" and row.get("success"):
                row.pop("_replay", None)
            rows.append(row)
    return rows, time.perf_counter() - t0


def _write_replays(out: Path, rows: list[dict], cells: dict[str, Cell]) -> None:
    for r in rows:
        replay = r.pop("_replay", None)
        if replay is not None:
            name = f"{r['cell']}-{r['trial']:07d}-{r['estimator']}-{r.get('policy', '')}.mcap"
            write_replay(out / REPLAYS / name, cell_map(cells[r["cell"]]), replay)


def _write_part(out: Path, name: str, indices: list[int], rows: list[dict]) -> None:
    folder = out / PARTS
    folder.mkdir(parents=True, exist_ok=True)
    final = folder / f"{name}-{indices[0]:07d}-{indices[-1]:07d}.jsonl"
    tmp = final.with_suffix(".tmp")
    with open(tmp, "w") as f:
        for r in rows:
            f.write(json.dumps({k: v for k, v in r.items() if not k.startswith("_")}) + "\n")
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(final)
    extra = [r for r in rows if any(k.startswith("_") for k in r)]
    if extra:  # trajectories of recorded trials, for pictures and replays
        (folder / f"{final.stem}.record.json").write_text(json.dumps(extra))


def _batches(todo: list[tuple[str, int]], workers: int) -> list[tuple[str, list[int]]]:
    """Guided self-scheduling: each batch a 1/(workers * BATCH_SHARE) share of the trials still unassigned (at most
    16, at least 1, within one cell), so that the first batches amortise the scheduler and the last ones are
    single trials: a worker does not sit idle while the other runs a long batch at the end (trials vary 3x)."""
    out, start = [], 0
    while start < len(todo):
        size = max(1, min(16, math.ceil((len(todo) - start) / max(1, workers * BATCH_SHARE))))
        name = todo[start][0]
        chunk = [i for _, i in itertools.takewhile(lambda key, cell=name: key[0] == cell, todo[start:start + size])]
        out.append((name, chunk))  # (within one cell)
        start += len(chunk)
    return out


class _Terminate(BaseException):  # (as KeyboardInterrupt: a trial catching Exception must not swallow it)
    """A SIGTERM, turned into an orderly stop (workers closed, finished rows kept)."""


def run_cells(cells: dict[str, Cell], trials: int, seed: int, first_trial: int, out: Path, workers: int,
              scheduler: str | None = None, record_first: bool = False, force: bool = False,
              stats: RunStats | None = None, progress: bool = True, replays: str = "none") -> list[dict]:
    """Run every trial of every cell (resuming what is on disk); returns all rows, in (cell, trial) order.

    ``replays``: none, failures or all: an MCAP replay of each such run of ours in DIR/replays (``replay``).
    """
    stats = stats if stats is not None else RunStats()
    stats.environment = environment()
    prepare_out(out, fingerprint(cells, seed), force, stats.environment)
    done = read_parts(out)
    wanted = [(name, i) for name in cells for i in range(first_trial, first_trial + trials)]
    todo = [key for key in wanted if key not in done]
    stats.rows_resumed = sum(len(done[k]) for k in wanted if k in done)
    if stats.rows_resumed and progress:
        print(f"  resuming: {len(wanted) - len(todo)} of {len(wanted)} trials ({stats.rows_resumed} rows) already in "
              f"{out / PARTS}", file=sys.stderr, flush=True)
    others = [e for e in mixed_environments([r for k in wanted for r in done.get(k, [])])
              if e != stats.environment["digest"]]
    if others:
        print(f"qrnav: {out / PARTS} holds rows of another installation ({', '.join(others)}; this one "
              f"{stats.environment['digest']}: {_versions(stats.environment)}): float-level differences change some "
              "trials; the table will mix them (a fresh --out does not)", file=sys.stderr, flush=True)
    record = {first_trial} if record_first else set()
    batches = _batches(todo, workers if scheduler is None else max(workers, 2))
    main = threading.current_thread() is threading.main_thread()  # (signal handlers live in the main thread)
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main else None
    previous_int = signal.signal(signal.SIGINT, _on_sigint) if main else None
    STOP.clear()
    try:
        if scheduler is None and workers == 1:
            _run_here(cells, seed, batches, record, out, stats, len(wanted), len(wanted) - len(todo), progress,
                      replays)
        else:
            _run_dask(cells, seed, batches, record, out, stats, workers, scheduler, len(wanted),
                      len(wanted) - len(todo), progress, replays)
    except (KeyboardInterrupt, _Terminate):
        stats.interrupted = True
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        if progress:
            print(file=sys.stderr, flush=True)
    done = read_parts(out)
    rows = [r for key in wanted for r in done.get(key, [])]
    stats.row_environments = mixed_environments(rows)
    return rows


def _versions(env: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in env["packages"].items() if v is not None)


def _on_sigterm(signum, frame):
    STOP.set()
    raise _Terminate()


def _on_sigint(signum, frame):
    STOP.set()  # remembered: a KeyboardInterrupt raised inside a library may come back as another error, which a
    raise KeyboardInterrupt  # trial records as its outcome; the run checks this after every trial


STOP = threading.Event()  # Ctrl-C or SIGTERM asked for: no further trial starts


def _record_done(out, name, indices, rows, compute, overhead, stats, total, finished, t0, progress, cells) -> int:
    _write_replays(out, rows, cells)
    _write_part(out, name, indices, rows)
    stats.batches += 1
    stats.rows_run += len(rows)
    stats.compute_s += compute
    stats.overhead_s += max(0.0, overhead)
    _count_failures(rows, stats)
    finished += len(indices)
    if progress:
        _progress(finished, total, t0, stats)
    return finished


def _run_here(cells, seed, batches, record, out, stats, total, finished, progress, replays) -> None:
    t0 = time.time()
    for name, indices in batches:
        rows, compute = run_batch(name, cells[name], seed, indices, record, replays)
        if STOP.is_set():  # the batch ran to its end with the interrupt swallowed: its rows are not trusted
            raise KeyboardInterrupt
        finished = _record_done(out, name, indices, rows, compute, 0.0, stats, total, finished, t0, progress, cells)


# A trial is pure Python on one core: every wake-up of a worker's event loop takes the GIL from it. dask's defaults
# (a 20 ms tick, a stack-sampling profiler every 10 ms, a system monitor every 0.5 s) made each trial 1.35x
# slower on two workers than alone, 1.08x with these (``qrnav bench engine``), which keep the heartbeats and lose
# only the dashboard's profile page and its fine-grained CPU plots.
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "10s"}
# And a nanny starts its worker with MALLOC_TRIM_THRESHOLD_=65536, which fixes glibc's mmap threshold at 128 KiB:
# every particle array beyond it (a put-down cloud's 16000 poses) is a fresh mmap and its page faults. With
# these the arrays come from the heap again: 1.03x (docs/results/2026-12-24.md).
WORKER_MALLOC = {"MALLOC_TRIM_THRESHOLD_": "1073741824", "MALLOC_MMAP_THRESHOLD_": "268435456"}


def worker_settings() -> dict:
    """This process's values of ``QUIET_WORKERS``' keys and of ``WORKER_MALLOC``'s variables (run on a worker)."""
    import dask  # (dask: only runs on a cluster import it)

    return {**{key: dask.config.get(key) for key in QUIET_WORKERS},
            **{name: os.environ.get(name) for name in WORKER_MALLOC}}


WANTED_WORKER_SETTINGS = {**QUIET_WORKERS, **WORKER_MALLOC}
# The local cluster's scheduler and nannies live in this process, beside the two busy workers: by default each
# nanny and worker polls the worker's memory every 100 ms, and work stealing balances queues that hold one batch
# per worker. Without these, over 40 s of a 2-worker run: this process 1.08 -> 0.48 s of CPU, each worker's event
# loop 0.70 -> 0.21 s, the trials 76.5 -> 78.4 s of the 80 (1.02x).
QUIET_LOCAL_CLUSTER = {"distributed.worker.memory.monitor-interval": "1s", "distributed.scheduler.work-stealing": False}


def _run_dask(cells, seed, batches, record, out, stats, workers, scheduler, total, finished, progress,
              replays) -> None:
    import dask  # (as distributed below)
    from dask.distributed import Client, LocalCluster, as_completed  # distributed: only runs on a cluster need it

    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
        stats.backend = f"scheduler {scheduler}"
    else:
        spawn = {f"distributed.nanny.pre-spawn-environ.{name}": value for name, value in WORKER_MALLOC.items()}
        # (the scheduler and the nannies are here; each nanny hands its worker this configuration)
        with dask.config.set({**QUIET_WORKERS, **spawn, **QUIET_LOCAL_CLUSTER}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=40, env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
        client = Client(cluster)
        stats.backend = f"LocalCluster of {workers} worker processes"
    stats.dashboard = client.dashboard_link
    if progress:
        print(f"  {stats.backend}; dashboard {stats.dashboard}", file=sys.stderr, flush=True)
    t0 = time.time()
    try:
        stats.worker_settings = next(iter(client.run(worker_settings).values()), {})
        if progress and stats.worker_settings and stats.worker_settings != WANTED_WORKER_SETTINGS:
            print(f"qrnav: the cluster's workers run {stats.worker_settings}: dask's profiler, its tick and the "
                  f"nanny's malloc settings slow the trials (~1.3x); docs/experiments.md says how to start them with "
                  f"{WANTED_WORKER_SETTINGS}", file=sys.stderr, flush=True)
        slots = max(1, len(client.scheduler_info().get("workers", {})) or workers)
        queue = list(batches)
        started = {}
        pending = as_completed()
        for _ in range(min(slots, len(queue))):
            name, indices = queue.pop(0)
            fut = client.submit(run_batch, name, cells[name], seed, indices, record, replays, pure=False)
            started[fut.key] = (name, indices, time.perf_counter())
            pending.add(fut)
        for fut in pending:
            name, indices, sent = started.pop(fut.key)
            rows, compute = fut.result()
            finished = _record_done(out, name, indices, rows, compute, time.perf_counter() - sent - compute, stats,
                                    total, finished, t0, progress, cells)
            if queue:
                name, indices = queue.pop(0)
                nxt = client.submit(run_batch, name, cells[name], seed, indices, record, replays, pure=False)
                started[nxt.key] = (name, indices, time.perf_counter())
                pending.add(nxt)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _count_failures(rows: list[dict], stats: RunStats) -> None:
    """Rows that are not a success (an error included), ours and the original's apart: the original fails
    nearly every kidnapped trial, and the progress line must not read as if ours did."""
    for r in rows:
        if str(r.get("outcome", "")).startswith("error") or not r.get("success"):
            if r.get("navigator") == "baseline":
                stats.baseline_failures += 1
            else:
                stats.failures += 1


def _progress(done: int, total: int, t0: float, stats: RunStats) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    rate = done / max(time.time() - t0, 1e-9)
    eta = (total - done) / rate if rate else 0.0
    print(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials, {rate:.2f}/s, eta {eta:.0f} s, "
          f"{stats.failures} rows of ours not a success" + (f" ({stats.baseline_failures} of the original's)"
                                                             if stats.baseline_failures else ""),
          end="", file=sys.stderr, flush=True)
