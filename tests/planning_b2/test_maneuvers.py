"""Every registered maneuver plans to the one Plan shape and round-trips through ``.b2r``
with its identity; the registry is what the CLI, the TUI and the HIL plan source use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.cli.main import build_parser
from groundstation.errors import ParameterError
from groundstation.hil.reference import from_bytes
from groundstation.planning.exports import write_reference
from groundstation.planning.maneuver import Plan
from groundstation.planning.params import B2Params
from groundstation.planning.registry import MANEUVERS, maneuver
from protocols import b2r


@pytest.fixture(scope="module", params=sorted(MANEUVERS))
def plan(request: pytest.FixtureRequest) -> Plan:
    m = MANEUVERS[request.param]
    return m.plan(m.options(), B2Params())


def test_every_maneuver_round_trips_through_b2r_with_its_identity(
    plan: Plan, tmp_path: Path
) -> None:
    written = write_reference(plan, tmp_path / f"{plan.maneuver}.b2r")
    data = written.path.read_bytes()
    table = b2r.decode(data)
    # the identity is the content's: the trailer's CRC, what the flight computer reports
    assert table.identity == written.identity == b2r.identity(data)
    assert b2r.encode(table) == data  # decode . encode is the identity on the bytes
    # the channels are the plan's, each sample its spline's value quantized to Q16.16
    assert [c.name for c in table.channels] == ["time", *(name for name, _ in plan.channels)]
    cols = plan.reference_columns()
    for name in cols:
        assert np.abs(np.array(table.column(name)) - cols[name]).max() <= 2**-17 + 1e-12, name
    # what the HIL side and the flight computer check before flying it
    b2r.validate_for_flight(table)
    ref = from_bytes(data, str(written.path))
    assert ref.identity == written.identity
    assert ref.duration_s == pytest.approx(plan.duration_s, abs=0.011)
    # a plan is the same plan whichever way it is written: the same identity again
    assert plan.reference().identity == written.identity


def test_every_maneuver_has_its_command_and_its_checks(plan: Plan) -> None:
    assert plan.accuracy.ok and plan.accuracy.checks
    assert plan.summary()["accuracy"]["ok"]
    parser = build_parser()
    args = parser.parse_args(["plan", plan.maneuver, "--out", "x.b2r"])
    assert args.maneuver_obj is maneuver(plan.maneuver)


def test_unknown_maneuvers_are_named() -> None:
    with pytest.raises(ParameterError, match="unknown maneuver 'loop'; known: launch, turn"):
        maneuver("loop")
    assert maneuver("banked turn") is MANEUVERS["turn"]
