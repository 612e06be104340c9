"""``python -m bench.reliability CAMPAIGN [--quick]``: run one campaign, print one JSON object.

Campaigns: ``fuzz`` (10^6 frames in-process, signing on, both links with flash faults, the
real b2fc over its pty), ``faults`` (uploads and flights through a faulty line, link loss),
``crash`` (SIGKILL of b2fc mid-upload and mid-flight), ``soak`` (30 min of virtual flight
telemetry through the recorder). ``--quick`` runs a small slice of each (what the tests run,
roughly).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any


def _fuzz(a: argparse.Namespace) -> list[dict[str, Any]]:
    from bench.reliability.fuzz import inprocess  # noqa: PLC0415
    from bench.reliability.ptyfuzz import over_pty  # noqa: PLC0415

    n = a.frames or (20_000 if a.quick else 1_000_000)
    q = a.quick
    return [
        inprocess(n, seed=a.seed),
        inprocess(n // 4, seed=a.seed + 1, signing=True),
        inprocess(n // 4, seed=a.seed + 4, hil=True, flash_faults="any", chunk=50),
        inprocess(n // 8, seed=a.seed + 5, signing=True, hil=True, flash_faults="any", chunk=50),
        inprocess(n // 8, seed=a.seed + 6, flash_faults="params"),
        over_pty(1_000 if q else 20_000, seed=a.seed + 2, baud=115200),
        over_pty(2_000 if q else 100_000, seed=a.seed + 3, signing=True, baud=921600),
    ]


def _faults(a: argparse.Namespace) -> list[dict[str, Any]]:
    from bench.reliability import faults, linkloss  # noqa: PLC0415

    q = a.quick
    rates = [(k, r) for k in ("drop", "flip", "burst") for r in (0.001, 0.01, 0.05)]
    seeds = 3 if q else 20
    out: list[dict[str, Any]] = [
        {"campaign": "upload through faults, 7 KB table", "rows": faults.upload_sweep(
            rates, seeds, n_samples=300, max_s=120.0)},
        {"campaign": "upload through faults, 48 KB table", "rows": faults.upload_sweep(
            [(k, r) for k, r in rates if r <= 0.01], max(2, seeds // 2), n_samples=2000,
            max_s=300.0)},
    ]  # fmt: skip
    flights = [faults.flight_trial(k, r, s) for k, r in rates for s in range(2 if q else 5)]
    cuts = [faults.flight_trial("drop", 0.0, s, cut_s=c) for s, c in enumerate((1.0, 3.0))]
    out.append({"campaign": "flight through faults", "trials": flights + cuts})
    out.append(
        {
            "campaign": "link lost mid-flight (real b2fc)",
            "trials": [
                linkloss.run(outage_s=o, seed=k, speed=1.0) for k, o in enumerate((1.0, 2.0, 3.0))
            ],
        }
    )
    return out


def _crash(a: argparse.Namespace) -> list[dict[str, Any]]:
    from bench.reliability import crash  # noqa: PLC0415

    return [crash.campaign(6 if a.quick else 40, seed=a.seed)]


def _soak(a: argparse.Namespace) -> list[dict[str, Any]]:
    from bench.reliability import soak  # noqa: PLC0415

    minutes = 2.0 if a.quick else 30.0
    return [soak.inprocess(minutes), soak.process(minutes)]


CAMPAIGNS: dict[str, Callable[[argparse.Namespace], list[dict[str, Any]]]] = {
    "fuzz": _fuzz, "faults": _faults, "crash": _crash, "soak": _soak,
}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.reliability")
    p.add_argument("campaign", choices=sorted(CAMPAIGNS))
    p.add_argument("--quick", action="store_true", help="a small slice")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frames", type=int, default=0, help="fuzz: in-process frames")
    a = p.parse_args(argv)
    t0 = time.perf_counter()
    runs = CAMPAIGNS[a.campaign](a)
    out = {
        "campaign": a.campaign,
        "quick": a.quick,
        "wall_s": round(time.perf_counter() - t0, 1),
        "load_avg": os.getloadavg(),
        "runs": runs,
    }
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
