"""Flight: arm and disarm, the state machine's state, live plots of pitch and altitude
(measured against reference) and of the servo commands; in HIL mode, throw the launch.

The plots are redrawn by the app's timer (:meth:`FlightPane.draw`, 10-20 Hz) from the latest
samples of the backend's telemetry ring, so 100 Hz telemetry costs one redraw per tick
however many samples arrived; nothing queues per sample.
"""

from __future__ import annotations

import math
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.widgets import Button, Static

from groundstation.tui.model import Backend, FcStateEvent, TelemetrySample
from groundstation.tui.screens.pane import Pane
from groundstation.tui.widgets.plot import BraillePlot, Series

DEG = 180.0 / math.pi
WINDOW_S = 10.0  # seconds of telemetry on screen
RING_WINDOW = 1500  # samples read per redraw (15 s at 100 Hz)


def window(samples: tuple[TelemetrySample, ...], seconds: float) -> list[TelemetrySample]:
    """The samples of the last ``seconds`` of board time."""
    if not samples:
        return []
    t_end = samples[-1].t
    return [s for s in samples if s.t >= t_end - seconds]


class FlightPane(Pane):
    DEFAULT_CSS = """
    FlightPane #flight-top { height: 1; }
    FlightPane #fc-state { width: auto; padding-right: 2; text-style: bold; }
    FlightPane #flight-rate { width: 1fr; color: $text-muted; }
    FlightPane .buttons { height: 1; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("a", "arm", "Arm"),
        Binding("x", "disarm", "Disarm"),
        Binding("c", "clear_faults", "Clear faults"),
        Binding("l", "launch", "Launch (HIL)"),
    ]

    def __init__(self, backend: Backend, *, hil: bool) -> None:
        super().__init__(id="flight-pane")
        self.backend = backend
        self.hil = hil
        self.drawn_seq = -1
        self.draw_count = 0
        self.state_history: list[str] = []  # FC states in the order they were reported

    def compose(self) -> ComposeResult:
        with Horizontal(id="flight-top"):
            yield Static("FC -", id="fc-state")
            yield Static("no telemetry", id="flight-rate")
        with Horizontal(classes="buttons"):
            yield Button("Arm", id="arm", variant="warning", compact=True)
            yield Button("Disarm", id="disarm", variant="error", compact=True)
            yield Button("Clear faults", id="clear", compact=True)
            yield Button(
                "Launch", id="launch", variant="success", compact=True, disabled=not self.hil
            )
        yield BraillePlot("pitch", "deg", id="plot-flight-pitch")
        yield BraillePlot("altitude", "m", id="plot-flight-alt")
        yield BraillePlot("servos", "us", id="plot-flight-servo")

    # ------------------------------------------------------------------ live
    def draw(self) -> None:
        """Redraw from the telemetry ring if anything arrived since the last redraw."""
        status = self.backend.status()
        self.query_one("#fc-state", Static).update(f"FC {status.fc_state or '-'}")
        seq, samples = self.backend.telemetry.snapshot(RING_WINDOW)
        if seq == self.drawn_seq:
            return
        self.drawn_seq = seq
        self.draw_count += 1
        shown = window(samples, WINDOW_S)
        if not shown:
            return
        t = [s.t for s in shown]
        last = shown[-1]
        span = t[-1] - t[0]
        rate = (len(shown) - 1) / span if span > 0 else 0.0
        self.query_one("#flight-rate", Static).update(
            f"t {last.t:8.2f} s  {rate:5.1f} Hz  {last.state}  throttle {last.throttle} us"
        )
        x_range = (t[-1] - WINDOW_S, t[-1])
        self.query_one("#plot-flight-pitch", BraillePlot).set_series(
            [
                Series("ref", t, [s.pitch_ref * DEG for s in shown], "grey62"),
                Series("meas", t, [s.pitch * DEG for s in shown], "cyan"),
            ],
            x_range,
        )
        self.query_one("#plot-flight-alt", BraillePlot).set_series(
            [
                Series("ref", t, [s.alt_ref for s in shown], "grey62"),
                Series("meas", t, [s.alt for s in shown], "green"),
            ],
            x_range,
        )
        self.query_one("#plot-flight-servo", BraillePlot).set_series(
            [
                Series("left", t, [float(s.servo_left) for s in shown], "yellow"),
                Series("right", t, [float(s.servo_right) for s in shown], "magenta"),
                Series("thr", t, [float(s.throttle) for s in shown], "bright_white"),
            ],
            x_range,
        )

    def state_changed(self, event: FcStateEvent) -> None:
        self.state_history.append(event.new)
        self.query_one("#fc-state", Static).update(f"FC {event.new}")
        if event.new == "ABORT":
            self.notify(f"flight computer aborted (was {event.old})", severity="error")

    # ------------------------------------------------------------------ actions
    def on_button_pressed(self, event: Button.Pressed) -> None:
        actions = {
            "arm": self.action_arm,
            "disarm": self.action_disarm,
            "clear": self.action_clear_faults,
            "launch": self.action_launch,
        }
        if event.button.id in actions:
            actions[event.button.id]()

    def action_arm(self) -> None:
        self.background("Arm", self.backend.arm)

    def action_disarm(self) -> None:
        self.background("Disarm", self.backend.disarm)

    def action_clear_faults(self) -> None:
        self.background("Clear faults", self.backend.clear_faults)

    def action_launch(self) -> None:
        if not self.hil:
            self.notify("the simulated hand launch needs --hil", severity="warning")
            return
        self.background("Launch", self.backend.throw_launch)

    def worker_done(self, name: str, result: Any) -> None:
        done = {
            "Arm": "armed: throw to launch",
            "Disarm": "disarmed",
            "Clear faults": "faults cleared",
            "Launch": "hand launch thrown",
        }
        if name in done:
            self.notify(done[name], title=name)
