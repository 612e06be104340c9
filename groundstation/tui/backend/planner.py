"""The planning side of the backend: the registered maneuvers, the solve with live progress,
``.b2r`` export.

Every maneuver of :data:`groundstation.planning.registry.MANEUVERS` is offered under its
label; the TUI's :class:`~groundstation.tui.model.PlanOptions` set the maneuver's options of
the same names (``altitude``, ``speed``, ``knots``, ``yaw``, ``roll0``: the options' flags),
so a new maneuver needs nothing here. The plan is saved by the planner's one exporter
(:func:`groundstation.planning.exports.write_reference`, ``.b2r`` and CSV), as ``b2gs plan``
writes it; an existing file is replaced only when the user
confirmed it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path

from groundstation.errors import B2Error
from groundstation.planning.exports import write_reference
from groundstation.planning.maneuver import Plan
from groundstation.planning.params import load_params
from groundstation.planning.registry import MANEUVERS, maneuver
from groundstation.trajopt.result import ProgressEvent, Step
from groundstation.tui.interface import ProgressFn
from groundstation.tui.model import ManeuverInfo, PlanOptions, PlanProgress, PlanSummary

#: the states the Plan screen draws, when the plan has them
PLOTTED = {"pitch": "q_y", "alt": "p_z", "tail": "q_DV", "roll": "q_x", "yaw": "q_z",
           "tail_rot": "q_RO"}  # fmt: skip


def maneuvers() -> Sequence[ManeuverInfo]:
    return tuple(ManeuverInfo(m.label, True) for m in MANEUVERS.values())


def plan(options: PlanOptions, progress: ProgressFn) -> PlanSummary:
    m = maneuver(options.maneuver)
    values = {f.name: getattr(options, f.name) for f in fields(options)}
    last = [0]

    def relay(p: ProgressEvent) -> None:
        if isinstance(p, Step):  # a long step: shown as a note, at the last iteration seen
            progress(PlanProgress(last[0], math.nan, math.nan, math.nan, note=p.text))
        else:
            last[0] = p.iteration
            progress(PlanProgress(p.iteration, p.cost, p.inf_pr, p.inf_du))

    # PlanInfeasible (violated constraints named), PlanInaccurate (the figures) and
    # ParameterError reach the UI as they are
    result = m.plan(m.make_options(values), load_params(None), progress=relay)
    return _summary(m.label, result)


def _summary(label: str, p: Plan) -> PlanSummary:
    r = p.result
    names = set(r.state_names)

    def column(key: str) -> tuple[float, ...]:
        state = PLOTTED[key]
        return tuple(float(v) for v in p.column(state)) if state in names else ()

    gap = max(p.verification.deviation(n).max_abs for n in ("p_x", "p_z"))
    return PlanSummary(
        success=bool(r.success and p.accuracy.ok),
        message=(
            f"{label}: launch at {p.launch_pitch_deg:.1f} deg, t_f {p.duration_s:.2f} s, "
            f"{p.knots} knots"
        ),
        cost=float(r.cost),
        iterations=int(p.iterations),
        t=tuple(float(v) for v in r.t),
        pitch=column("pitch"),
        alt=column("alt"),
        tail=column("tail"),
        sim_gap=float(gap),
        handle=p,
        maneuver=label,
        roll=column("roll"),
        yaw=column("yaw"),
        tail_rot=column("tail_rot"),
        accuracy=tuple(str(p.accuracy).splitlines()),
        warnings=tuple(f"accuracy: {c}" for c in p.accuracy.failures),
    )


def save(summary: PlanSummary, path: Path, *, force: bool = False) -> Path:
    """Write the plan's ``.b2r`` (and its CSV) to ``path`` atomically; returns the path. An
    existing file is replaced only with ``force`` (OutputError otherwise)."""
    if not isinstance(summary.handle, Plan):
        raise B2Error("nothing to save: plan a maneuver first")
    if path.suffix != ".b2r":
        path = path.with_suffix(".b2r")
    return write_reference(summary.handle, path, force=force).path
