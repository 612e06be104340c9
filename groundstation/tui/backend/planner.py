"""The planning side of the backend: maneuvers, the solve with live progress, ``.b2r`` export."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from groundstation.errors import B2Error
from groundstation.tui.model import ManeuverInfo, PlanOptions, PlanSummary, ProgressFn

LAUNCH_MODULE = "groundstation.planning.launch"


def _launch() -> ModuleType | None:
    try:
        return importlib.import_module(LAUNCH_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != LAUNCH_MODULE:
            raise
        return None


def maneuvers() -> Sequence[ManeuverInfo]:
    launch = _launch()
    return (
        ManeuverInfo("launch", launch is not None, "" if launch else "planner not in this build"),
        ManeuverInfo("banked turn", False, "no live progress or .b2r export yet"),
    )


def plan(options: PlanOptions, progress: ProgressFn) -> PlanSummary:
    raise B2Error(f"the {options.maneuver} planner is not available in this build")


def save(plan: PlanSummary, path: Path) -> Path:
    raise B2Error("nothing to save: the planner is not available in this build")
