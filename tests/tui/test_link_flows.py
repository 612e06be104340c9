"""Pilot tests of the link flows against a real ``b2fc`` on a pseudo-terminal: connect, the
parameters (set, refused, invalid), upload with CRC check and activation, a refused upload, a
refused arm, and a port that vanishes mid-session."""

from __future__ import annotations

from pathlib import Path

from textual.pilot import Pilot
from textual.widgets import DataTable, Input

from groundstation.tui.app import B2App, make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.screens.connect import ConnectScreen
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.screens.param_dialogs import EditParamScreen
from groundstation.tui.widgets.connection_bar import render_status
from protocols import b2r
from protocols.ftp import file_crc32
from tests.tui.conftest import FlightComputerProcess, notifications, run_async, wait_until

SIZE = (100, 30)


def app_for(fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path) -> B2App:
    return make_app(TuiConfig(port=fc.telemetry, plan_dir=plan_dir, log_dir=tmp_path / "logs"))


async def connected(pilot: Pilot[int], app: B2App) -> None:
    await wait_until(pilot, lambda: app.backend.status().connected, "the link to come up")


async def edit_param(
    pilot: Pilot[int], app: B2App, name: str, text: str, *, arrows: bool = False
) -> None:
    """Select ``name`` in the table (with the arrow keys when ``arrows``: each key press is a
    full screen update, so the other edits move the cursor directly), Enter opens the editor,
    type ``text`` and Enter."""
    table = app.params_pane.query_one(DataTable)
    await wait_until(pilot, lambda: app.focused is table, "the table to have the focus")
    index = sorted(app.params_pane.rows).index(name)
    if arrows:
        await pilot.press("ctrl+home", *["down"] * index)
    else:
        table.move_cursor(row=index)
    await pilot.press("enter")
    await wait_until(pilot, lambda: isinstance(app.screen, EditParamScreen), "the editor")
    box = app.screen.query_one(Input)
    await pilot.press("end", *["backspace"] * len(box.value), *text, "enter")


@run_async
async def test_connect_fetch_and_set_parameters(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    app = app_for(b2fc, plan_dir, tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await wait_until(pilot, lambda: "CONNECTED" in render_status(app.bar.status).plain, "bar")
        assert b2fc.telemetry in render_status(app.bar.status).plain

        # read as the link comes up, with the flight computer's own metadata (MAVLink FTP)
        await wait_until(pilot, lambda: "SRV_TRIM_L" in app.params_pane.rows, "parameters")
        await pilot.press("f4")
        await wait_until(pilot, lambda: app.focused is app.params_pane.query_one(DataTable), "f")
        rows = app.params_pane.rows
        assert rows["SRV_MAX"].value == 2000.0  # REAL32, engineering units
        kp = rows["PD_KP_PITCH"]
        assert kp.value == 1.0  # not 65536
        assert (kp.units, kp.minimum, kp.maximum, kp.default) == ("rad/rad", 0.0, 16.0, 1.0)
        assert kp.description == "Pitch P gain" and not kp.changed
        table = app.params_pane.query_one(DataTable)
        assert str(table.get_cell("PD_KP_PITCH", "unit")) == "rad/rad"
        assert str(table.get_cell("PD_KP_PITCH", "range")) != "-"

        # an SI value with a fraction (refused as "not an integer" when parameters were raw
        # Q16.16): the flight computer stores the nearest Q16.16 step and echoes it
        await edit_param(pilot, app, "PD_KP_PITCH", "1.2", arrows=True)
        await wait_until(pilot, lambda: abs((rows_value(app, "PD_KP_PITCH") or 0) - 1.2) < 1e-4,
                         "the echo of 1.2")  # fmt: skip
        kp = app.params_pane.rows["PD_KP_PITCH"]
        assert kp.changed and "*" in str(table.get_cell("PD_KP_PITCH", "value"))
        assert kp.units == "rad/rad"  # the metadata stays with the echoed value

        # a value the flight computer takes: the table shows its echo
        await edit_param(pilot, app, "SRV_TRIM_L", "25")
        await wait_until(pilot, lambda: rows_value(app, "SRV_TRIM_L") == 25, "the echo")
        assert str(table.get_cell("SRV_TRIM_L", "value")).rstrip("*") == "25"

        # out of the range the metadata states: refused in the editor, naming it
        await edit_param(pilot, app, "SRV_MAX", "5000")
        await wait_until(
            pilot, lambda: any("Invalid value" in n for n in notifications(pilot)), "refusal"
        )
        assert isinstance(app.screen, EditParamScreen)
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, EditParamScreen), "cancel")
        assert rows_value(app, "SRV_MAX") == 2000

        # not a number: refused in the editor, nothing is sent
        await edit_param(pilot, app, "SRV_MIN", "abc")
        await wait_until(
            pilot,
            lambda: sum("Invalid value" in n for n in notifications(pilot)) == 2,
            "invalid",
        )
        assert isinstance(app.screen, EditParamScreen)
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, EditParamScreen), "cancel")

        # a fresh read shows what the flight computer kept
        await pilot.press("ctrl+f")
        await wait_until(pilot, lambda: "Fetch parameters" not in app.params_pane.busy, "fetch")
        await wait_until(pilot, lambda: "fetching" not in param_status(app), "fetch done")
        assert rows_value(app, "SRV_TRIM_L") == 25
        assert rows_value(app, "SRV_MAX") == 2000


def rows_value(app: B2App, name: str) -> float | None:
    row = app.params_pane.rows.get(name)
    return None if row is None else row.value


def param_status(app: B2App) -> str:
    return str(app.params_pane.query_one("#params-status").render())


@run_async
async def test_upload_activate_and_refusals(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    data = (plan_dir / "launch.b2r").read_bytes()
    bad = bytearray(data)
    bad[40] ^= 0xFF
    (tmp_path / "bad.b2r").write_bytes(bytes(bad))
    app = app_for(b2fc, plan_dir, tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)

        # no reference yet: the flight computer refuses to arm and says why
        await pilot.press("f5")
        await pilot.press("a")
        await wait_until(
            pilot, lambda: any("Arm failed" in n for n in notifications(pilot)), "arm refusal"
        )
        assert any("refused" in n for n in notifications(pilot)), notifications(pilot)

        # keyboard only: pick the file in the tree (Enter on it keeps the focus in the tree,
        # so the arrow keys go on choosing), then ctrl+u uploads the chosen one
        await pilot.press("f3")
        tree = app.upload_pane.query_one("#b2r-tree")
        await wait_until(pilot, lambda: app.focused is tree, "the tree to have the focus")
        await wait_until(pilot, lambda: tree.last_line > 0, "the tree to load")  # type: ignore[attr-defined]
        await pilot.press("down", "enter")
        path_box = app.upload_pane.query_one("#b2r-path", Input)
        await wait_until(pilot, lambda: path_box.value.endswith("launch.b2r"), "the file pick")
        assert app.focused is tree
        info = app.upload_pane
        await wait_until(pilot, lambda: info.file_info is not None, "the file's identity")
        assert info.file_info is not None and info.file_info.identity == b2r.identity(data)
        await pilot.press("ctrl+u")
        await wait_until(pilot, lambda: app.upload_pane.outcome is not None, "the upload")
        outcome = app.upload_pane.outcome
        assert outcome is not None
        assert outcome.crc32 == file_crc32(data) and outcome.activated
        assert outcome.identity == b2r.identity(data)
        assert outcome.size == len(data)
        # independent: the flight computer reports the active table's CRC in B2_FC_STATUS
        await wait_until(
            pilot, lambda: app.backend.status().ref_id == outcome.identity, "FC's active table"
        )
        await wait_until(
            pilot, lambda: app.backend.status().fc_state == "REFERENCE_LOADED", "the FC state"
        )

        # a damaged file is refused before anything is sent; the FC keeps its table
        path_box.value = str(tmp_path / "bad.b2r")
        path_box.focus()
        await pilot.press("ctrl+u")
        await wait_until(
            pilot, lambda: any("not a valid .b2r" in n for n in notifications(pilot)), "refusal"
        )
        assert app.backend.status().ref_id == outcome.identity
        assert "upload failed" in str(app.upload_pane.query_one("#upload-result").render())


async def connect_with_dialog(pilot: Pilot[int], app: B2App, port: str) -> None:
    await pilot.press("ctrl+o")
    await wait_until(pilot, lambda: isinstance(app.screen, ConnectScreen), "the connect dialog")
    box = app.screen.query_one("#connect-port", Input)
    await wait_until(pilot, lambda: box.has_focus, "focus on the port")
    box.value = port
    await pilot.press("enter")
    await wait_until(pilot, lambda: not isinstance(app.screen, ConnectScreen), "dialog closed")


@run_async
async def test_connect_dialog_and_a_port_that_vanishes(
    b2fc: FlightComputerProcess, plan_dir: Path, tmp_path: Path
) -> None:
    app = make_app(TuiConfig(plan_dir=plan_dir, log_dir=tmp_path / "logs"))  # no port given
    async with app.run_test(size=SIZE) as pilot:
        await wait_until(pilot, lambda: app.focused is not None, "the initial focus")
        assert "no port" in render_status(app.bar.status).plain
        # a port that does not exist: refused with the reason, the app stays disconnected
        await connect_with_dialog(pilot, app, str(tmp_path / "ttyNONE"))
        await wait_until(
            pilot, lambda: any("Connect failed" in n for n in notifications(pilot)), "refusal"
        )
        await wait_until(pilot, lambda: app.backend.status().link == "disconnected", "reset")
        # the real one
        await connect_with_dialog(pilot, app, b2fc.telemetry)
        await connected(pilot, app)

        b2fc.kill()
        await wait_until(pilot, lambda: app.backend.status().link == "lost", "link lost")
        await wait_until(
            pilot, lambda: any("Link lost" in n for n in notifications(pilot)), "notification"
        )
        await wait_until(pilot, lambda: "LOST" in render_status(app.bar.status).plain, "bar")
        # the UI still answers: help opens and closes, a request fails with a reason
        await pilot.press("f1")
        await wait_until(pilot, lambda: isinstance(app.screen, HelpScreen), "help")
        await pilot.press("escape")
        await pilot.press("f4")
        await wait_until(pilot, lambda: app.focused is app.params_pane.query_one(DataTable), "f")
        await pilot.press("ctrl+f")
        await wait_until(
            pilot,
            lambda: any("Fetch parameters failed" in n for n in notifications(pilot)),
            "the refused fetch",
        )
        assert any("lost" in n for n in notifications(pilot)), notifications(pilot)
        # ctrl+o while not disconnected disconnects
        await pilot.press("ctrl+o")
        await wait_until(pilot, lambda: app.backend.status().link == "disconnected", "closed")
