"""The planning side of the backend: maneuvers, the solve with live progress, ``.b2r`` export.

The launch is :func:`groundstation.planning.launch.plan_launch`. The ``.b2r`` comes from the
planner's own exporter (``groundstation.planning.reference_export``) when this build has one,
else from the HIL layer's 100 Hz sampling of the plan's Hermite-Simpson interpolant (the same
bytes ``b2gs hil`` flies by default).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from groundstation.errors import B2Error
from groundstation.hil.plan_source import sample_plan
from groundstation.planning import launch
from groundstation.planning.result import Progress
from groundstation.tui.model import (
    ManeuverInfo,
    PlanOptions,
    PlanProgress,
    PlanSummary,
    ProgressFn,
)

EXPORT_MODULE = "groundstation.planning.reference_export"
EXPORTER_NAMES = ("reference_bytes", "to_b2r_bytes", "encode_plan")
STATE_PITCH, STATE_ALT, STATE_TAIL = "q_y", "p_z", "q_DV"


def maneuvers() -> Sequence[ManeuverInfo]:
    return (
        ManeuverInfo("launch", True),
        ManeuverInfo("banked turn", False, "planner gives no live progress or .b2r yet"),
    )


def plan(options: PlanOptions, progress: ProgressFn) -> PlanSummary:
    if options.maneuver != "launch":
        raise B2Error(f"the {options.maneuver} maneuver cannot be planned from the TUI yet")

    def relay(p: Progress) -> None:
        progress(PlanProgress(p.iteration, p.cost, p.inf_pr, p.inf_du))

    opts = launch.LaunchOptions(
        altitude_m=options.altitude, speed_ms=options.speed, knots=options.knots
    )
    result = launch.plan_launch(opts, progress=relay)  # PlanInfeasible names the constraints
    r = result.result
    names = list(r.state_names)
    summary = result.summary()

    def column(name: str) -> tuple[float, ...]:
        return tuple(float(v) for v in r.x[:, names.index(name)])

    return PlanSummary(
        success=bool(r.success),
        message=f"launch at {result.launch_angle_deg:.1f} deg, t_f {result.tf:.2f} s",
        cost=float(r.cost),
        iterations=int(result.iterations),
        t=tuple(float(v) for v in r.t),
        pitch=column(STATE_PITCH),
        alt=column(STATE_ALT),
        tail=column(STATE_TAIL),
        sim_gap=float(summary["max_position_deviation_m"]),
        handle=result,
    )


def _exporter() -> Callable[[Any], bytes] | None:
    try:
        module = importlib.import_module(EXPORT_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != EXPORT_MODULE:
            raise
        return None
    for name in EXPORTER_NAMES:
        fn = getattr(module, name, None)
        if fn is not None:
            return fn
    return None


def save(summary: PlanSummary, path: Path) -> Path:
    """Write the plan's ``.b2r`` to ``path`` atomically; returns the path."""
    plan_obj = summary.handle
    if not isinstance(plan_obj, launch.LaunchPlan):
        raise B2Error("nothing to save: plan a launch first")
    exporter = _exporter()
    data = bytes(exporter(plan_obj)) if exporter else sample_plan(plan_obj.result)
    if path.suffix != ".b2r":
        path = path.with_suffix(".b2r")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path
