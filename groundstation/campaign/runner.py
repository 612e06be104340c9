"""Running a campaign: flights on a local process pool or a Dask cluster, rows streamed back.

Executors (:func:`executor`):

* ``"local"``: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes
  (spawned, not forked). A pool that breaks (a worker killed) is replaced and the flights it
  had not returned are submitted again, up to :data:`POOL_RESTARTS` times.
* ``"tcp://host:8786"``: a Dask distributed scheduler (the optional ``cluster`` extra). The
  reference is scattered to the workers once; one task per flight; a worker that dies has its
  flights rerun elsewhere by the scheduler (a flight that kills ``allowed-failures`` workers
  is recorded FAILED). Workers need this package and ``b2fc``; run one worker process per
  core with one thread each (``dask worker ADDRESS --nworkers auto --nthreads 1``).

:func:`run` skips the flights already recorded in the output directory (their keys, every
input of the flight), writes each row into the table's parts as it arrives (a row that
arrives twice is counted once), shows progress with rate and ETA, and compacts the table at
the end, also when interrupted (what was flown stays, and a rerun goes on from there).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import secrets
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

from groundstation.campaign import table
from groundstation.campaign.space import FlightSpec
from groundstation.campaign.table import PartWriter, Row
from groundstation.campaign.worker import failed_row, fly_row
from groundstation.errors import HilError, InputError

POOL_RESTARTS = 3
FLUSH_EVERY_S = 10.0
#: how long to try reaching a Dask scheduler before saying it cannot be reached
CONNECT_TIMEOUT_S = 10.0


class Backend(Protocol):
    """Flies specs and yields their rows in the order they finish."""

    name: str
    workers: int

    def rows(self, specs: Sequence[FlightSpec], ref_data: bytes, log_dir: str | None
             ) -> Iterator[Row]: ...  # fmt: skip

    def close(self) -> None: ...


class LocalPool:
    """A local process pool (see the module docstring)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}")
        self.workers = workers or os.cpu_count() or 1
        self.restarts = 0
        self._pool: cf.ProcessPoolExecutor | None = None

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)

    def rows(self, specs: Sequence[FlightSpec], ref_data: bytes, log_dir: str | None
             ) -> Iterator[Row]:  # fmt: skip
        pending = {s.key: s for s in specs}
        while pending:
            self._pool = self._pool or self._new_pool()
            futures = {
                self._pool.submit(fly_row, s, ref_data, log_dir): s for s in pending.values()
            }
            try:
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    pending.pop(row.key, None)
                    yield row
            except cf.process.BrokenProcessPool:
                for fut in futures:
                    fut.cancel()
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None
                self.restarts += 1
                if self.restarts > POOL_RESTARTS:
                    raise HilError(
                        f"the local worker pool broke {self.restarts} times (a worker was "
                        f"killed each time); {len(pending)} flights not flown"
                    ) from None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskCluster:
    """A Dask distributed scheduler by address (see the module docstring)."""

    name = "dask"

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client  # noqa: PLC0415 (optional extra)
        except ImportError as exc:
            raise HilError(
                "a Dask scheduler needs the optional 'cluster' extra: pip install 'b2gs[cluster]'"
            ) from exc
        self.address = address
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise HilError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
        try:
            self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            self.client.close()
            raise HilError(
                f"the Dask scheduler at {address} has no workers (start some: "
                f"dask worker {address} --nworkers auto --nthreads 1)"
            ) from None
        self.workers = sum(self.client.nthreads().values())
        self.run_id = secrets.token_hex(4)

    def rows(self, specs: Sequence[FlightSpec], ref_data: bytes, log_dir: str | None
             ) -> Iterator[Row]:  # fmt: skip
        from distributed import as_completed  # noqa: PLC0415
        from distributed.scheduler import KilledWorker  # noqa: PLC0415

        ref = self.client.scatter(ref_data, broadcast=True, hash=False)
        submit = self.client.submit
        futures = {
            submit(fly_row, s, ref, log_dir, key=f"b2-flight-{s.key}-{self.run_id}", pure=False): s
            for s in specs
        }
        try:
            for fut in as_completed(futures):
                spec = futures[fut]
                try:
                    yield fut.result()
                except KilledWorker as exc:
                    yield failed_row(spec, "FAILED", f"killed the workers that flew it: {exc}", 0)
                fut.release()
        except BaseException:  # interrupted, or a flight raised (a bug): fly no more
            self.client.cancel(list(futures))
            raise

    def close(self) -> None:
        self.client.close()


def executor(spec: str = "local", workers: int | None = None) -> Backend:
    """``"local"`` (a process pool of ``workers``) or a Dask scheduler ``tcp://host:port``."""
    if spec in ("", "local"):
        return LocalPool(workers)
    if "://" not in spec:
        raise InputError(
            f"executor {spec!r}: use 'local' or a Dask scheduler address tcp://host:port"
        )
    return DaskCluster(spec)


class Observer(Protocol):
    """What :func:`run` reports as it goes (a progress bar, a line per flight)."""

    def start(self, todo: int, skipped: int) -> None: ...

    def row(self, row: Row) -> None: ...

    def close(self) -> None: ...


class Progress:
    """Flights done of those to fly, with rate and ETA: one line redrawn on a terminal, a
    line every ``every_s`` otherwise."""

    def __init__(self, stream: IO[str] | None = None, every_s: float = 10.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s
        self.total = self.done = self.failed = 0
        self.t0 = time.monotonic()
        self._last = -math.inf
        self.tty = self.stream.isatty()

    def start(self, todo: int, skipped: int) -> None:
        self.total, self.t0 = todo, time.monotonic()
        if skipped:
            print(f"{skipped} flights already recorded: skipped", file=self.stream)

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        rate = self.done / elapsed * 60 if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = _clock(left / rate * 60) if rate > 0 and left else "-"
        width = 24
        fill = round(width * self.done / self.total) if self.total else width
        bar = "#" * fill + "." * (width - fill)
        failed = f", {self.failed} failed or refused" if self.failed else ""
        return (f"[{bar}] {self.done}/{self.total} flights{failed}, {rate:.0f}/min, "
                f"ETA {eta}")  # fmt: skip

    def row(self, row: Row) -> None:
        self.done += 1
        self.failed += row.values["outcome"] in ("FAILED", "REFUSED")
        now = time.monotonic()
        if self.tty:
            print(f"\r{self.line()}", end="", file=self.stream, flush=True)
        elif now - self._last >= self.every_s or self.done == self.total:
            self._last = now
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty and self.done:
            print(file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


@dataclass(frozen=True)
class Outcome:
    """What :func:`run` did."""

    flights: int  # of the sweep
    skipped: int  # recorded before
    flown: int
    failed: int  # FAILED among the flown (the flight computer stalled or died, twice)
    refused: int  # REFUSED (the flight computer refused to arm, say)
    duplicates: int  # rows that arrived twice (counted once)
    wall_s: float
    table: Any  # the compacted flights (pyarrow.Table)

    @property
    def per_minute(self) -> float:
        return self.flown / self.wall_s * 60 if self.wall_s > 0 else 0.0


def run(
    specs: Sequence[FlightSpec],
    ref_data: bytes,
    backend: Backend,
    out: Path,
    *,
    params: Sequence[str] = (),
    log_dir: Path | None = None,
    observer: Observer | None = None,
) -> Outcome:
    """Fly the ``specs`` not yet recorded in ``out`` (see the module docstring)."""
    done = table.recorded(out)
    todo = [s for s in specs if s.key not in done]
    order = {s.key: i for i, s in enumerate(specs)}
    writer = PartWriter(out, params)
    seen: set[str] = set()
    dup = failed = refused = 0
    t0 = last_flush = time.monotonic()
    if observer is not None:
        observer.start(len(todo), len(specs) - len(todo))
    try:
        for row in backend.rows(todo, ref_data, None if log_dir is None else str(log_dir)):
            if row.key in seen:
                dup += 1
                continue
            seen.add(row.key)
            failed += row.values["outcome"] == "FAILED"
            refused += row.values["outcome"] == "REFUSED"
            writer.add(row)
            if observer is not None:
                observer.row(row)
            if time.monotonic() - last_flush >= FLUSH_EVERY_S:
                writer.flush()
                last_flush = time.monotonic()
    finally:
        if observer is not None:
            observer.close()
        writer.flush()
        flights = table.compact(out, order)
    return Outcome(len(specs), len(specs) - len(todo), len(seen), failed, refused, dup,
                   time.monotonic() - t0, flights)  # fmt: skip
