"""Monte Carlo campaigns: N perturbed hand launches flown in parallel, each with its own b2fc.

Flight ``i`` of a campaign with base seed ``S`` uses seed ``S + i``, so a campaign is
reproducible and any one flight can be re-flown alone (``b2gs hil --seed S+i``). Each flight
is a separate call of :func:`run_one` in a worker process: it builds (or reuses) the worker's
plant, starts its own ``b2fc`` on fresh pseudo-terminals and returns a picklable
:class:`~groundstation.hil.flight.FlightResult`; a failed flight is returned as a
:class:`FailedFlight` (message only) rather than aborting the campaign.

Executors: a local ``concurrent.futures.ProcessPoolExecutor`` (``workers`` processes), or a
Dask distributed scheduler given by address (``tcp://host:8786``) through its
``concurrent.futures`` interface (``distributed.Client(addr).get_executor()``). Dask is the
optional ``cluster`` extra and is imported only when asked for; workers there need this
package installed and ``b2fc`` runnable.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from groundstation.errors import B2Error, HilError
from groundstation.hil.flight import FlightConfig, FlightResult, fly, plant_for
from groundstation.hil.reference import Reference, from_bytes
from protocols.errors import ProtocolError


@dataclass(frozen=True)
class FailedFlight:
    seed: int
    error: str


@dataclass(frozen=True)
class Campaign:
    flights: tuple[FlightResult, ...]
    failed: tuple[FailedFlight, ...]

    @property
    def triggered(self) -> tuple[FlightResult, ...]:
        return tuple(f for f in self.flights if f.trigger_s is not None)


def run_one(
    ref_data: bytes, cfg: FlightConfig, log_path: str | None = None
) -> FlightResult | FailedFlight:
    """One flight in a worker (top level, so it pickles)."""
    try:
        ref = from_bytes(ref_data)
        return fly(ref, cfg, log_path=log_path, plant=plant_for(ref, cfg.integrator))
    except (B2Error, ProtocolError, OSError) as exc:
        return FailedFlight(cfg.seed, str(exc))


@contextmanager
def executor(spec: str = "local", workers: int | None = None) -> Iterator[cf.Executor]:
    """``"local"``: a process pool; ``"tcp://..."``: a Dask distributed scheduler."""
    if spec in ("", "local", "process"):
        n = workers or max(1, min(4, os.cpu_count() or 1))
        with cf.ProcessPoolExecutor(max_workers=n) as ex:
            yield ex
        return
    if "://" not in spec:
        raise HilError(
            f"executor {spec!r}: use 'local' or a Dask scheduler address tcp://host:port"
        )
    try:
        from distributed import Client  # noqa: PLC0415 (optional extra)
    except ImportError as exc:
        raise HilError(
            "a Dask scheduler needs the optional 'cluster' extra: pip install 'b2gs[cluster]'"
        ) from exc
    try:
        client = Client(spec, timeout=10)
    except OSError as exc:
        raise HilError(f"cannot reach the Dask scheduler at {spec}: {exc}") from exc
    try:
        yield client.get_executor()
    finally:
        client.close()


def campaign(
    ref: Reference,
    cfg: FlightConfig,
    runs: int,
    *,
    ex: cf.Executor,
    log_dir: str | Path | None = None,
    on_result: Callable[[FlightResult | FailedFlight], None] | None = None,
) -> Campaign:
    """Fly ``runs`` flights with seeds ``cfg.seed + i`` on ``ex``; results in seed order."""
    if runs < 1:
        raise HilError(f"runs must be >= 1, got {runs}")
    plant_for(ref, cfg.integrator)  # compile once here: workers load the cached .so
    futures = []
    for i in range(runs):
        log = None if log_dir is None else str(Path(log_dir) / f"flight-{cfg.seed + i:04d}.tlog")
        futures.append(ex.submit(run_one, ref.data, replace(cfg, seed=cfg.seed + i), log))
    results: list[FlightResult | FailedFlight] = []
    for fut in futures:
        r = fut.result()
        results.append(r)
        if on_result is not None:
            on_result(r)
    return Campaign(
        flights=tuple(r for r in results if isinstance(r, FlightResult)),
        failed=tuple(r for r in results if isinstance(r, FailedFlight)),
    )
