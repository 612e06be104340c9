"""The flight computer's limits, applied to a plan while it is planned.

A plan the flight computer would abort is useless, so its limits are constraints of every
maneuver, with margins for what the plan cannot know:

* **pitch**: ``|q_y| <= PITCH_ABORT - ripple - tracking`` at every knot and midpoint. The
  flown pitch runs about +-12 deg around the planned one (the wingbeat ripple out of phase
  with the plan's: the motor spins up at the trigger, docs/hil.md) and the PD loop adds its
  slow tracking error; with 60, 12 and 3 deg the plan may pitch to 45 deg.
* **bank** (the turn): ``|q_x| <= roll abort - bank margin``: the flown bank overshoots the
  plan's by up to 18 deg (the bank loop's answer to a 5 deg launch roll error; with an 8 deg
  margin 2 of 8 perturbed turns aborted on roll), so 60 - 20 = 40 deg.
* **servo travel**: each hindlimb servo turns +-60 deg about neutral (``protocols.hil``:
  500 us of pulse at 477 us/rad); the tail is their mean and the tail rotation half their
  difference, so ``|q_DV| + |q_RO| <= 60 deg``. The planner's bounds must keep inside it
  (:func:`check_servo_travel` refuses parameters that do not, naming them).

The values are planner parameters (``[flight_computer]``), the flight computer's defaults:
the planner never imports the firmware.
"""

from __future__ import annotations

import math

from groundstation.errors import ParameterError
from groundstation.planning.params import B2Params
from groundstation.trajopt.ocp import OptimalControlProblem
from protocols.hil import SERVO_MAX_US, SERVO_NEUTRAL_US, SERVO_US_PER_RAD

DEG = math.pi / 180.0


def servo_travel_deg() -> float:
    """How far a hindlimb servo turns either side of neutral (protocols.hil), degrees."""
    return math.degrees((SERVO_MAX_US - SERVO_NEUTRAL_US) / SERVO_US_PER_RAD)


def pitch_limit_deg(params: B2Params) -> float:
    fc = params.flight_computer
    return fc.pitch_abort_deg - fc.pitch_ripple_margin_deg - fc.tracking_margin_deg


def roll_limit_deg(params: B2Params) -> float:
    fc = params.flight_computer
    return fc.roll_abort_deg - fc.bank_margin_deg


def pitch_limit(ocp: OptimalControlProblem, params: B2Params, index: int) -> None:
    """``|x[index]| <= pitch_limit_deg`` at knots and midpoints, named after the abort."""
    fc = params.flight_computer
    lim = pitch_limit_deg(params) * DEG
    ocp.path(
        f"flight computer pitch abort ({fc.pitch_abort_deg:g} deg less "
        f"{fc.pitch_ripple_margin_deg:g} deg ripple and {fc.tracking_margin_deg:g} deg tracking)",
        lambda x, u, t: x[index], -lim, lim, midpoints=True,
    )  # fmt: skip


def roll_limit(ocp: OptimalControlProblem, params: B2Params, index: int) -> None:
    """``|x[index]| <= roll_limit_deg`` at knots and midpoints, named after the abort."""
    fc = params.flight_computer
    lim = roll_limit_deg(params) * DEG
    ocp.path(
        f"flight computer bank abort ({fc.roll_abort_deg:g} deg less "
        f"{fc.bank_margin_deg:g} deg tracking and launch error)",
        lambda x, u, t: x[index], -lim, lim, midpoints=True,
    )  # fmt: skip


def check_servo_travel(params: B2Params, *, rotation: bool = False) -> None:
    """Refuse bounds that would drive a hindlimb servo beyond its travel."""
    b, tr = params.bounds, params.tail_rotation
    tail = max(abs(b.tail_min_deg), abs(b.tail_max_deg))
    rot = max(abs(tr.min_deg), abs(tr.max_deg)) if rotation else 0.0
    travel = servo_travel_deg()
    if tail + rot > travel + 1e-9:
        what = "bounds.tail_*_deg" + (" plus tail_rotation.*_deg" if rotation else "")
        raise ParameterError(
            f"{what} ({tail:g}{f' + {rot:g}' if rotation else ''} deg) exceed the hindlimb servo "
            f"travel, +-{travel:.4g} deg (protocols.hil)"
        )
