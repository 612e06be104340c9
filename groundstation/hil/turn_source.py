"""Where ``b2gs demo --turn`` and the HIL turn tests get a banked turn the flight computer can
fly: planned once with the planner's turn API, cached beside the default launch.

The planner's default turn launches at 61 deg and climbs to 3.6 m, so the flight computer's
60 deg pitch abort ends it at once. Until the planner states the flight computer's limits
itself (issue 19, the planner's part), this plans the paper's turn (90 deg of yaw from a
20 deg bank, 141 knots, feasibility then minimum effort) with two extra constraints that make
it flyable: the pitch bound lowered to :data:`PITCH_MAX_DEG` (the 60 deg abort less the
wingbeat's +-12 deg ripple and a tracking margin) and the altitude kept within
:data:`ALTITUDE_BAND_M` of the release point (a level-ish turn, as a flight arena allows).
About 15 s with a warm derivative cache. The result is cached as
``<b2gs cache>/plans/flyable-turn-<key>.b2r``, the key hashing the parameters, these
constraints and the planner's source. Beside the flight computer's channels the table
carries the planned CoM path (``px``, ``py``: ignored on board) for Fig. 5.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from groundstation.fileio import write_atomic
from groundstation.hil.reference import Reference, from_bytes
from protocols import b2r
from protocols.dialect import cache_dir

PITCH_MAX_DEG = 40.0
ALTITUDE_BAND_M = (-1.0, 1.5)
_FORMAT = 2  # bump when the table's content changes (2: with px, py)
_SOURCES = ("turn.py", "turn_export.py", "model3d.py", "pfl3d.py", "kinematics3d.py",
            "implicit.py", "params.py", "b2_params.toml")  # fmt: skip


def _key() -> str:
    from groundstation import planning  # noqa: PLC0415
    from groundstation.planning.params import default_toml  # noqa: PLC0415

    h = hashlib.sha256(default_toml().encode())
    h.update(repr((PITCH_MAX_DEG, ALTITUDE_BAND_M, _FORMAT)).encode())
    root = Path(str(planning.__file__)).parent
    for name in _SOURCES:
        h.update((root / name).read_bytes())
    return h.hexdigest()[:12]


def cached_path() -> Path:
    return cache_dir() / "plans" / f"flyable-turn-{_key()}.b2r"


def plan_flyable_turn() -> bytes:
    """Plan the turn (see the module docstring) and return its ``.b2r`` bytes."""
    from groundstation.errors import PlanInfeasible  # noqa: PLC0415
    from groundstation.planning import turn  # noqa: PLC0415
    from groundstation.planning.model3d import build_model3d  # noqa: PLC0415
    from groundstation.planning.params import B2Params  # noqa: PLC0415
    from groundstation.planning.pfl3d import STATE_NAMES, turn_dynamics  # noqa: PLC0415
    from groundstation.planning.turn_export import reference_table, sample_columns  # noqa: PLC0415

    low, high = ALTITUDE_BAND_M
    params = B2Params().with_values(bounds={"pitch_max_deg": PITCH_MAX_DEG, "pz_min_m": low})
    spec = turn.TurnSpec()
    ocp = turn.turn_problem(params, spec, turn_dynamics(build_model3d(params)))
    lo, hi = ocp.state_bounds(3)  # row 1: the bounds of every knot but the first and last
    lo, hi = lo[1].copy(), hi[1].copy()
    hi[STATE_NAMES.index("p_z")] = high
    ocp.bound_states(lower=lo, upper=hi)
    yaw, roll0 = params.turn.yaw_final_deg, params.turn.roll0_deg
    guess = turn.arc_guess(params, yaw, roll0, ocp.tf_guess)
    feas = turn._solve(turn.solver(spec.knots, feasibility=True), ocp, guess)
    if not feas.success:
        raise PlanInfeasible(turn._infeasible("the flyable turn", feas))
    cost = turn.effort(params)
    ocp.running_cost(lambda x, u, t: cost(u), weight=spec.cost_weight)
    result = turn._solve(turn.solver(spec.knots), ocp, feas)
    if not result.success:
        raise PlanInfeasible(turn._infeasible("the flyable minimum-effort turn", result))
    plan = turn.TurnPlan(result, feas, ocp, params, yaw, roll0)
    cols = sample_columns(plan)
    # the CoM path too, for Fig. 5 (channels the flight computer carries and ignores)
    x = np.atleast_2d(result.state(result.t0 + cols["time"]))
    cols["px"] = x[:, STATE_NAMES.index("p_x")]
    cols["py"] = x[:, STATE_NAMES.index("p_y")]
    return b2r.encode(reference_table(cols))


def flyable_turn(*, log: Callable[[str], None] = print) -> Reference:
    """The cached flyable turn, planning it first when there is none."""
    path = cached_path()
    if path.exists():
        return from_bytes(path.read_bytes(), str(path))
    log("planning a banked turn the flight computer can fly (once; the plan is cached) ...")
    data = plan_flyable_turn()
    ref = from_bytes(data, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data)  # parallel runs see all or nothing
    return ref
