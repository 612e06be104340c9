"""Where ``b2gs hil`` and ``b2gs demo`` get a reference when none is given: any registered
maneuver (:mod:`groundstation.planning.registry`), planned with its default options.

A default plan is made once and cached as ``<b2gs cache>/plans/default-<name>-<key>.b2r``,
the key hashing the parameters, the maneuver's default options and the planner's source
(``groundstation/planning`` and ``groundstation/trajopt``), so later runs start flying at
once and a changed planner never serves a stale plan. ``b2gs plan launch --out FILE.b2r``
makes the same table by hand. The table is the plan's own
(:meth:`groundstation.planning.maneuver.Plan.reference`): one sampling rule, one identity.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

from groundstation.fileio import write_atomic
from groundstation.hil.reference import Reference, from_bytes
from groundstation.planning.maneuver import Plan
from groundstation.planning.params import B2Params, default_toml
from groundstation.planning.registry import maneuver
from groundstation.trajopt.result import ProgressEvent, Step
from protocols import b2r
from protocols.dialect import cache_dir

_SOURCES = (Path(__file__).parents[1] / "planning", Path(__file__).parents[1] / "trajopt")


def _key(name: str) -> str:
    """Hash of what a default plan depends on."""
    h = hashlib.sha256(default_toml().encode())
    h.update(repr(maneuver(name).options()).encode())
    for folder in _SOURCES:
        for src in sorted(folder.glob("*.py")):
            h.update(src.read_bytes())
    return h.hexdigest()[:12]


def cached_path(name: str = "launch") -> Path:
    return cache_dir() / "plans" / f"default-{maneuver(name).name}-{_key(name)}.b2r"


def plan_default(name: str, *, log: Callable[[str], None] = print) -> Plan:
    """Plan maneuver ``name`` with its default options and parameters; each long step is
    logged (a first plan of a parameter set compiles and searches for tens of seconds)."""

    def progress(event: ProgressEvent) -> None:
        if isinstance(event, Step):
            log(f"  {event.text}")

    m = maneuver(name)
    return m.plan(m.options(), B2Params(), progress=progress)


def default_reference(name: str = "launch", *, log: Callable[[str], None] = print) -> Reference:
    """The cached default plan of maneuver ``name``, planning it first when there is none."""
    path = cached_path(name)
    if path.exists():
        return from_bytes(path.read_bytes(), str(path))
    log(f"planning the default {maneuver(name).label} (once; the plan is cached) ...")
    data = b2r.encode(plan_default(name, log=log).reference())
    ref = from_bytes(data, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data)  # parallel runs see all or nothing
    return ref
