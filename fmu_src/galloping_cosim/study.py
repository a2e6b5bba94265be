"""One executor interface for sweeps and Monte-Carlo studies.

    rows = run_study(cases, worker, "results/study.csv")                    # local process pool
    rows = run_study(cases, worker, out, local_cluster=True, n_workers=4)  # a dask LocalCluster
    rows = run_study(cases, worker, out, scheduler="tcp://host:8786")      # a dask cluster

``cases`` is a list of flat dicts (one simulation each: wind speed, ice angle, span, seed,
...); ``worker(case) -> dict`` runs one case and returns its results as a flat dict of
scalars. The worker must be a module-level function (or a ``functools.partial`` of one)
so that worker processes can import it.

Each finished case becomes one CSV row at once (``case`` index, the case's keys, the
worker's keys, ``status`` ``ok``/``failed``, ``error``, ``wall_s``). The CSV is rewritten
atomically (temporary file, fsync, rename) before the next case is waited for: a finished
case is never lost when another fails or the run is interrupted, and the file is never
truncated. A re-run with the same output file resumes: the cases it already holds with
status ok are kept and only the others run (``resume=False`` runs everything again). A case whose worker raises is recorded with ``status = failed``
and its error message; the others go on. One progress line per finished case goes to
stderr (``[i/n] case k {...}: ok in 1.23 s``). The rows come back in case order, and the
same study gives the same numbers on every executor (only ``wall_s`` differs).

Executors: a local ``concurrent.futures.ProcessPoolExecutor`` (one process per core by
default; forked from a single-threaded parent, else spawned: see ``start_method``) unless ``scheduler`` (a dask.distributed scheduler address) or
``local_cluster=True`` (a ``dask.distributed.LocalCluster`` with ``n_workers`` single-
threaded worker processes) is given. dask is imported only then (optional dependency:
``pip install "dask[distributed]"``). Workers of a remote scheduler must be able to
import the worker's module: install this project in their environment
(``pip install galloping-line``, which brings ``galloping_cosim``) and start them with one
thread each (``dask worker ADDRESS --nthreads 1``).
"""
from __future__ import annotations

import contextlib
import csv
import multiprocessing
import os
import sys
import threading
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from functools import partial
from pathlib import Path
from typing import Callable, Iterator

#: columns that run_study adds to every row
META_COLUMNS = ("status", "error", "wall_s")


def run_case(worker: Callable[[dict], dict], index: int, case: dict) -> dict:
    """Run one case in a worker process; never raises: a failure becomes the record."""
    t0 = time.perf_counter()
    try:
        result = worker(dict(case))
        if not isinstance(result, dict):
            raise TypeError(f"worker returned {type(result).__name__}, expected a dict")
        record = {"case": index, **case, **result, "status": "ok", "error": ""}
    except Exception as err:  # recorded, not raised: the other cases go on
        last = traceback.extract_tb(err.__traceback__)[-1:]
        where = f" ({Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        record = {"case": index, **case, "status": "failed",
                  "error": f"{type(err).__name__}: {err}{where}"}
    record["wall_s"] = time.perf_counter() - t0
    return record


def _with_fingerprint(worker, fingerprint: str, case: dict) -> dict:
    """worker(case) with the study's fingerprint added to its result."""
    return {**worker(case), "fingerprint": fingerprint}


# -- executors: generators of finished records, in completion order -----------------------
def start_method() -> str:
    """'fork' where that is safe (POSIX, a parent with one thread): the workers start in
    milliseconds and inherit what the parent imported and compiled; else 'spawn' (then
    a script that calls run_study needs the ``if __name__ == "__main__":`` guard)."""
    if (os.name == "posix" and "fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1):
        return "fork"
    return "spawn"


def _local_pool(worker, items, n_workers) -> Iterator[dict]:
    """ProcessPoolExecutor. A process that dies breaks the whole pool: the cases it took
    down are then run again one by one, each in a pool of its own, so that only a case
    that kills its process again is recorded as failed."""
    context = multiprocessing.get_context(start_method())
    rounds = [(list(items), n_workers)]   # (case index, case) pairs
    while rounds:
        todo, size = rounds.pop(0)
        pool = ProcessPoolExecutor(max_workers=size, mp_context=context)
        finished = False
        broken = []
        try:
            pending = {pool.submit(run_case, worker, i, case): (i, case) for i, case in todo}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                # finished cases first: an exception (an interrupt) must not lose them
                for future in sorted(done, key=lambda f: (f.exception() is not None, pending[f][0])):
                    i, case = pending.pop(future)
                    try:
                        yield future.result()
                    except BrokenProcessPool as err:
                        if len(todo) > 1:
                            broken.append((i, case))
                        else:
                            yield {"case": i, **case, "status": "failed", "wall_s": float("nan"),
                                   "error": f"worker process died: {type(err).__name__}: {err}"}
            finished = True
        finally:
            # interrupted (or the consumer failed): drop the queue, do not wait for the
            # cases in flight; their processes exit after them
            pool.shutdown(wait=finished, cancel_futures=True)
        rounds.extend(([item], 1) for item in broken)


def _dask(worker, items, scheduler, local_cluster, n_workers) -> Iterator[dict]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("the dask executor needs dask.distributed: "
                          "pip install 'dask[distributed]'") from err
    with contextlib.ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(Client(scheduler))
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=n_workers, threads_per_worker=1, processes=True,
                dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        futures = {client.submit(run_case, worker, i, case, pure=False,
                                 key=f"case-{i}-{os.getpid()}-{time.time_ns()}"): (i, case)
                   for i, case in items}
        try:
            for future in as_completed(futures):
                i, case = futures[future]
                try:
                    yield future.result()
                except Exception as err:   # e.g. KilledWorker: the process died repeatedly
                    yield {"case": i, **case, "status": "failed", "wall_s": float("nan"),
                           "error": f"{type(err).__name__}: {err}"}
        finally:
            client.cancel(list(futures))


# -- CSV written as the records arrive -----------------------------------------------------
class _IncrementalCsv:
    """Holds the records so far and rewrites the whole file at each one: a temporary file,
    flushed to disk, then renamed over the CSV (atomic on POSIX and Windows), so the CSV on
    disk is always complete: never a half-written row, whenever the run is interrupted."""

    def __init__(self, path: Path, rows=()):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = list(rows)
        self.columns: list[str] = _ordered([k for r in self.rows for k in r])
        self._write()

    def add(self, record: dict) -> None:
        self.rows.append(record)
        if any(k not in self.columns for k in record):
            self.columns = _ordered(self.columns + [k for k in record if k not in self.columns])
        self._write()

    def _write(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, self.columns, restval="")
            if self.columns:
                w.writeheader()
            w.writerows(sorted(self.rows, key=lambda r: int(r["case"])))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)


def _parse(text: str):
    """A CSV cell back to a number where it is one (floats round-trip: the CSV holds repr)."""
    try:
        return float(text)
    except ValueError:
        return text


def _same(value, text: str) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value) == text
    try:
        return float(text) == float(value)
    except ValueError:
        return False


def finished_records(out_csv: Path | str, cases: list[dict], fingerprint: str = "") -> dict:
    """{case index: record} of the cases that an earlier run of this study finished
    (status ok) in ``out_csv``: a row is reused only when every key of the case has the
    same value and its ``fingerprint`` column (e.g. the FMU's GUID) matches."""
    path = Path(out_csv)
    if not path.is_file():
        return {}
    with open(path, newline="") as fh:
        old = [row for row in csv.DictReader(fh) if row.get("status") == "ok"
               and row.get("fingerprint", "") == fingerprint]
    done = {}
    for i, case in enumerate(cases):
        for row in old:
            if all(k in row and _same(v, row[k]) for k, v in case.items()):
                record = {k: (v if k in ("status", "error", "fingerprint") else _parse(v))
                          for k, v in row.items()}
                record.update(case)
                record["case"] = i
                done[i] = record
                old.remove(row)
                break
    return done


def _ordered(columns: list[str]) -> list[str]:
    """'case' first, status/error/wall_s last, the others in order of appearance."""
    body = [c for c in columns if c != "case" and c not in META_COLUMNS]
    return ["case"] + body + [c for c in META_COLUMNS if c in columns]


def _describe(case: dict, width: int = 60) -> str:
    text = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in case.items())
    return text if len(text) <= width else text[:width - 3] + "..."


def run_study(cases: list[dict], worker: Callable[[dict], dict], out_csv: Path | str,
              scheduler: str | None = None, local_cluster: bool = False,
              n_workers: int | None = None, progress: bool = True,
              resume: bool = True, fingerprint: str = "") -> list[dict]:
    """Run ``worker`` on every case in parallel; write and return one record per case.

    Executor: a local process pool (default; ``n_workers`` processes, default one per
    core), a dask.distributed cluster at ``scheduler`` ("tcp://HOST:PORT"), or a dask
    LocalCluster of ``n_workers`` processes when ``local_cluster`` is true. Records are
    written to ``out_csv`` as the cases finish (see the module docstring) and returned in
    case order: ``{"case": i, **case, **worker(case), "status", "error", "wall_s"}``.

    ``resume`` (default): the cases that a previous run already finished in ``out_csv``
    (same case values, status ok, same ``fingerprint``, see :func:`finished_records`) are
    kept and not run again, so a re-run after an interruption goes on where it stopped.
    ``fingerprint`` names what the results depend on beyond the case (sweep: the FMU's
    GUID, which changes with every build); it becomes a column when not empty.
    """
    cases = [dict(c) for c in cases]
    if scheduler and local_cluster:
        raise ValueError("give either scheduler or local_cluster, not both")
    n_workers = int(n_workers or os.cpu_count() or 1)
    if n_workers < 1:
        raise ValueError(f"n_workers = {n_workers}: must be >= 1")
    by_index = finished_records(out_csv, cases, fingerprint) if resume else {}
    sink = _IncrementalCsv(Path(out_csv), [by_index[i] for i in sorted(by_index)])
    todo = [(i, case) for i, case in enumerate(cases) if i not in by_index]
    if progress and by_index:
        print(f"study: {len(by_index)} of {len(cases)} cases already done in {out_csv} "
              "(kept; resume=False runs them again)", file=sys.stderr, flush=True)
    if not todo:
        return [by_index[i] for i in sorted(by_index)]
    if fingerprint:
        worker = partial(_with_fingerprint, worker, fingerprint)
    if scheduler or local_cluster:
        records = _dask(worker, todo, scheduler, local_cluster, n_workers)
        where = f"dask {'scheduler ' + scheduler if scheduler else f'LocalCluster ({n_workers} workers)'}"
    else:
        records = _local_pool(worker, todo, min(n_workers, len(todo)))
        where = f"local process pool ({min(n_workers, len(todo))} workers)"
    if progress:
        print(f"study: {len(todo)} cases on a {where} -> {out_csv}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    with contextlib.closing(records):
        for record in records:
            by_index[record["case"]] = record
            sink.add(record)
            if progress:
                state = "ok" if record["status"] == "ok" else f"FAILED: {record['error']}"
                print(f"[{len(by_index)}/{len(cases)}] case {record['case']} "
                      f"{_describe(cases[record['case']])}: {state} in {record['wall_s']:.2f} s",
                      file=sys.stderr, flush=True)
    if progress:
        failed = sum(r["status"] != "ok" for r in by_index.values())
        print(f"study: {len(by_index) - failed} ok, {failed} failed, wall {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    return [by_index[i] for i in sorted(by_index)]
