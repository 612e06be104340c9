"""A banked turn flown from ``b2gs tui --hil`` banks: the session flies a reference with roll
and yaw on the 3D plant (as ``b2gs hil`` does, ``groundstation.hil.flight.plant_for``), the
flight computer's bank loop reports B2_LATERAL, and the Flight screen plots roll and yaw
against their references."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from textual.widgets import Input

from groundstation.hil.plan_source import default_reference
from groundstation.tui.app import make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.widgets.plot import BraillePlot
from tests.tui.conftest import run_async, wait_until


@pytest.mark.timeout(400)
@run_async
async def test_a_turn_flown_in_the_tui_banks(tmp_path: Path) -> None:
    ref = default_reference("turn", log=lambda _line: None)  # planned once, then cached
    plans = tmp_path / "plans"
    plans.mkdir()
    (plans / "turn.b2r").write_bytes(ref.data)
    app = make_app(TuiConfig(hil=True, plan_dir=plans, log_dir=tmp_path / "logs"))
    async with app.run_test(size=(100, 34)) as pilot:
        await wait_until(pilot, lambda: app.backend.status().connected, "b2fc + plant", 60)
        await wait_until(pilot, lambda: app.backend.status().fc_state == "IDLE", "IDLE")
        await pilot.press("f3")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Upload")
        app.upload_pane.query_one("#b2r-path", Input).value = str(plans / "turn.b2r")
        await pilot.press("ctrl+u")
        await wait_until(pilot, lambda: app.backend.status().ref_id == ref.identity, "active")
        await pilot.press("f5")
        await wait_until(pilot, lambda: app.focused is not None, "focus in Flight")
        await pilot.press("a")
        await wait_until(pilot, lambda: app.backend.status().fc_state == "ARMED", "armed")
        await pilot.press("l")
        await wait_until(
            pilot, lambda: app.backend.status().fc_state in ("DONE", "ABORT"), "the end", 60
        )
        _seq, lateral = app.backend.lateral.snapshot()
        active = [s for s in lateral if s.active]
        assert len(active) >= 5, lateral[-5:]
        # it banks: held at the turn's first roll and flown by the bank loop, it is not level
        assert max(abs(s.roll) for s in active) > math.radians(5.0)
        assert max(abs(s.roll_ref) for s in active) > math.radians(5.0)
        # and it turns toward the reference's heading
        yaw_ref_end = float(ref.yaw[-1]) if ref.yaw is not None else 0.0
        assert abs(active[-1].yaw - active[0].yaw) > 0.2 * abs(yaw_ref_end)
        plot = app.flight_pane.query_one("#plot-flight-lat", BraillePlot)
        await wait_until(pilot, lambda: plot.display and bool(plot.series), "roll, yaw plot")
        assert [s.name for s in plot.series] == ["roll ref", "roll", "yaw ref", "yaw"]
