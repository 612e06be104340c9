"""The banked turn at 141 knots: converges, meets its constraints, survives re-simulation; a
turn the model cannot make is refused with the violated constraints named."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from groundstation.cli import main
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import STATE_NAMES
from groundstation.planning.turn import TurnPlan, TurnSpec, plan_turn
from groundstation.planning.turn_export import resimulate, sample_columns, write_reference
from protocols import b2r

P = B2Params()
DEG = math.pi / 180
#: Open-loop re-simulation gap bound. The plan is open-loop unstable in pitch (the flight
#: computer closes the loop); over 2 s the DOP853 replay of the planned controls drifts by
#: centimetres and a few degrees: the bound states that, it is not a tolerance of the solver.
RESIM_ANGLE_BOUND = 10 * DEG
RESIM_POSITION_BOUND_M = 0.5


@pytest.fixture(scope="module")
def plan() -> TurnPlan:
    return plan_turn(P, TurnSpec(cost=False))


def _col(plan: TurnPlan, name: str) -> np.ndarray:
    return np.asarray(plan.result.x[:, STATE_NAMES.index(name)])


def test_turn_converges_and_meets_its_constraints(plan: TurnPlan) -> None:
    r = plan.result
    assert r.success, r.explain()
    assert r.knots == 141
    assert not r.violations
    assert abs(_col(plan, "q_z")[-1] - 90 * DEG) <= P.turn.yaw_tolerance_deg * DEG + 1e-6
    assert _col(plan, "q_x")[0] == pytest.approx(20 * DEG, abs=1e-8)
    # launched at 9 m/s along the body axis, from the origin, wings open
    v0 = np.array([_col(plan, n)[0] for n in ("dp_x", "dp_y", "dp_z")])
    th = _col(plan, "q_y")[0]
    assert np.allclose(v0, 9.0 * np.array([math.cos(th), 0.0, math.sin(th)]), atol=1e-6)
    assert _col(plan, "q_FO_r")[0] == pytest.approx(P.wing.span_m)
    # a right bank turns right: yaw up, p_y (left) down
    assert _col(plan, "p_y")[-1] < -0.5
    assert P.turn.tf_min_s <= plan.duration_s <= P.turn.tf_max_s
    assert r.max_defect < 1e-6


def test_resimulation_gap_is_bounded(plan: TurnPlan) -> None:
    check = resimulate(plan)
    for name in ("q_x", "q_y", "q_z"):
        assert check.deviation(name).max_abs < RESIM_ANGLE_BOUND, name
    for name in ("p_x", "p_y", "p_z"):
        assert check.deviation(name).max_abs < RESIM_POSITION_BOUND_M, name
    # the actuated joints are integrated from their planned accelerations: no drift
    assert check.deviation("q_FO_r").max_abs < 1e-6


def test_reference_table_round_trips(plan: TurnPlan, tmp_path) -> None:
    ref, csv_path, _table = write_reference(plan, tmp_path / "turn.b2r")
    decoded = b2r.decode(ref.read_bytes())
    names = [c.name for c in decoded.channels]
    for ch in ("time", "pitch", "alt", "tail", "throttle", "roll", "yaw", "fold_r", "fold_l",
               "tail_rot"):  # fmt: skip
        assert ch in names
    b2r.validate_for_flight(decoded)
    assert decoded.sample_period_us == 10_000
    cols = sample_columns(plan)
    assert decoded.n_samples == cols["time"].size == int(plan.duration_s / 0.01 + 1e-9) + 1
    yaw = np.asarray(decoded.column("yaw"))
    assert np.abs(yaw - cols["yaw"]).max() <= 0.5 / 65536 + 1e-12
    assert csv_path.read_text().splitlines()[0].split(",") == list(cols)


def test_cli_refuses_an_impossible_turn_naming_constraints(tmp_path, capsys) -> None:
    out = tmp_path / "bad.b2r"
    code = main(["plan", "turn", "--yaw", "180", "--tmax", "0.5", "--knots", "21",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    # the maneuver's own constraints come first, the equations of motion after them
    assert "violated constraints of the maneuver:\nfinal yaw: violated by" in err
    assert err.index("final yaw") < err.index("and the equations of motion")
    assert "IPOPT stopped after" in err
    assert not out.exists()


def test_cli_json_summary(tmp_path, capsys, plan: TurnPlan) -> None:
    del plan  # the module fixture warmed nothing the CLI uses; kept for ordering only
    out = tmp_path / "turn.b2r"
    code = main(["plan", "turn", "--no-cost", "--out", str(out), "--json",
                 "--plot", str(tmp_path / "turn.png")])  # fmt: skip
    assert code == 0
    info = json.loads(capsys.readouterr().out)
    assert abs(info["final_yaw_deg"] - 90) <= 1.0 + 1e-6
    assert "resimulation" in info and info["resimulation"]["max_deviation"] < 1.0
    assert out.exists() and out.with_suffix(".csv").exists()
    assert (tmp_path / "turn.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_text_summary_names_the_solves_and_their_time(tmp_path, capsys) -> None:
    out = tmp_path / "t.b2r"
    # --no-jit: the SX virtual machine (no compile of a new knot count in the test)
    assert main(["plan", "turn", "--no-cost", "--no-jit", "--knots", "41", "--out", str(out)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "iterations (feasibility only);" in first and "s to build and solve" in first
    assert out.exists() and out.with_suffix(".csv").exists()
