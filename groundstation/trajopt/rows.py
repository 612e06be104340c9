"""The named rows of a transcribed problem: where each constraint group sits, its bounds.

:class:`GroupSplit` sorts a problem's constraint groups by where a transcription evaluates
them (interval midpoints, knots, integrals, boundary); :func:`name_groups` writes each
group's bounds into the rows it occupies and names them (a :class:`NamedRows` per group, and
per simple bound of a state, a control and the final time), which is how a failed solve
reports what it violated and where; :func:`bounds_vectors` lays out the variable bounds.
Shared by the explicit (:mod:`groundstation.trajopt.layout`) and implicit
(:mod:`groundstation.trajopt.implicit`) Hermite-Simpson transcriptions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.trajopt.constraints import ConstraintGroup
from groundstation.trajopt.ocp import OptimalControlProblem


@dataclass
class NamedRows:
    """Rows (or variables, for bounds) of one named group; ``inst`` is the knot or interval
    index of each row (or the component, for boundary and integral groups)."""

    name: str
    rows: np.ndarray
    kind: str  # "interval" | "knot" | "integral" | "boundary" | "tf"
    inst: np.ndarray
    is_bound: bool = False

    def where(self, i: int, t: np.ndarray) -> str:
        k = int(self.inst[i])
        if self.kind == "interval":
            return f"interval {k} midpoint (t={0.5 * (t[k] + t[k + 1]):.4g} s)"
        if self.kind == "knot":
            return f"knot {k} (t={t[k]:.4g} s)"
        if self.kind == "tf":
            return "the final time"
        return f"component {k}" if self.rows.size > 1 else self.kind


@dataclass(frozen=True)
class GroupSplit:
    """A problem's constraint groups by where the transcription evaluates them."""

    midpoint: list[ConstraintGroup]
    knot: list[ConstraintGroup]
    integral: list[ConstraintGroup]
    boundary: list[ConstraintGroup]

    @classmethod
    def of(cls, ocp: OptimalControlProblem) -> GroupSplit:
        g = ocp.groups
        return cls(
            [c for c in g if c.kind == "path" and c.midpoints],
            [c for c in g if c.kind == "path"],
            [c for c in g if c.kind == "integral"],
            [c for c in g if c.kind == "boundary"],
        )

    @staticmethod
    def size(groups: list[ConstraintGroup]) -> int:
        return sum(g.size for g in groups)


def set_group_bounds(
    lbg: np.ndarray, ubg: np.ndarray, rows: np.ndarray, grp: ConstraintGroup
) -> None:
    """Write ``grp``'s bounds into the rows it occupies (one row set per instance)."""
    lbg[rows] = grp.lower[None, :] if rows.ndim == 2 else grp.lower
    ubg[rows] = grp.upper[None, :] if rows.ndim == 2 else grp.upper


def name_groups(
    ocp: OptimalControlProblem,
    split: GroupSplit,
    lbg: np.ndarray,
    ubg: np.ndarray,
    *,
    knots: int,
    stride: int,
    per_interval: int,
    midpoint_offset: int,
    knot_base: int,
    per_knot: int,
    knot_offset: int,
    integral_base: int,
    boundary_base: int,
) -> list[NamedRows]:
    """Name the rows of every constraint group (and write their bounds), then the simple
    bounds of states, controls and the final time. The dynamics rows are the caller's."""
    n = knots
    ks, kn = np.arange(n - 1), np.arange(n)
    named: list[NamedRows] = []
    offset = midpoint_offset
    for grp in split.midpoint:
        rows = ks[:, None] * per_interval + offset + np.arange(grp.size)[None, :]
        set_group_bounds(lbg, ubg, rows, grp)
        inst = np.repeat(ks, grp.size)
        named.append(NamedRows(f"{grp.name} (midpoints)", rows.ravel(), "interval", inst))
        offset += grp.size
    offset = knot_offset
    for grp in split.knot:
        rows = knot_base + kn[:, None] * per_knot + offset + np.arange(grp.size)[None, :]
        set_group_bounds(lbg, ubg, rows, grp)
        named.append(NamedRows(grp.name, rows.ravel(), "knot", np.repeat(kn, grp.size)))
        offset += grp.size
    for base, groups, kind in (
        (integral_base, split.integral, "integral"),
        (boundary_base, split.boundary, "boundary"),
    ):
        offset = 0
        for grp in groups:
            rows = base + offset + np.arange(grp.size)[None, :]
            set_group_bounds(lbg, ubg, rows, grp)
            named.append(NamedRows(grp.name, rows.ravel(), kind, np.arange(grp.size)))
            offset += grp.size
    for i, name in enumerate(ocp.state_names):
        named.append(NamedRows(f"bound {name}", kn * stride + i, "knot", kn, True))
    for j, name in enumerate(ocp.control_names):
        named.append(NamedRows(f"bound {name}", kn * stride + ocp.nx + j, "knot", kn, True))
    if ocp.free_time:
        named.append(NamedRows("bound tf", np.array([n * stride]), "tf", np.zeros(1), True))
    return named


def bounds_vectors(
    ocp: OptimalControlProblem, knots: int, extra: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """``(lbx, ubx)``: per knot the state and control bounds, then ``extra`` per-knot blocks
    (each a ``(lower, upper)`` pair of ``(N, m)`` arrays), then the final time's bounds."""
    xlo, xhi = ocp.state_bounds(knots)
    ulo, uhi = ocp.control_bounds(knots)
    lows = [xlo, ulo, *(lo for lo, _ in extra)]
    highs = [xhi, uhi, *(hi for _, hi in extra)]
    tlo, thi = ocp.tf_bounds
    tail_lo, tail_hi = ([tlo], [thi]) if ocp.free_time else ([], [])
    lbx = np.concatenate([np.hstack(lows).ravel(), tail_lo])
    ubx = np.concatenate([np.hstack(highs).ravel(), tail_hi])
    return lbx, ubx
