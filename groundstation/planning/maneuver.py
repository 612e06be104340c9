"""One contract for every maneuver: a :class:`Maneuver` plans to a :class:`Plan`.

A plan carries its transcription result, its re-simulation, its accuracy (each stated bound
against what the plan achieved), a summary and its reference table
(:meth:`Plan.reference`); :func:`groundstation.planning.exports.write_reference` writes any
plan the same way, and the table's identity is its content's (:func:`protocols.b2r.identity`).
The registry (:mod:`groundstation.planning.registry`) lists the maneuvers; ``b2gs plan
<name>``, the TUI's planner and the HIL plan sources all go through it, so a new maneuver is
its own module and one line there.

A maneuver's options are a frozen dataclass whose fields carry their command-line flag and
help (:func:`option`): the CLI builds its arguments from them, the TUI sets them by the same
names.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from groundstation.errors import PlanInfeasible
from groundstation.planning.params import B2Params
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import ProgressFn, Result
from groundstation.trajopt.verify import Verification
from protocols import b2r

#: the flight computer's control period: a reference table holds one sample per loop tick
SAMPLE_PERIOD_US = 10_000
DEG = math.pi / 180.0


class PlanInaccurate(PlanInfeasible):
    """A plan was found but breaks its maneuver's stated accuracy bounds; not written."""


def option(default: Any, help: str, *, flag: str, **argparse: Any) -> Any:
    """A maneuver option: its default, its ``--flag`` and help text (and any further argparse
    keywords, e.g. ``choices``). ``None`` as the default means "from the parameter file" or
    "chosen by the planner", as the help says."""
    return field(default=default, metadata={"flag": flag, "help": help, "argparse": argparse})


@dataclass(frozen=True)
class Check:
    """One stated bound against what the plan achieved."""

    name: str
    value: float
    limit: float
    relation: Literal["<=", ">="]
    unit: str = ""

    @property
    def ok(self) -> bool:
        if not math.isfinite(self.value):
            return False
        return self.value <= self.limit if self.relation == "<=" else self.value >= self.limit

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        state = "ok" if self.ok else "VIOLATED"
        return f"{self.name} {self.value:.3g}{unit} (bound {self.relation} {self.limit:g}): {state}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": self.value,
            "bound": self.limit,
            "relation": self.relation,
            "unit": self.unit,
            "ok": self.ok,
        }


@dataclass(frozen=True)
class Accuracy:
    """A plan's accuracy: the checks made at planning time and, for a maneuver whose bounds
    are closed loop, the state of that verification."""

    checks: tuple[Check, ...]
    closed_loop: str = "not required (open-loop bounds)"

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def __str__(self) -> str:
        return "\n".join([*(str(c) for c in self.checks), f"closed loop: {self.closed_loop}"])

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "checks": [c.to_dict() for c in self.checks],
                "closed_loop": self.closed_loop}  # fmt: skip


@dataclass(frozen=True)
class Trial:
    """One solve of a search (a final time, a grid) and how it ended."""

    knots: int
    tf: float
    success: bool
    cost: float
    iterations: int
    violated: str = ""  # the worst violated groups, when it failed

    def __str__(self) -> str:
        head = f"t_f = {self.tf:.3f} s, {self.knots} knots"
        if self.success:
            return f"{head}: ok, cost {self.cost:.5g} ({self.iterations} iterations)"
        return f"{head}: failed ({self.iterations} iterations): {self.violated}"


@dataclass(frozen=True)
class Plan:
    """A verified plan of one maneuver, the one shape every consumer sees.

    ``result`` is the final transcription result (on ``problem``), ``solves`` every solve
    that produced it, in order, with their statistics; ``verification`` the open-loop
    re-simulation; ``accuracy`` the stated bounds against the plan; ``channels`` what the
    reference table holds (``.b2r`` channel name -> state name, or a constant);
    ``details`` the maneuver's own figures (launch angle, final yaw, ...), JSON-ready.
    """

    maneuver: str
    result: Result
    problem: OptimalControlProblem
    verification: Verification
    accuracy: Accuracy
    params: B2Params
    channels: tuple[tuple[str, str | float], ...]
    details: Mapping[str, Any]
    solves: tuple[Result, ...]
    build_seconds: float
    solve_seconds: float
    trials: tuple[Trial, ...] = ()

    # ------------------------------------------------------------------ figures
    @property
    def tf(self) -> float:
        return self.result.tf

    @property
    def duration_s(self) -> float:
        return float(self.result.tf - self.result.t0)

    @property
    def knots(self) -> int:
        return self.result.knots

    @property
    def intervals_per_cycle(self) -> float:
        """Collocation intervals per flap cycle (the grid's spacing against the wingbeat)."""
        h = float(self.result.t[1] - self.result.t[0])
        return 1.0 / (h * self.params.flapping.frequency_hz)

    @property
    def iterations(self) -> int:
        """Every solver iteration the plan cost (all trials of a search, or all solves)."""
        if self.trials:
            return sum(t.iterations for t in self.trials)
        return sum(r.iterations for r in self.solves)

    @property
    def launch_pitch_deg(self) -> float:
        return float(self.column("q_y")[0]) / DEG

    def column(self, name: str) -> np.ndarray:
        """A state (or control) at the knots, by name."""
        r = self.result
        if name in r.state_names:
            return np.asarray(r.x[:, r.state_names.index(name)])
        if name in r.control_names:
            return np.asarray(r.u[:, r.control_names.index(name)])
        raise KeyError(f"{self.maneuver} plan has no state or control {name!r}")

    def summary(self) -> dict[str, Any]:
        """Everything a user or a program wants to know, JSON-ready (``--json``)."""
        return {
            "maneuver": self.maneuver,
            **dict(self.details),
            "duration_s": self.duration_s,
            "knots": self.knots,
            "intervals_per_cycle": self.intervals_per_cycle,
            "cost": self.result.cost,
            "iterations": self.iterations,
            "solves": [r.to_dict() for r in self.solves],
            "build_seconds": self.build_seconds,
            "solve_seconds": self.solve_seconds,
            "trials": [str(t) for t in self.trials],
            "accuracy": self.accuracy.to_dict(),
            "verification": self.verification.to_dict(),
            "success": self.result.success and self.accuracy.ok,
        }

    # ------------------------------------------------------------------ reference
    def reference_columns(self, period_us: int = SAMPLE_PERIOD_US) -> dict[str, np.ndarray]:
        """The reference channels as SI columns, sampled every ``period_us`` from the plan's
        own Hermite-Simpson splines from ``t0`` to the last whole period inside ``tf``."""
        r = self.result
        dt = period_us / 1e6
        n = math.floor((r.tf - r.t0) / dt + 1e-9) + 1
        t = r.t0 + dt * np.arange(n)
        x = np.atleast_2d(r.state(t))
        cols: dict[str, np.ndarray] = {"time": t - r.t0}
        for name, source in self.channels:
            if isinstance(source, str):
                cols[name] = x[:, r.state_names.index(source)]
            else:
                cols[name] = np.full(n, float(source))
        return cols

    def reference(self, period_us: int = SAMPLE_PERIOD_US) -> b2r.ReferenceTable:
        """The plan quantized as the flight computer reads it (Q16.16 channels); its identity
        is :attr:`protocols.b2r.ReferenceTable.identity`."""
        cols = self.reference_columns(period_us)
        return b2r.from_columns({k: v.tolist() for k, v in cols.items()}, period_us)


class PlanFn(Protocol):
    def __call__(
        self, options: Any, params: B2Params, *, progress: ProgressFn | None = None
    ) -> Plan: ...


#: a verifier that flies (or simulates closed loop) a plan and reports against its bounds
ClosedLoopVerifier = Callable[[Plan], Accuracy]


@dataclass(frozen=True)
class Maneuver:
    """A maneuver the planner knows: its name (``b2gs plan <name>``), a label (the TUI's),
    its options type, how to plan and how to draw it, and, when its accuracy bounds are
    closed loop, the verifier that checks them (``None`` until one is registered)."""

    name: str
    label: str
    help: str
    options: type
    plan: PlanFn
    plot: Callable[[Plan, Path], None]
    closed_loop: ClosedLoopVerifier | None = None

    def option_fields(self) -> tuple[Any, ...]:
        return tuple(f for f in fields(self.options) if "flag" in f.metadata)

    def make_options(self, values: Mapping[str, Any]) -> Any:
        """Options from ``{flag name without dashes (altitude, roll0, ...): value}``; names
        this maneuver does not have are ignored, missing ones take their defaults."""
        by_flag = {f.metadata["flag"].lstrip("-").replace("-", "_"): f for f in fields(self.options)
                   if "flag" in f.metadata}  # fmt: skip
        chosen = {by_flag[k].name: v for k, v in values.items() if k in by_flag}
        return self.options(**chosen)


def default_of(f: Any) -> Any:
    """The default of a dataclass field (``MISSING`` has none)."""
    return f.default if f.default is not MISSING else None
