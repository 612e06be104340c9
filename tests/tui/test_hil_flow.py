"""Pilot test of a whole HIL session (``b2gs tui --hil``): the app starts ``b2fc`` on ptys
and the plant in real-time lockstep; record, upload, arm, disarm, arm, a refused upload while
armed, throw the hand launch, watch the live plots keep up with the 100 Hz telemetry; the hint
after the flight, a second flight in the same log, zoom and pause; the two flights in the
Logs screen, export and plot (asked before replacing the plot); disconnecting asks, and the
fresh flight computer the next connect starts shows nothing of the old one."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

from textual.widgets import DataTable, Input, Select

from groundstation.telemetry.plots import load_flights
from groundstation.tui.app import B2App, make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.widgets.connection_bar import render_status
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
        # (telemetry goes on at 100 Hz, so: caught up with what had arrived when we looked)
        arrived, (newest,) = ring.snapshot(1)
        await wait_until(pilot, lambda: app.flight_pane.drawn_seq >= arrived, "caught up", 5)
        plot = app.flight_pane.query_one("#plot-flight-pitch", BraillePlot)
        assert plot.x_range is not None  # its right edge is a sample at least that new
        assert newest.t - 1e-9 <= plot.x_range[1] <= ring.snapshot(1)[1][-1].t + 1e-9
        # the next step is said; arming now is refused with what to do
        assert any("c clears it, then a arms" in n for n in notifications(pilot))
        await pilot.press("a")
        await wait_until(
            pilot, lambda: any("Arm failed" in n for n in notifications(pilot)), "arm refused"
        )
        assert "c clears it, then a arms" in notifications(pilot)[-1]

        # a second flight in the same log: clear, arm, throw
        # the robot glides on after DONE (a throw now is refused: "in the air"); once it is
        # down the bar says so, and the next throw picks it up off the floor
        await wait_until(pilot, lambda: app.backend.status().robot in ("landed", "held"), "down")
        bar = render_status(app.backend.status()).plain
        assert "landed" in bar or "in hand" in bar, bar
        await pilot.press("c")
        await wait_until(pilot, lambda: status(app) == "REFERENCE_LOADED", "cleared")
        await pilot.press("a")
        await wait_until(pilot, lambda: status(app) == "ARMED", "armed for the second")
        await pilot.press("l")  # picked up off the floor (or from the hand) and thrown
        await wait_until(pilot, lambda: history.count("FLYING") == 2, "the second trigger", 20)
        await wait_until(pilot, lambda: status(app) in ("DONE", "ABORT"), "its end", 20)
        # zoom onto the last flight: the plot spans it, from its trigger
        await pilot.press("z")
        await wait_until(pilot, lambda: app.flight_pane.zoomed, "zoomed")
        flying = [s for s in ring.snapshot()[1] if s.state == "FLYING"]
        assert plot.x_range is not None and plot.x_range[1] - plot.x_range[0] < 3.0
        assert plot.x_range[0] < flying[-1].t - flying[-1].t_ref < plot.x_range[1]
        await pilot.press("p")
        await wait_until(pilot, lambda: app.flight_pane.paused, "paused")
        frozen = app.flight_pane.drawn_seq
        await wait_until(pilot, lambda: ring.seq > frozen + 20, "telemetry goes on")
        assert app.flight_pane.drawn_seq == frozen  # the view does not move
        await pilot.press("p", "z")

        # stop recording, then export and plot from the Logs screen
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.backend.status().recording is None, "recorder off")
        await pilot.press("f6")
        table = app.logs_pane.query_one("#logs-table", DataTable)
        await wait_until(pilot, lambda: table.row_count == 1, "the recorded flight listed")
        await wait_until(pilot, lambda: app.focused is table, "focus on the log table")
        # the log holds two flights, each from its own trigger to its own end
        await pilot.press("enter")
        await wait_until(pilot, lambda: len(app.logs_pane.flights) == 2, "two flights")
        ends = [f.info.outcome for f in app.logs_pane.flights]
        assert all(e in ("DONE", "ABORT") for e in ends), ends
        for f in app.logs_pane.flights:
            assert f.t[0] < 0.05 and all(b > a for a, b in itertools.pairwise(f.t))
            assert 0.4 < f.info.duration_s < 2.0
        log = app.backend.recordings()[0].path
        assert len(load_flights(log)) == 2  # the PNG plots two flights, not one sawtooth
        await pilot.press("space", "up", "space")  # mark both: overlaid
        await wait_until(pilot, lambda: len(app.logs_pane.plotted) == 2, "the overlay")
        await pilot.press("shift+tab")
        await wait_until(pilot, lambda: app.focused is table, "back on the logs")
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
        # once more: the plot exists, so it asks; No keeps the first
        before = png.read_bytes()
        await pilot.press("p")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        await pilot.press("n")
        assert png.read_bytes() == before

        # disconnecting discards this b2fc (and its active table): asked first; the next
        # connect starts a fresh one, and nothing the old one confirmed is shown
        await pilot.press("ctrl+o")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        question = str(app.screen.query_one("#confirm-question").render())
        assert "uploaded plan" in question and f"{crc:08x}" in question
        await pilot.press("y")
        await wait_until(pilot, lambda: app.backend.status().link == "disconnected", "closed")
        await pilot.press("ctrl+o")
        await wait_until(pilot, lambda: app.backend.status().connected, "a fresh b2fc", 60)
        await wait_until(pilot, lambda: status(app) == "IDLE", "IDLE, no table")
        assert app.backend.status().ref_id == 0 and app.upload_pane.outcome is None
        await wait_until(pilot, lambda: len(app.params_pane.rows) > 5, "params re-read")
