"""The maneuvers the planner knows, by name: ``b2gs plan <name>``, the TUI's planner and the
HIL plan sources all look them up here. A new maneuver is a module defining a
:class:`~groundstation.planning.maneuver.Maneuver` and one entry below."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from groundstation.errors import ParameterError
from groundstation.planning import launch, turn
from groundstation.planning.maneuver import Maneuver

MANEUVERS: Mapping[str, Maneuver] = MappingProxyType(
    {m.name: m for m in (launch.MANEUVER, turn.MANEUVER)}
)


def maneuver(name: str) -> Maneuver:
    """The maneuver called ``name`` (its registry name or its label)."""
    for m in MANEUVERS.values():
        if name in (m.name, m.label):
            return m
    raise ParameterError(f"unknown maneuver {name!r}; known: {', '.join(MANEUVERS)}")


__all__ = ["MANEUVERS", "maneuver"]
