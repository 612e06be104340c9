"""Where ``b2gs hil`` and ``b2gs demo`` get a reference when none is given.

The default launch plan is made once by the planner (``groundstation.planning``) and cached
as ``<b2gs cache>/plans/default-launch-<key>.b2r``, the key hashing the planner's default
parameters, so later runs start flying at once. ``b2gs plan launch --out FILE.b2r`` makes
the same file by hand.
"""

from __future__ import annotations

import hashlib
import importlib
import os
from collections.abc import Callable
from pathlib import Path

from groundstation.errors import HilError
from groundstation.hil.reference import Reference, from_bytes
from protocols.dialect import cache_dir


def _planner() -> Callable[[], bytes] | None:
    """The planner's default-launch entry point, if this installation has one."""
    try:
        launch = importlib.import_module("groundstation.planning.launch")
        export = importlib.import_module("groundstation.planning.reference_export")
    except ImportError:
        return None
    plan = getattr(launch, "plan_launch", None)
    to_bytes = getattr(export, "reference_bytes", None)
    if plan is None or to_bytes is None:
        return None

    def run() -> bytes:
        return bytes(to_bytes(plan()))

    return run


def _key() -> str:
    from groundstation.planning.params import default_toml  # noqa: PLC0415

    return hashlib.sha256(default_toml().encode()).hexdigest()[:12]


def cached_path() -> Path:
    return cache_dir() / "plans" / f"default-launch-{_key()}.b2r"


def default_reference(*, log: Callable[[str], None] = print) -> Reference:
    """The cached default launch plan, planning it first when there is none."""
    path = cached_path()
    if path.exists():
        return from_bytes(path.read_bytes(), str(path))
    plan = _planner()
    if plan is None:
        raise HilError(
            "no default launch plan: this installation has no launch planner "
            "(groundstation.planning.launch); give one with --ref FILE.b2r"
        )
    log("planning the default launch (once; the plan is cached) ...")
    data = plan()
    ref = from_bytes(data, "the planner's default launch")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)  # atomic: parallel runs see all or nothing
    return from_bytes(data, str(path)) if ref else ref
