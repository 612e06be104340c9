"""Pilot test of the Plan screen with the real planner: an infeasible request is refused with
its reason, and so is a grid too coarse for the accuracy bounds; a launch on the planner's own
grid runs in a worker with live IPOPT progress while the UI keeps answering, is plotted with
its accuracy shown, and is saved as a ``.b2r`` the flight computer would accept."""

from __future__ import annotations

import math
from pathlib import Path

from textual.pilot import Pilot
from textual.widgets import Button, Input, RadioSet

from groundstation.planning.maneuver import Plan
from groundstation.planning.pfl3d import STATE_NAMES
from groundstation.tui.app import B2App, make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.widgets.plot import BraillePlot
from protocols import b2r
from tests.tui.conftest import notifications, run_async, wait_until

KNOTS = 101  # the planner's own grid for a 1 m launch


async def type_into(pilot: Pilot[int], box: Input, text: str, submit: bool = False) -> None:
    box.focus()
    await wait_until(pilot, lambda: box.has_focus, f"focus on #{box.id}")
    await pilot.press("end", *["backspace"] * len(box.value), *text)
    if submit:
        await pilot.press("enter")


@run_async
async def test_plan_refusal_progress_plot_and_save(tmp_path: Path) -> None:
    app: B2App = make_app(TuiConfig(plan_dir=tmp_path, log_dir=tmp_path / "logs"))
    async with app.run_test(size=(100, 30)) as pilot:
        pane = app.plan_pane
        await wait_until(pilot, lambda: app.focused is not None, "the initial focus")
        knots = pane.query_one("#knots", Input)
        altitude = pane.query_one("#altitude", Input)
        assert knots.value == ""  # the planner chooses the grid

        # above the launch's reach: the planner says which constraint, with the figure (the
        # reach is found once per parameter set: on a cold cache this takes a while)
        await type_into(pilot, altitude, "5", submit=True)
        await wait_until(
            pilot, lambda: any("Planner failed" in n for n in notifications(pilot)), "refusal",
            180,
        )  # fmt: skip
        assert any("above the launch's reach" in n for n in notifications(pilot))
        assert "planner failed" in str(pane.query_one("#plan-progress").render())
        assert pane.summary is None and pane.query_one("#save", Button).disabled

        # a grid too coarse for the accuracy bounds: refused with the figures
        await type_into(pilot, altitude, "1.0")
        await type_into(pilot, knots, "31", submit=True)
        await wait_until(
            pilot, lambda: any("intervals per flap cycle" in n for n in notifications(pilot)),
            "the accuracy refusal", 120,
        )  # fmt: skip
        assert pane.summary is None

        # the planner's grid: progress arrives while the event loop keeps running
        await type_into(pilot, knots, "", submit=True)
        shown = pane.query_one("#plan-progress")
        await wait_until(pilot, lambda: "iter" in str(shown.render()), "IPOPT progress", 60)
        ticks = app.refresh_count
        await pilot.press("f1")
        await wait_until(pilot, lambda: isinstance(app.screen, HelpScreen), "help while solving")
        await pilot.press("escape")
        await wait_until(pilot, lambda: app.refresh_count > ticks + 3, "timer ticks")
        await wait_until(pilot, lambda: pane.summary is not None, "the plan", 120)

        summary = pane.summary
        assert summary is not None and summary.success
        assert len(summary.t) == KNOTS
        assert any("re-simulation drift (position)" in line for line in summary.accuracy)
        assert "intervals per flap cycle" in str(pane.query_one("#plan-progress").render())
        assert pane.last_progress is not None and pane.last_progress.iteration >= 1
        assert pane.live_updates >= 1  # shown by the event loop while the worker was solving
        pitch_plot = pane.query_one("#plot-pitch", BraillePlot)
        assert len(pitch_plot.series[0].y) == KNOTS
        assert math.isclose(pitch_plot.series[0].y[0], math.degrees(summary.pitch[0]))
        assert not pane.query_one("#save", Button).disabled

        await pilot.press("f2")
        await wait_until(pilot, lambda: app.focused is not None, "focus in the plan pane")
        await pilot.press("ctrl+s")
        target = tmp_path / "launch.b2r"
        await wait_until(pilot, target.exists, "the saved .b2r")
        table = b2r.decode(target.read_bytes())
        b2r.validate_for_flight(table)  # what the flight computer checks before activating
        duration = summary.t[-1] - summary.t[0]
        assert table.n_samples == math.floor(duration * 100 + 1e-9) + 1
        assert math.isclose(table.column("pitch")[0], summary.pitch[0], abs_tol=1e-4)
        # the last sample (at most 10 ms before t_f) against the plan's own spline there
        plan = summary.handle
        assert isinstance(plan, Plan)
        t_last = plan.result.t0 + table.column("time")[-1]
        alt = float(plan.result.state(t_last)[plan.result.state_names.index("p_z")])
        assert math.isclose(table.column("alt")[-1], alt, abs_tol=1e-4)
        # the Upload screen is ready to send it
        assert app.upload_pane.query_one("#b2r-path", Input).value == str(target)
        # saving again asks before replacing the file; No keeps it
        before = target.read_bytes()
        await pilot.press("f2")
        await wait_until(pilot, lambda: app.focused is not None, "focus in the plan pane")
        await pilot.press("ctrl+s")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        assert "Replace it with this launch?" in str(
            app.screen.query_one("#confirm-question").render()
        )
        await pilot.press("n")
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), "no")
        assert target.read_bytes() == before


TURN_KNOTS = 41
TURN_YAW = 30.0  # a short turn: 41 knots meet the turn's grid bound (7 intervals per cycle)
TURN_CHANNELS = ("roll", "yaw", "fold_r", "fold_l", "tail_rot")


@run_async
async def test_turn_refusal_progress_plot_and_save(tmp_path: Path) -> None:
    app: B2App = make_app(TuiConfig(plan_dir=tmp_path, log_dir=tmp_path / "logs"))
    async with app.run_test(size=(100, 30)) as pilot:
        pane = app.plan_pane
        await wait_until(pilot, lambda: app.focused is not None, "the initial focus")
        radios = pane.query_one("#maneuver", RadioSet)
        radios.focus()
        await wait_until(pilot, lambda: radios.has_focus, "focus on the maneuvers")
        await pilot.press("down", "enter")
        await wait_until(pilot, lambda: pane.maneuver() == "banked turn", "the turn chosen")
        assert pane.query_one("#turn-options").display
        assert not pane.query_one("#launch-options").display
        assert pane.query_one("#save-path", Input).value == str(tmp_path / "turn.b2r")

        # a bank beyond turn.roll_max_deg: refused by the planner, naming the limit
        await type_into(pilot, pane.query_one("#turn-knots", Input), str(TURN_KNOTS))
        await type_into(pilot, pane.query_one("#yaw", Input), f"{TURN_YAW:g}")
        roll0 = pane.query_one("#roll0", Input)
        await type_into(pilot, roll0, "80", submit=True)
        await wait_until(
            pilot, lambda: any("Planner failed" in n for n in notifications(pilot)), "refusal", 60
        )
        assert any("roll_max_deg" in n for n in notifications(pilot)), notifications(pilot)
        assert pane.summary is None and pane.query_one("#save", Button).disabled

        # a feasible turn: IPOPT progress shown while solving, then plotted
        await type_into(pilot, roll0, "20", submit=True)
        await wait_until(pilot, lambda: pane.last_progress is not None, "IPOPT progress", 60)
        await wait_until(pilot, lambda: pane.summary is not None, "the turn", 120)
        summary = pane.summary
        assert summary is not None and summary.success and summary.maneuver == "banked turn"
        assert pane.live_updates >= 1
        assert len(summary.t) == TURN_KNOTS == len(summary.roll) == len(summary.yaw)
        assert math.isclose(math.degrees(summary.roll[0]), 20.0, abs_tol=1e-6)
        assert abs(math.degrees(summary.yaw[-1]) - TURN_YAW) <= 1.0 + 1e-6  # yaw tolerance
        attitude = pane.query_one("#plot-pitch", BraillePlot)
        assert attitude.title == "attitude"
        assert [s.name for s in attitude.series] == ["pitch", "roll", "yaw"]
        assert math.isclose(attitude.series[2].y[-1], math.degrees(summary.yaw[-1]))
        tail = pane.query_one("#plot-tail", BraillePlot)
        assert [s.name for s in tail.series] == ["tail", "rot"]

        # "Save as" edited to a launch file that exists: saving the turn there asks first
        launch_file = tmp_path / "launch.b2r"
        launch_file.write_bytes(b"a launch the user keeps")
        save_as = pane.query_one("#save-path", Input)
        save_as.value = str(launch_file)
        await pilot.press("ctrl+s")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        question = str(app.screen.query_one("#confirm-question").render())
        assert str(launch_file) in question and "banked turn" in question
        await pilot.press("n")
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), "no")
        assert launch_file.read_bytes() == b"a launch the user keeps"
        save_as.value = str(tmp_path / "turn.b2r")
        await pilot.press("ctrl+s")
        target = tmp_path / "turn.b2r"
        await wait_until(pilot, lambda: any("saved" in n for n in notifications(pilot)), "save")
        table = b2r.decode(target.read_bytes())
        b2r.validate_for_flight(table)
        names = [c.name for c in table.channels]
        assert all(name in names for name in TURN_CHANNELS), names
        duration = summary.t[-1] - summary.t[0]
        assert table.n_samples == math.floor(duration * 100 + 1e-9) + 1
        assert math.isclose(table.column("roll")[0], summary.roll[0], abs_tol=1e-4)
        # the last sample (at most 10 ms before t_f) against the plan's own interpolant there
        plan = summary.handle
        assert isinstance(plan, Plan) and plan.maneuver == "turn"
        t_last = plan.result.t0 + table.column("time")[-1]
        state = plan.result.state(t_last)
        for channel, name in (("yaw", "q_z"), ("roll", "q_x"), ("fold_r", "q_FO_r")):
            expected = float(state[STATE_NAMES.index(name)])
            assert math.isclose(table.column(channel)[-1], expected, abs_tol=1e-4), channel
        assert math.isclose(table.column("pitch")[0], summary.pitch[0], abs_tol=1e-4)
        assert target.with_suffix(".csv").exists()  # the planner's exporter writes both
        assert app.upload_pane.query_one("#b2r-path", Input).value == str(target)
