"""The banked turn the HIL tests fly: planned once (about 15 s with a warm cache; the first
plan of a parameter set also compiles the planner's derivatives), then cached."""

from __future__ import annotations

from functools import cache

from groundstation.hil.plan_source import default_reference
from groundstation.hil.reference import Reference


@cache
def turn_reference() -> Reference:
    return default_reference("turn", log=lambda _m: None)
