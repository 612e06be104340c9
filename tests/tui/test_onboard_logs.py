"""Pilot test of the Logs screen's on-board flight logs against a real ``b2fc``: a log flown by
the HIL driver sits in the flash's ``/log`` before the flight computer starts (as the ``b2gs
logs`` tests put it there); the screen lists it on connect, downloads it by MAVLink FTP into
``--logs`` (the bytes equal the flash file), lists it among the local logs and reviews its
flight; a second download of the same name asks before replacing the file; disconnected, the
list is gone and says why."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from textual.widgets import DataTable, Static

from groundstation.hil.flight import FlightConfig, fly
from groundstation.hil.plan_source import default_reference
from groundstation.tui.app import make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.screens.confirm import ConfirmScreen
from protocols import flightlog as fl
from tests.tui.conftest import FlightComputerProcess, run_async, wait_until


@pytest.fixture(scope="module")
def flown_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The flight computer's own log of one HIL launch (downloaded after the flight)."""
    path = tmp_path_factory.mktemp("flown") / "flight.b2l"
    fly(default_reference(log=lambda _m: None), FlightConfig(seed=1), flight_log=path)
    return path


def text_of(widget: Static) -> str:
    return str(widget.render())


@run_async
async def test_list_download_review_and_ask_before_replacing(
    flown_log: Path, plan_dir: Path, tmp_path: Path
) -> None:
    flash = tmp_path / "flash"
    (flash / "log").mkdir(parents=True)
    onboard = flash / "log" / fl.log_name(3)
    shutil.copy(flown_log, onboard)
    logs = tmp_path / "logs"
    with FlightComputerProcess(flash) as fc:
        app = make_app(TuiConfig(port=fc.telemetry, plan_dir=plan_dir, log_dir=logs))
        async with app.run_test(size=(100, 30)) as pilot:
            pane = app.logs_pane
            top = pane.query_one("#onboard-top", Static)
            await wait_until(pilot, lambda: app.backend.status().connected, "the link")
            await pilot.press("f6")
            await wait_until(pilot, lambda: 3 in pane.onboard, "the on-board list")
            table = pane.query_one("#onboard-table", DataTable)
            assert table.row_count == 1
            assert str(table.get_cell("3", "path")) == "/log/000003.b2l"
            assert pane.onboard[3].size == onboard.stat().st_size
            assert "1 log, " in text_of(top)
            # the parameter metadata read on connect holds the one FTP session: wait for it
            await wait_until(pilot, lambda: "SRV_TRIM_L" in app.params_pane.rows, "parameters")

            await pilot.press("d")
            await wait_until(pilot, lambda: pane.downloaded is not None, "the download")
            target = logs / "000003.b2l"
            assert pane.downloaded is not None and pane.downloaded.target == target
            assert target.read_bytes() == onboard.read_bytes()
            assert "flight" in pane.downloaded.summary and "DONE" in pane.downloaded.summary
            result = pane.query_one("#logs-result", Static)
            assert f"downloaded {target}" in text_of(result)
            assert app.message_log.find(f"downloaded {target}")

            # among the local logs; Enter reviews its flight (one launch, DONE)
            await wait_until(pilot, lambda: str(target) in pane.entries, "the local list")
            logs_table = pane.query_one("#logs-table", DataTable)
            logs_table.focus()
            logs_table.move_cursor(row=list(pane.entries).index(str(target)))
            await pilot.press("enter")
            await wait_until(pilot, lambda: pane.flights_of == target, "its flights")
            assert [f.info.outcome for f in pane.flights] == ["DONE"]
            assert pane.flights[0].info.duration_s > 0.3 and pane.flights[0].t

            # the same name again: asked; No keeps the file, Replace downloads over it
            target.write_bytes(b"kept")
            pane.downloaded = None
            await pilot.press("d")
            await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
            question = str(app.screen.query_one("#confirm-question", Static).render())
            assert str(target) in question and "exists" in question
            await pilot.press("n")
            await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), "no")
            assert "Download" not in pane.busy and target.read_bytes() == b"kept"
            await pilot.press("d")
            await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "asked again")
            await pilot.press("y")
            await wait_until(pilot, lambda: pane.downloaded is not None, "the replacement")
            assert target.read_bytes() == onboard.read_bytes()

            # disconnected: nothing of that flight computer is listed, and the line says so
            await pilot.press("ctrl+o")
            await wait_until(pilot, lambda: app.backend.status().link == "disconnected", "closed")
            await wait_until(pilot, lambda: "not connected" in text_of(top), "the list's line")
            assert not pane.onboard and table.row_count == 0
            await pilot.press("d")
            assert "Download" not in pane.busy
