"""Pilot tests against real ``b2fc`` processes: every screen shows only what the flight
computer connected now confirmed; the message log keeps what the notice line let fade; a
refusal is one notice; parameter files are the ones MAVProxy writes and reads."""

from __future__ import annotations

import time
from pathlib import Path

from pymavlink.mavparm import MAVParmDict
from textual.widgets import Input, RichLog

from groundstation.tui import paramfile
from groundstation.tui.app import B2App
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.param_dialogs import PathScreen
from groundstation.tui.widgets.connection_bar import render_status
from protocols import b2r
from tests.tui.conftest import (
    FlightComputerProcess,
    notifications,
    run_async,
    wait_until,
)
from tests.tui.test_link_flows import SIZE, app_for, connect_with_dialog, connected, edit_param


def text_of(app: B2App, selector: str) -> str:
    return str(app.screen_stack[0].query_one(selector).render())


async def upload_typed(pilot: object, app: B2App, path: Path) -> None:
    await pilot.press("f3")  # type: ignore[attr-defined]
    box = app.upload_pane.query_one("#b2r-path", Input)
    box.value = str(path)
    await pilot.press("ctrl+u")  # type: ignore[attr-defined]
    await wait_until(pilot, lambda: app.upload_pane.outcome is not None, "the upload")  # type: ignore[arg-type]


@run_async
async def test_a_new_flight_computer_resets_every_screen(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    data = (plan_dir / "launch.b2r").read_bytes()
    identity = b2r.identity(data)
    app = app_for(b2fc, plan_dir, tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        # the parameters are read as the link comes up (nothing to ask for)
        await wait_until(pilot, lambda: "SRV_TRIM_L" in app.params_pane.rows, "params read")
        default_trim = app.params_pane.rows["SRV_TRIM_L"].value
        await pilot.press("f4")
        await edit_param(pilot, app, "SRV_TRIM_L", "25")
        await wait_until(
            pilot, lambda: app.params_pane.rows["SRV_TRIM_L"].value == 25, "the confirmed value"
        )
        assert "confirmed by the flight computer" in text_of(app, "#params-status")
        await upload_typed(pilot, app, plan_dir / "launch.b2r")
        await wait_until(pilot, lambda: app.backend.status().ref_id == identity, "active table")
        await wait_until(
            pilot, lambda: f"active (the flight computer reports {identity:08x})"
            in text_of(app, "#upload-result"), "the upload says active",
        )  # fmt: skip
        assert f"ref {identity:08x}" in render_status(app.bar.status).plain

        # this flight computer goes away; another one, fresh, answers on another port
        await pilot.press("ctrl+o")
        await wait_until(pilot, lambda: app.backend.status().link == "disconnected", "closed")
        await wait_until(pilot, lambda: not app.params_pane.rows, "the parameters dropped")
        assert app.upload_pane.outcome is None
        assert "active" not in text_of(app, "#upload-result")
        assert "confirmed" not in text_of(app, "#params-status")
        with FlightComputerProcess(tmp_path / "flash2") as second:
            await connect_with_dialog(pilot, app, second.telemetry)
            await connected(pilot, app)
            await wait_until(pilot, lambda: "SRV_TRIM_L" in app.params_pane.rows, "re-read")
            # what this flight computer holds, not what the other one confirmed
            assert app.params_pane.rows["SRV_TRIM_L"].value == default_trim != 25
            await wait_until(pilot, lambda: app.backend.status().fc_state == "IDLE", "IDLE")
            assert app.backend.status().ref_id == 0
            await pilot.press("f3")
            await wait_until(
                pilot, lambda: "no ref active" in text_of(app, "#upload-active"), "no table"
            )
            assert "active (" not in text_of(app, "#upload-result")
            assert "no ref" in render_status(app.bar.status).plain
            await pilot.press("f5")
            await wait_until(pilot, lambda: app.flight_pane.draw_count > 0, "a redraw")
            assert "FC IDLE" in text_of(app, "#fc-state")
            records = [r.text for r in app.message_log]
            assert any(t.startswith("disconnected") for t in records)
            assert sum(t.startswith("connected") for t in records) == 2


@run_async
async def test_the_log_keeps_a_refusal_after_its_notice_fades(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    app = app_for(b2fc, plan_dir, tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await pilot.press("f5")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Flight")
        before = len(app.notices)
        await pilot.press("a")
        await wait_until(
            pilot, lambda: any("Arm failed" in n for n in notifications(pilot)), "the refusal"
        )
        new = app.notices[before:]
        # one notice for the refusal: it quotes the flight computer's PreArm lines and says
        # what to do; the lines themselves are logged, not shown once each
        assert len([n for n in new if "PreArm" in n]) == 1, new
        (refusal,) = [n for n in new if "PreArm" in n]
        assert "refused COMPONENT_ARM_DISARM" in refusal and "upload one first (F3)" in refusal
        log = app.message_log
        prearm = [r for r in log if r.source == "FC" and r.text.startswith("PreArm")]
        assert len(prearm) >= 2  # every STATUSTEXT, with its severity
        assert all(r.severity == 3 for r in prearm)  # as sent: MAV_SEVERITY_ERROR
        assert app.notice_line.notice is not None and "PreArm" in app.notice_line.notice.text
        await wait_until(
            pilot, lambda: app.board.active(time.monotonic()) is None, "the notice fades", 20
        )
        await wait_until(pilot, lambda: app.notice_line.notice is None, "the line empty")
        # the log pane (ctrl+l) still has it ...
        await pilot.press("ctrl+l")
        pane_has = "refused COMPONENT_ARM_DISARM"
        await wait_until(pilot, lambda: pane_has in text_of(app, "#log-pane"), "the pane")
        # ... and so does the Messages screen, with time and severity
        await pilot.press("f7")
        view = app.messages_pane.query_one(RichLog)
        await wait_until(pilot, lambda: len(view.lines) >= 3, "the messages")
        lines = [line.text for line in view.lines]
        assert any("ERROR FC: PreArm" in line for line in lines), lines
        assert any("ERROR" in line and "Arm failed" in line for line in lines), lines
        assert "heartbeat" in text_of(app, "#link-health")
        await pilot.press("ctrl+s")
        await wait_until(pilot, lambda: app.messages_pane.saved is not None, "the saved log")
        saved = app.messages_pane.saved
        assert saved is not None and "refused COMPONENT_ARM_DISARM" in saved.read_text()


@run_async
async def test_parameter_files_mavproxy_reads_and_writes(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    app = app_for(b2fc, plan_dir, tmp_path)
    parm = tmp_path / "fc.parm"
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await wait_until(pilot, lambda: "SRV_TRIM_L" in app.params_pane.rows, "params read")
        await pilot.press("f4")
        await wait_until(pilot, lambda: app.focused is not None, "focus")

        async def save_to(path: Path) -> None:
            await pilot.press("s")
            await wait_until(pilot, lambda: isinstance(app.screen, PathScreen), "the name")
            app.screen.query_one(Input).value = str(path)
            await pilot.press("enter")

        await save_to(parm)
        await wait_until(pilot, parm.exists, "the saved file")
        # MAVProxy's own reader (pymavlink's mavparm) reads what the flight computer holds
        theirs = MAVParmDict()
        theirs.load(str(parm))
        rows = app.params_pane.rows
        assert set(theirs) == set(rows)
        assert all(abs(theirs[n] - rows[n].value) <= 1e-6 * max(1.0, abs(rows[n].value))
                   for n in rows)  # fmt: skip
        # an existing file: asked first; No keeps it as it was
        before = parm.read_bytes()
        await save_to(parm)
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        assert "exists" in str(app.screen.query_one("#confirm-question").render())
        await pilot.press("n")
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), "no")
        assert parm.read_bytes() == before

        # a file MAVProxy wrote (its save format: %-16.16s %f), one value changed: compare
        # lists the difference, load sets it and the table shows the echoed value
        edited = MAVParmDict()
        for name, row in rows.items():
            edited[name] = float(row.value)
        edited["SRV_TRIM_L"] = 30.0
        theirs_file = tmp_path / "mavproxy.parm"
        edited.save(str(theirs_file))
        ours = {n: r.value for n, r in rows.items()}
        expected = [("SRV_TRIM_L", rows["SRV_TRIM_L"].value, 30.0)]
        assert paramfile.diff(ours, paramfile.read(theirs_file)) == expected
        await pilot.press("o")
        await wait_until(pilot, lambda: isinstance(app.screen, PathScreen), "the file name")
        app.screen.query_one(Input).value = str(theirs_file)
        await pilot.press("enter")
        await wait_until(pilot, lambda: app.params_pane.diff_rows != [], "the differences")
        await wait_until(pilot, lambda: type(app.screen).__name__ == "DiffScreen", "the diff")
        await pilot.press("enter")  # set them
        await wait_until(
            pilot, lambda: app.params_pane.rows["SRV_TRIM_L"].value == 30, "the loaded value"
        )
        assert "SRV_TRIM_L" in app.params_pane.changed_this_session()
