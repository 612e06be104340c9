"""SVG snapshots of the main screens at 80x24 and 120x40, against a fake backend with fixed
state (no clock, no randomness in the frame). The app is built with the same factory as in
the flows; only the backend is the fake one.

A mismatch writes the new frame beside the test's tmp dir and fails; after checking it by
eye, refresh the stored frames with ``B2GS_UPDATE_SNAPSHOTS=1 pytest tests/tui``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

import pytest
from textual.pilot import Pilot
from textual.widgets import DataTable, OptionList, RichLog

from groundstation.tui.app import B2App, make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.model import ConnectionStatus, LateralSample, LinkHealth
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.connect import ConnectScreen
from groundstation.tui.screens.help import HelpScreen
from tests.tui.conftest import reference_bytes, run_async, wait_until
from tests.tui.fakes import FakeBackend

SNAPSHOTS = Path(__file__).with_name("snapshots")
STATUS = ConnectionStatus(
    port="/dev/pts/7",
    baud=115200,
    link="connected",
    fc_state="REFERENCE_LOADED",
    ref_id=0x5D0C9A3B,
    signing=True,
    recording=Path("flights/20260101-100000-1.tlog"),
    session=1,
    health=LinkHealth(
        heartbeat_age_s=0.4,
        telemetry_age_s=0.01,
        telemetry_hz=100.0,
        rx_msgs_s=112.0,
        tx_msgs_s=1.0,
        rx_bytes_s=8300.0,
        tx_bytes_s=21.0,
        loss=0.012,
        bad_crc=2,
        signing_ours=True,
    ),
)
Scene = Callable[[Pilot[int], B2App], Awaitable[None]]


async def settle(pilot: Pilot[int]) -> None:
    await pilot.wait_for_scheduled_animations()
    await pilot.pause()


async def plan(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("ctrl+p")
    await wait_until(pilot, lambda: app.plan_pane.summary is not None, "the fake plan")


async def plan_turn(pilot: Pilot[int], app: B2App) -> None:
    """The banked turn chosen from the keyboard: its own fields, then its plot."""
    radios = app.plan_pane.query_one("#maneuver")
    radios.focus()
    await wait_until(pilot, lambda: radios.has_focus, "focus on the maneuvers")
    await pilot.press("down", "enter")
    await wait_until(pilot, lambda: app.plan_pane.maneuver() == "banked turn", "the turn")
    await pilot.press("ctrl+p")
    await wait_until(pilot, lambda: app.plan_pane.summary is not None, "the fake turn")


async def flight(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("f5")
    await wait_until(pilot, lambda: app.flight_pane.draw_count > 0, "a redraw")


async def params(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("f4")
    await wait_until(pilot, lambda: app.focused is not None, "focus")
    await pilot.press("ctrl+f")
    await wait_until(pilot, lambda: len(app.params_pane.rows) == 6, "the parameters")


async def upload(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("f3")
    tree = app.upload_pane.query_one("#b2r-tree")
    await wait_until(pilot, lambda: tree.last_line >= 1, "the tree")  # type: ignore[attr-defined]


async def logs(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("f6")
    table = app.logs_pane.query_one("#logs-table", DataTable)
    await wait_until(pilot, lambda: table.row_count == 2, "logs")
    await wait_until(pilot, lambda: app.focused is table, "focus on the logs")


async def help_screen(pilot: Pilot[int], app: B2App) -> None:
    await pilot.press("f1")
    await wait_until(pilot, lambda: isinstance(app.screen, HelpScreen), "help")


def at(clock: str) -> float:
    """A fixed local time today's frames show the same (HH:MM:SS whatever the time zone)."""
    return time.mktime(time.strptime(f"2026-01-01 {clock}", "%Y-%m-%d %H:%M:%S"))


def fill_log(app: B2App) -> None:
    log = app.message_log
    log.add(6, "Link", "connected (/dev/pts/7 at 115200 baud: the flight computer answers)",
            now=at("10:00:01"))  # fmt: skip
    log.add(6, "FC state", "IDLE -> REFERENCE_LOADED", now=at("10:00:05"))
    for k in range(3):
        log.add(3, "FC", "PreArm: sensors stale or never received", now=at(f"10:00:0{6 + k}"))
    log.add(3, "Arm failed", "flight computer refused COMPONENT_ARM_DISARM (DENIED): PreArm: "
            "sensors stale or never received; no reference is active: upload one first (F3)",
            now=at("10:00:09"))  # fmt: skip
    log.add(3, "FC", "fault PITCH_LIMIT latched (faults now PITCH_LIMIT, 0x01); c clears them",
            now=at("10:01:12"))  # fmt: skip
    log.add(4, "FC", "flight ABORTED (FLYING -> ABORT): c clears it, then a arms for the next "
            "flight", now=at("10:01:12"))  # fmt: skip


async def messages(pilot: Pilot[int], app: B2App) -> None:
    fill_log(app)
    await pilot.press("f7")
    view = app.messages_pane.query_one(RichLog)
    await wait_until(pilot, lambda: len(view.lines) >= 6, "the log")


async def log_pane(pilot: Pilot[int], app: B2App) -> None:
    fill_log(app)
    await pilot.press("f5", "ctrl+l")
    await wait_until(pilot, lambda: app.log_pane.has_class("-shown"), "the pane")
    await wait_until(pilot, lambda: app.flight_pane.draw_count > 0, "a redraw")


async def logs_flights(pilot: Pilot[int], app: B2App) -> None:
    await logs(pilot, app)
    await pilot.press("enter")
    await wait_until(pilot, lambda: len(app.logs_pane.flights) == 2, "the flights")
    await pilot.press("space", "up", "space")
    await wait_until(pilot, lambda: len(app.logs_pane.plotted) == 2, "the overlay")


async def flight_turn(pilot: Pilot[int], app: B2App) -> None:
    _seq, samples = app.backend.telemetry.snapshot()
    for k in range(0, len(samples), 10):  # B2_LATERAL at 10 Hz
        t = samples[k].t
        roll_ref = 0.35 * math.cos(math.pi * (t - 20.0) / 8.0)
        yaw_ref = math.pi / 2 * (t - 20.0) / 8.0
        app.backend.lateral.append(
            LateralSample(
                t, roll_ref + 0.03 * math.sin(3 * t), roll_ref, yaw_ref - 0.05, yaw_ref, True
            )
        )
    await flight(pilot, app)
    plot = app.flight_pane.query_one("#plot-flight-lat")
    await wait_until(pilot, lambda: bool(plot.display), "the roll/yaw plot")


async def connect_dialog(pilot: Pilot[int], app: B2App) -> None:
    app.push_screen(ConnectScreen(app.backend, "/dev/pts/7", 115200, None))
    await wait_until(pilot, lambda: bool(app.screen.query(OptionList)), "the dialog")
    options = app.screen.query_one(OptionList)
    await wait_until(pilot, lambda: options.option_count == 2, "the ports")


async def confirm_disconnect(pilot: Pilot[int], app: B2App) -> None:
    app.confirm(
        "The robot is ARMED: disconnecting leaves it armed with no ground station to disarm "
        "it. Disconnect?",
        lambda: None,
        yes="Disconnect",
    )
    await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")


SCENES: dict[str, Scene] = {
    "plan": plan,
    "plan-turn": plan_turn,
    "flight": flight,
    "flight-turn": flight_turn,
    "params": params,
    "upload": upload,
    "logs": logs_flights,
    "messages": messages,
    "log-pane": log_pane,
    "connect": connect_dialog,
    "confirm": confirm_disconnect,
    "help": help_screen,
}
CASES = [
    *[(name, (80, 24)) for name in SCENES],
    *[
        (name, (120, 40))
        for name in (
            "plan",
            "flight",
            "flight-turn",
            "params",
            "logs",
            "messages",
            "log-pane",
            "connect",
            "upload",
        )
    ],
]


def frame_path(name: str, size: tuple[int, int]) -> Path:
    return SNAPSHOTS / f"{name}-{size[0]}x{size[1]}.svg"


@pytest.mark.parametrize(("name", "size"), CASES, ids=[f"{n}-{w}x{h}" for n, (w, h) in CASES])
@run_async
async def test_snapshot(
    name: str, size: tuple[int, int], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # relative paths: the frame shows no temporary directory
    plans = Path("plans")
    plans.mkdir()
    (plans / "launch.b2r").write_bytes(reference_bytes())
    (plans / "turn-45deg.b2r").write_bytes(reference_bytes())
    backend = FakeBackend(STATUS, samples=800)
    config = TuiConfig(plan_dir=plans, log_dir=Path("logs"), autoconnect=False)
    app = make_app(config, backend)
    async with app.run_test(size=size) as pilot:
        await wait_until(pilot, lambda: app.focused is not None, "the initial focus")
        await SCENES[name](pilot, app)
        await settle(pilot)
        svg = app.export_screenshot(title=f"b2gs tui: {name}")
    stored = frame_path(name, size)
    if os.environ.get("B2GS_UPDATE_SNAPSHOTS") == "1":
        SNAPSHOTS.mkdir(exist_ok=True)
        stored.write_text(svg)
    if not stored.exists():
        pytest.fail(f"no stored frame {stored}; make it with B2GS_UPDATE_SNAPSHOTS=1")
    if svg != stored.read_text():
        actual = tmp_path / stored.name
        actual.write_text(svg)
        pytest.fail(f"{name} at {size[0]}x{size[1]} differs from {stored}; new frame: {actual}")
