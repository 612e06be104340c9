"""The banked turn the HIL tests fly: planned once (about 15 s with a warm cache; the first
plan of a parameter set also compiles the planner's derivatives), then cached."""

from __future__ import annotations

from functools import cache

from groundstation.hil.reference import Reference
from groundstation.hil.turn_source import flyable_turn


@cache
def turn_reference() -> Reference:
    return flyable_turn(log=lambda _m: None)
