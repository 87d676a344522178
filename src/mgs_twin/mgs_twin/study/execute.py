"""Running a study's runs: in this process, on a local Dask cluster, or on any Dask cluster.

The runs go to Dask (``distributed``): by default a ``LocalCluster`` of
worker *processes*, one per core, one thread each (the batch twin is
CPU-bound Python and numba: threads would share one interpreter); with
``scheduler=ADDRESS`` the cluster a user started (``dask scheduler`` and
``dask worker ADDRESS`` on their hosts, with this project installed). Each
run is one task (:func:`mgs_twin.study.runner.execute`); the worker returns
the run's rows as Parquet bytes and this process writes them as the run's
part as it finishes (so workers need no shared file system), in whatever
order they finish; the table is assembled sorted at the end, so it is the
same whatever the number or order of workers.

Progress goes to stderr: runs done of all, the rate of this session and the
time left at that rate (a bar redrawn in place on a terminal, a line every
few seconds otherwise).
"""
from __future__ import annotations

import logging
import math
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence, TextIO

from .design import RunSpec, StudyError
from .runner import execute
from .store import StudyStore

#: Seconds to wait for a scheduler (``--scheduler``) and its workers before giving up.
DEFAULT_CONNECT_TIMEOUT_S = 10.0


class SchedulerError(StudyError):
    """A Dask scheduler that cannot be reached (or has no workers) within the timeout."""


@dataclass
class Outcome:
    """What one session of a study did: runs computed now, already done, failed (index -> message)."""

    computed: List[int] = field(default_factory=list)
    skipped: int = 0
    failed: dict = field(default_factory=dict)
    wall_s: float = 0.0
    workers: int = 0


class Progress:
    """Runs done, rate [runs/s] and time left on ``stream`` (module docstring)."""

    def __init__(self, total: int, done: int, stream: Optional[TextIO] = None, every_s: float = 2.0):
        self.total, self.done, self.start_done = total, done, done
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.monotonic()
        self.every_s = every_s
        self._last = -math.inf
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self) -> str:
        el = time.monotonic() - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 and new else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        width = 24
        filled = int(width * self.done / self.total) if self.total else width
        eta = "--" if math.isnan(left) else _duration(left)
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, "
                f"{rate:.2f} runs/s, {eta} left, {_duration(el)} elapsed")

    def update(self, done: int, force: bool = False) -> None:
        self.done = done
        now = time.monotonic()
        if not (force or self.tty or now - self._last >= self.every_s or done == self.total):
            return
        self._last = now
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if done == self.total else ""))
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")


def run_serial(store: StudyStore, runs: Sequence[RunSpec], progress: Progress, outcome: Outcome) -> None:
    """Every run in this process, in order (the one-process reference)."""
    outcome.workers = 1
    bag_root = str(store.bags)
    for r in runs:
        try:
            data = execute(r, bag_root)
        except Exception as exc:  # noqa: BLE001 - a failing run is named and retried on resume
            msg = f"{type(exc).__name__}: {exc}"
            store.write_error(r.index, r.key, msg + "\n" + traceback.format_exc())
            outcome.failed[r.index] = msg
        else:
            store.write_part(r.index, r.key, data)
            outcome.computed.append(r.index)
        progress.update(progress.done + 1)


def connect(scheduler: Optional[str], workers: Optional[int], timeout_s: float, min_workers: int = 1):
    """A ``distributed.Client``: to ``scheduler`` (raising :class:`SchedulerError` when it cannot
    be reached, or has fewer than ``min_workers`` workers, within ``timeout_s``), or to a new
    ``LocalCluster`` of ``workers`` processes (default: one per core). Returns (client, cluster)."""
    import distributed
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"--scheduler {scheduler}: cannot reach a Dask scheduler within "
                                 f"{timeout_s:g} s ({type(exc).__name__}: {exc}); nothing was run") from None
        try:
            client.wait_for_workers(min_workers, timeout=timeout_s)
        except (TimeoutError, OSError) as exc:
            n = len(client.scheduler_info().get("workers", {}))
            client.close()
            raise SchedulerError(f"--scheduler {scheduler}: {n} workers after {timeout_s:g} s, "
                                 f"{min_workers} needed ({type(exc).__name__}); nothing was run") from None
        _check_versions(client)
        return client, None
    n = workers or os.cpu_count() or 1
    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    client = distributed.Client(cluster)
    return client, cluster


def _worker_version() -> str:
    from ..api import software_version
    return software_version()


def _check_versions(client) -> None:
    """Warn (stderr) when a worker runs another version of the twin: its runs may differ."""
    from ..api import software_version
    mine = software_version()
    try:
        theirs = client.run(_worker_version)
    except Exception as exc:  # noqa: BLE001 - e.g. a worker without mgs_twin: named, not fatal here
        print(f"mgs study: could not ask the workers for their mgs_twin version ({type(exc).__name__}: "
              f"{exc}); their runs fail if it is not installed there", file=sys.stderr)
        return
    other = {w: v for w, v in theirs.items() if v != mine}
    if other:
        print(f"mgs study: warning: {len(other)} workers run another mgs_twin version than this one "
              f"({mine}): {', '.join(f'{w} {v}' for w, v in sorted(other.items())[:3])}; their runs may "
              f"differ from this machine's", file=sys.stderr)


def run_dask(client, store: StudyStore, runs: Sequence[RunSpec], progress: Progress, outcome: Outcome) -> None:
    """Every run as a Dask task; parts written here as they finish."""
    import distributed
    outcome.workers = len(client.scheduler_info().get("workers", {}))
    bag_root = str(store.bags.resolve())
    by_key = {}
    futures = []
    for r in runs:
        f = client.submit(execute, r, bag_root, key=f"mgs-study-{r.index:06d}-{r.key}", pure=False,
                          retries=0)
        by_key[f.key] = r
        futures.append(f)
    for f in distributed.as_completed(futures):
        r = by_key[f.key]
        try:
            data = f.result()
        except Exception as exc:  # noqa: BLE001 - a failing run is named and retried on resume
            msg = f"{type(exc).__name__}: {exc}"
            store.write_error(r.index, r.key, msg)
            outcome.failed[r.index] = msg
        else:
            store.write_part(r.index, r.key, data)
            outcome.computed.append(r.index)
        f.release()
        progress.update(progress.done + 1)


def run_study(store: StudyStore, *, serial: bool = False, scheduler: Optional[str] = None,
              workers: Optional[int] = None, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
              min_workers: int = 1, stream: Optional[TextIO] = None,
              log: Callable[[str], None] = lambda s: print(s, file=sys.stderr)) -> Outcome:
    """Compute every run of ``store.study`` not done yet (resuming what is there).

    The cluster is connected (or created) before the folder is touched, so an
    unreachable scheduler leaves nothing behind.
    """
    t0 = time.monotonic()
    client = cluster = None
    store.check()
    if not serial:
        client, cluster = connect(scheduler, workers, connect_timeout_s, min_workers)
    try:
        from ..api import software_version
        resumed = store.open(software_version())
        done = store.done()
        todo = [r for r in store.study.runs if r.index not in done]
        outcome = Outcome(skipped=len(done))
        if resumed:
            log(f"resuming {store.dir}: {len(done)} of {len(store.study.runs)} runs done, {len(todo)} to run")
        progress = Progress(len(store.study.runs), len(done), stream)
        progress.update(len(done), force=True)
        if todo:
            if serial:
                run_serial(store, todo, progress, outcome)
            else:
                run_dask(client, store, todo, progress, outcome)
        outcome.wall_s = time.monotonic() - t0
        return outcome
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
