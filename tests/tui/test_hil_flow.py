"""Pilot test of a whole HIL session (``b2gs tui --hil``): the app starts ``b2fc`` on ptys
and the plant in real-time lockstep; record, upload, arm, disarm, arm, a refused upload while
armed, throw the hand launch, watch the live plots keep up with the 100 Hz telemetry, then
export and plot the recorded flight from the Logs screen."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

from textual.widgets import DataTable, Input, Select

from groundstation.tui.app import B2App, make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.widgets.plot import BraillePlot
from protocols import b2r
from tests.tui.conftest import notifications, run_async, wait_until


def status(app: B2App) -> str | None:
    return app.backend.status().fc_state


@run_async
async def test_hil_session_upload_arm_fly_record_export(plan_dir: Path, tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    app = make_app(TuiConfig(hil=True, plan_dir=plan_dir, log_dir=logs))
    async with app.run_test(size=(100, 30)) as pilot:
        await wait_until(pilot, lambda: app.backend.status().connected, "b2fc + plant", 60)
        await wait_until(pilot, lambda: status(app) == "IDLE", "the FC to report IDLE")
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.backend.status().recording is not None, "recorder")

        # upload and activate the reference (typed path, ctrl+u)
        await pilot.press("f3")
        box = app.upload_pane.query_one("#b2r-path", Input)
        await wait_until(pilot, lambda: app.focused is not None, "focus in Upload")
        box.value = str(plan_dir / "launch.b2r")
        await pilot.press("ctrl+u")
        await wait_until(pilot, lambda: app.upload_pane.outcome is not None, "upload")
        crc = b2r.identity((plan_dir / "launch.b2r").read_bytes())
        await wait_until(pilot, lambda: app.backend.status().ref_id == crc, "active table")
        await wait_until(pilot, lambda: status(app) == "REFERENCE_LOADED", "loaded")

        # arm, disarm, arm again (the Flight screen's keys)
        await pilot.press("f5")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Flight")
        await pilot.press("a")
        await wait_until(pilot, lambda: status(app) == "ARMED", "armed")
        await pilot.press("x")
        await wait_until(pilot, lambda: status(app) == "REFERENCE_LOADED", "disarmed")
        await pilot.press("a")
        await wait_until(pilot, lambda: status(app) == "ARMED", "armed again")

        # armed: the flight computer refuses a new reference and keeps the old one
        await pilot.press("f3")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Upload")
        await pilot.press("ctrl+u")
        await wait_until(
            pilot, lambda: any("Upload failed" in n for n in notifications(pilot)), "refusal"
        )
        assert any("refused while ARMED" in n for n in notifications(pilot)), notifications(pilot)
        assert app.backend.status().ref_id == crc

        # throw: the FC triggers, flies the 0.6 s reference, then ends it
        await pilot.press("f5")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Flight")
        draws = app.flight_pane.draw_count
        await pilot.press("l")
        history = app.flight_pane.state_history
        await wait_until(pilot, lambda: "FLYING" in history, "the launch trigger")
        await wait_until(pilot, lambda: status(app) in ("DONE", "ABORT"), "end of flight", 20)
        assert history[-2:] in (["FLYING", "DONE"], ["FLYING", "ABORT"]), history

        ring = app.backend.telemetry
        _seq, samples = ring.snapshot()
        flying = [s for s in samples if s.state == "FLYING"]
        assert len(flying) >= 40  # 0.6 s of reference at 100 Hz, some frames may be decimated
        steps = [b.t - a.t for a, b in itertools.pairwise(flying)]
        assert min(steps) >= 0.0099 and sorted(steps)[len(steps) // 2] <= 0.021
        # the plots were redrawn during the flight and show the newest sample (not behind)
        assert app.flight_pane.draw_count >= draws + 5
        await wait_until(pilot, lambda: app.flight_pane.drawn_seq == ring.seq, "caught up", 5)
        plot = app.flight_pane.query_one("#plot-flight-pitch", BraillePlot)
        assert plot.x_range is not None
        assert abs(plot.x_range[1] - ring.snapshot(1)[1][-1].t) < 1e-9

        # stop recording, then export and plot from the Logs screen
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.backend.status().recording is None, "recorder off")
        await pilot.press("f6")
        table = app.logs_pane.query_one(DataTable)
        await wait_until(pilot, lambda: table.row_count == 1, "the recorded flight listed")
        await wait_until(pilot, lambda: app.focused is table, "focus on the log table")
        assert app.logs_pane.query_one(Select).value == "csv"
        await pilot.press("e")
        await wait_until(pilot, lambda: app.logs_pane.last_output is not None, "export")
        out = app.logs_pane.last_output
        assert out is not None and out.is_dir()
        with (out / "B2_CONTROL.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert sum(1 for r in rows if r["state"] == "4") >= 40  # FLYING rows in the log
        app.logs_pane.last_output = None
        await pilot.press("p")
        await wait_until(pilot, lambda: app.logs_pane.last_output is not None, "plot", 30)
        png = app.logs_pane.last_output
        assert png is not None and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
