"""Flight: arm and disarm, the state machine's state, live plots of pitch and altitude
(measured against reference), the servo commands, and for a banked turn roll and yaw; in HIL
mode, throw the launch.

The plots are redrawn by the app's timer (:meth:`FlightPane.draw`, 10-20 Hz) from the latest
samples of the backend's telemetry rings, so 100 Hz telemetry costs one redraw per tick
however many samples arrived; nothing queues per sample. ``p`` pauses the view (telemetry
keeps arriving), ``z`` zooms onto the last flight (trigger to end) and back to the rolling
window.

The header says what is true now: the state is the flight computer's last B2_FC_STATUS, the
rate is the rate B2_CONTROL arrives at now (0 when it stopped), and a LOST link says so.
"""

from __future__ import annotations

import math
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.widgets import Button, Static

from groundstation.tui.interface import Backend
from groundstation.tui.model import (
    ARMED_STATES,
    ConnectionStatus,
    FcStateEvent,
    LateralSample,
    TelemetrySample,
)
from groundstation.tui.screens.pane import Pane
from groundstation.tui.widgets.plot import MEAS_COLOR, REF_COLOR, BraillePlot, Series
from protocols.wire import MavSeverity

DEG = 180.0 / math.pi
WINDOW_S = 10.0  # seconds of telemetry on screen
RING_WINDOW = 3000  # samples read per redraw (30 s at 100 Hz: the whole ring)
ZOOM_MARGIN_S = 0.3
LATERAL_SHOWN_S = 30.0  # the roll/yaw plot is shown while B2_LATERAL came in this long


def window(samples: tuple[TelemetrySample, ...], seconds: float) -> list[TelemetrySample]:
    """The samples of the last ``seconds`` of board time."""
    if not samples:
        return []
    t_end = samples[-1].t
    return [s for s in samples if s.t >= t_end - seconds]


def last_flight(samples: tuple[TelemetrySample, ...]) -> tuple[float, float] | None:
    """Board times of the last flight in ``samples``: its first FLYING sample's trigger time
    to its last FLYING sample (None when no sample is FLYING)."""
    end = next((i for i in range(len(samples) - 1, -1, -1) if samples[i].state == "FLYING"), None)
    if end is None:
        return None
    start = end
    while start > 0 and samples[start - 1].state == "FLYING":
        start -= 1
    first = samples[start]
    return first.t - first.t_ref, samples[end].t


class FlightPane(Pane):
    DEFAULT_CSS = """
    FlightPane #flight-top { height: 1; }
    FlightPane #fc-state { width: auto; padding-right: 2; text-style: bold; }
    FlightPane #flight-rate { width: 1fr; color: $text-muted; }
    FlightPane .buttons { height: 1; }
    FlightPane BraillePlot { min-height: 4; }
    FlightPane #plot-flight-lat { display: none; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("a", "arm", "Arm"),
        Binding("x", "disarm", "Disarm"),
        Binding("c", "clear_faults", "Clear"),
        Binding("l", "launch", "Launch"),
        Binding("p", "pause", "Pause"),
        Binding("z", "zoom", "Zoom"),
    ]

    def __init__(self, backend: Backend, *, hil: bool) -> None:
        super().__init__(id="flight-pane")
        self.backend = backend
        self.hil = hil
        self.drawn_seq = -1
        self.drawn_lat = -1
        self.draw_count = 0
        self.state_history: list[str] = []  # FC states in the order they were reported
        self.paused = False
        self.zoomed = False
        self._frozen: tuple[TelemetrySample, ...] = ()
        self._frozen_lat: tuple[LateralSample, ...] = ()
        self._disarm_from: str | None = None
        self._dirty = False  # redraw even without new samples (pause, zoom, reset)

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
        yield BraillePlot("roll, yaw", "deg", id="plot-flight-lat")

    # ------------------------------------------------------------------ live
    def _header(self, status: ConnectionStatus, last: TelemetrySample | None) -> None:
        state = status.fc_state or "-"
        if status.link == "lost":
            state = f"{state}? (link LOST)"
        self.query_one("#fc-state", Static).update(f"FC {state}")
        h = status.health
        if not status.connected:
            age = "" if h.telemetry_age_s is None else f" for {h.telemetry_age_s:.1f} s"
            text = f"no telemetry{age}" if status.link != "disconnected" else "not connected"
        elif h.telemetry_age_s is None or last is None:
            text = "no telemetry yet"
        elif h.telemetry_age_s > 1.0:
            text = f"no telemetry for {h.telemetry_age_s:.1f} s (last t {last.t:.2f} s)"
        else:
            text = f"t {last.t:8.2f} s  {h.telemetry_hz:5.1f} Hz  throttle {last.throttle} us"
        if self.paused:
            text = f"PAUSED (p resumes)  {text}"
        if self.zoomed:
            text = f"{text}  [last flight: z for the live window]"
        self.query_one("#flight-rate", Static).update(text)

    def draw(self, status: ConnectionStatus | None = None) -> None:
        """Redraw from the telemetry rings if anything arrived since the last redraw."""
        status = status or self.backend.status()
        if self.paused:
            seq, samples = self.drawn_seq, self._frozen
            lat_seq, lateral = self.drawn_lat, self._frozen_lat
        else:
            seq, samples = self.backend.telemetry.snapshot(RING_WINDOW)
            lat_seq, lateral = self.backend.lateral.snapshot()
        self._header(status, samples[-1] if samples else None)
        if seq == self.drawn_seq and lat_seq == self.drawn_lat and not self._dirty:
            return
        self._dirty = False
        self.drawn_seq, self.drawn_lat = seq, lat_seq
        self.draw_count += 1
        self._frozen, self._frozen_lat = samples, lateral
        span = last_flight(samples) if self.zoomed else None
        if span is not None:
            x_range = (span[0] - ZOOM_MARGIN_S, span[1] + ZOOM_MARGIN_S)
            shown = [s for s in samples if x_range[0] <= s.t <= x_range[1]]
        else:
            shown = window(samples, WINDOW_S)
            x_range = (shown[-1].t - WINDOW_S, shown[-1].t) if shown else (0.0, WINDOW_S)
        self._plot(shown, x_range)
        lat = [s for s in lateral if x_range[0] <= s.t <= x_range[1]] if lateral else []
        self._plot_lateral(lat, lateral, x_range, status)

    def _plot(self, shown: list[TelemetrySample], x_range: tuple[float, float]) -> None:
        t = [s.t for s in shown]
        self.query_one("#plot-flight-pitch", BraillePlot).set_series(
            [
                Series("ref", t, [s.pitch_ref * DEG for s in shown], REF_COLOR),
                Series("meas", t, [s.pitch * DEG for s in shown], MEAS_COLOR),
            ],
            x_range,
        )
        self.query_one("#plot-flight-alt", BraillePlot).set_series(
            [
                Series("ref", t, [s.alt_ref for s in shown], REF_COLOR),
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

    def _plot_lateral(
        self,
        shown: list[LateralSample],
        lateral: tuple[LateralSample, ...],
        x_range: tuple[float, float],
        status: ConnectionStatus,
    ) -> None:
        """Roll and yaw with their references, while the bank loop reports (a turn)."""
        plot = self.query_one("#plot-flight-lat", BraillePlot)
        recent = (
            bool(lateral)
            and any(s.active for s in lateral)
            and (x_range[1] - lateral[-1].t <= LATERAL_SHOWN_S)
        )
        if plot.display != recent:
            plot.display = recent
            # at 24 rows four plots do not fit: the turn's attitude takes the servos' place
            self.query_one("#plot-flight-servo", BraillePlot).display = not (
                recent and self.app.size.height < 32
            )
        if not recent:
            return
        t = [s.t for s in shown]
        plot.set_series(
            [
                Series("roll ref", t, [s.roll_ref * DEG for s in shown], REF_COLOR),
                Series("roll", t, [s.roll * DEG for s in shown], MEAS_COLOR),
                Series("yaw ref", t, [s.yaw_ref * DEG for s in shown], "dark_orange3"),
                Series("yaw", t, [s.yaw * DEG for s in shown], "green"),
            ],
            x_range,
        )

    def state_changed(self, event: FcStateEvent) -> None:
        self.state_history.append(event.new)
        self.query_one("#fc-state", Static).update(f"FC {event.new}")

    def link_lost(self) -> None:
        self._header(self.backend.status(), None)

    def reset(self) -> None:
        """A new session: nothing drawn belongs to the flight computer now connected."""
        self.state_history.clear()
        self.paused = self.zoomed = False
        self._frozen, self._frozen_lat = (), ()
        self.drawn_seq = self.drawn_lat = -1
        self._dirty = True
        for plot in self.query(BraillePlot):
            plot.set_series([], None)
        self._header(self.backend.status(), None)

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
        # always sent (a disarm is never held back on a possibly stale state); the result
        # says when there was nothing to disarm
        self._disarm_from = self.backend.status().fc_state
        self.background("Disarm", self.backend.disarm)

    def action_clear_faults(self) -> None:
        self.background("Clear faults", self.backend.clear_faults)

    def action_launch(self) -> None:
        if not self.hil:
            self.report(
                "the simulated hand launch needs --hil: with a real robot, throw it by hand",
                MavSeverity.WARNING,
                source="Launch",
            )
            return
        state = self.backend.status().fc_state
        if state not in ARMED_STATES:
            self.report(
                f"thrown while {state or 'not connected'}: the flight computer is not armed, "
                "so it will not follow the reference (a arms it first)",
                MavSeverity.WARNING,
                source="Launch",
            )
        self.background("Launch", self.backend.throw_launch)

    def action_pause(self) -> None:
        self.paused = not self.paused
        self._dirty = True
        self.draw()

    def action_zoom(self) -> None:
        _seq, samples = self.backend.telemetry.snapshot(RING_WINDOW)
        if not self.zoomed and last_flight(self._frozen if self.paused else samples) is None:
            self.report("no flight in the telemetry yet: nothing to zoom onto", source="Zoom")
            return
        self.zoomed = not self.zoomed
        self._dirty = True
        self.draw()

    def failure_hint(self, name: str, error: BaseException) -> str:
        state = self.backend.status().fc_state
        if name == "Arm" and state in ("DONE", "ABORT"):
            return f"the last flight ended ({state}): c clears it, then a arms"
        if name == "Arm" and state == "IDLE":
            return "no reference is active: upload one first (F3)"
        return ""

    def worker_done(self, name: str, result: Any) -> None:
        if name == "Disarm" and self._disarm_from not in ARMED_STATES:
            self.report(
                f"was not armed ({self._disarm_from or 'no state yet'}): nothing changed",
                source="Disarm",
            )
            return
        done = {
            "Arm": "armed: throw to launch" + (" (l)" if self.hil else ""),
            "Disarm": "disarmed",
            "Clear faults": "cleared: once the state is REFERENCE_LOADED, a arms",
            "Launch": "hand launch thrown",
        }
        if name in done:
            self.report(done[name], source=name)
