"""The banked turn at 141 knots: converges, meets its constraints (the altitude band and the
flight computer's limits among them), states its own accuracy, finds its duration; a turn
the model cannot make is refused with the violated constraints named."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from groundstation.cli import main
from groundstation.errors import PlanInfeasible
from groundstation.planning.limits import pitch_limit_deg, roll_limit_deg
from groundstation.planning.maneuver import Plan
from groundstation.planning.params import B2Params
from groundstation.planning.pfl3d import STATE_NAMES
from groundstation.planning.turn import effort, plan_turn
from groundstation.planning.turn_problem import TurnOptions
from protocols import b2r

P = B2Params()
DEG = math.pi / 180


@pytest.fixture(scope="module")
def plan() -> Plan:
    return plan_turn(TurnOptions(), P)


def _col(plan: Plan, name: str) -> np.ndarray:
    return np.asarray(plan.result.x[:, STATE_NAMES.index(name)])


def _dense(plan: Plan, name: str) -> np.ndarray:
    r = plan.result
    return np.asarray(r.state(np.linspace(r.t0, r.tf, 4001))[:, STATE_NAMES.index(name)])


def test_turn_converges_and_meets_its_constraints(plan: Plan) -> None:
    feas, r = plan.solves
    assert feas.success and r.status == "Solve_Succeeded", r.explain()
    assert r.knots == 141
    assert all(v.max_violation < 1e-4 for v in r.violations), r.explain()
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
    # a level-ish turn: inside the altitude band about the release point
    z = _dense(plan, "p_z")
    assert z.min() >= P.turn.altitude_min_m - 1e-3 and z.max() <= P.turn.altitude_max_m + 1e-3


def test_the_flight_computers_limits_constrain_the_plan(plan: Plan) -> None:
    """The unconstrained turn launched at 61 deg and pitched to 75 (PITCH_ABORT is 60): the
    plan now stays within the abort less the wingbeat ripple and tracking margins, and the
    limit is what shapes it (it is reached)."""
    # held at the knots and midpoints (where the bound is imposed) to IPOPT's tolerance
    knots = np.abs(plan.result.x[:, STATE_NAMES.index("q_y")]) / DEG
    assert knots.max() <= pitch_limit_deg(P) + 1e-4
    # and between them, on the plan's cubic spline, within its O(h^4) interpolation error
    pitch = np.abs(_dense(plan, "q_y")) / DEG
    roll = np.abs(_dense(plan, "q_x")) / DEG
    assert pitch.max() <= pitch_limit_deg(P) + 0.1
    assert pitch.max() >= pitch_limit_deg(P) - 1.0  # active: the limit constrains the turn
    assert roll.max() <= roll_limit_deg(P) + 0.05
    names = {g.name for g in plan.problem.groups}
    assert any(n.startswith("flight computer pitch abort (60 deg less 12 deg") for n in names)


def test_a_turn_needing_more_pitch_than_the_abort_allows_is_refused_naming_it() -> None:
    tight = P.with_values(flight_computer={"pitch_abort_deg": 16.0})  # 1 deg left to plan
    with pytest.raises(PlanInfeasible, match="flight computer pitch abort"):
        plan_turn(TurnOptions(knots=41), tight)


def test_the_turn_states_its_own_accuracy(plan: Plan) -> None:
    """The transcription's local accuracy is checked at planning time; the closed-loop bounds
    wait for their verifier; the open-loop gap is reported, not bounded."""
    checks = {c.name: c for c in plan.accuracy.checks}
    assert set(checks) == {"intervals per flap cycle", "segment error"}
    assert checks["intervals per flap cycle"].value >= P.turn_accuracy.intervals_per_cycle_min
    assert checks["segment error"].value <= P.turn_accuracy.segment_error_max
    assert plan.accuracy.closed_loop.startswith("pending")
    assert "final yaw within 15 deg" in plan.accuracy.closed_loop
    assert np.isfinite(plan.details["open_loop_gap_m"])


def test_the_cost_is_lower_than_at_the_feasible_point(plan: Plan) -> None:
    """The effort + time cost, integrated here by the trapezoid rule (independent of the
    transcription's Simpson quadrature), is lower at the plan than where it started."""
    fn = effort(P)
    w_t = plan.details["time_weight"]

    def cost(r):  # type: ignore[no-untyped-def]
        vals = np.array([float(fn(row)) for row in r.u])
        return 100 * float(np.trapezoid(vals, r.t)) + w_t * r.tf

    feas, final = plan.solves
    assert cost(final) < cost(feas)
    assert final.tf < feas.tf  # the time cost shortened the turn the feasibility solve found


def test_the_duration_is_a_result_of_the_problem(plan: Plan) -> None:
    """It changes with the yaw and the time weight, not with the guess's duration."""
    h = plan.duration_s / (plan.knots - 1)  # one knot interval
    shorter = plan_turn(TurnOptions(yaw_deg=60.0), P)
    assert shorter.duration_s < plan.duration_s - 5 * h
    slower = plan_turn(TurnOptions(time_weight=0.001), P)
    assert slower.duration_s > plan.duration_s + 5 * h
    guessed = plan_turn(TurnOptions(tf_guess_s=1.2), P)
    assert guessed.duration_s == pytest.approx(plan.duration_s, abs=h)


def test_reference_table_round_trips(plan: Plan, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from groundstation.planning.exports import write_reference  # noqa: PLC0415

    written = write_reference(plan, tmp_path / "turn.b2r")
    decoded = b2r.decode(written.path.read_bytes())
    names = [c.name for c in decoded.channels]
    for ch in ("time", "pitch", "alt", "tail", "throttle", "roll", "yaw", "fold_r", "fold_l",
               "tail_rot"):  # fmt: skip
        assert ch in names
    b2r.validate_for_flight(decoded)
    cols = plan.reference_columns()
    assert decoded.n_samples == cols["time"].size == int(plan.duration_s / 0.01 + 1e-9) + 1
    yaw = np.asarray(decoded.column("yaw"))
    assert np.abs(yaw - cols["yaw"]).max() <= 0.5 / 65536 + 1e-12
    header = written.csv.read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "pitch_rad", "pitch_rate_rad_s"]


def test_cli_refuses_an_impossible_turn_naming_constraints(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "bad.b2r"
    code = main(["plan", "turn", "--yaw", "180", "--tmax", "0.5", "--knots", "21",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    # the maneuver's own constraints come first, the equations of motion after them
    assert "violated constraints of the maneuver: " in err and "final yaw: violated by" in err
    assert err.splitlines()[-1].startswith("b2gs plan: error: ")  # the refusal: one line
    assert err.index("final yaw") < err.index("and the equations of motion")
    assert "IPOPT stopped after" in err
    assert not out.exists()


def test_cli_json_summary(tmp_path, capsys, plan: Plan) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "turn.b2r"
    code = main(["plan", "turn", "--out", str(out), "--json", "--plot", str(tmp_path / "t.png")])
    assert code == 0
    captured = capsys.readouterr()
    info = json.loads(captured.out)
    assert info["maneuver"] == "turn" and info["success"]
    assert abs(info["final_yaw_deg"] - 90) <= 1.0 + 1e-6
    assert info["duration_s"] == pytest.approx(plan.duration_s, abs=1e-6)  # deterministic
    assert info["accuracy"]["closed_loop"].startswith("pending")
    assert "feasibility solve" in captured.err and "minimum effort" in captured.err
    assert out.exists() and out.with_suffix(".csv").exists()
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
