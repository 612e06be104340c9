"""Messages: the link's health and the whole message log (every STATUSTEXT, command result,
refusal, fault and link change, with time and severity). ``f`` cycles the severity filter,
``ctrl+s`` saves the log as text beside the flight logs."""

from __future__ import annotations

import time
from pathlib import Path

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import RichLog, Static

from groundstation.fileio import write_atomic
from groundstation.tui.messagelog import MessageLog
from groundstation.tui.model import ConnectionStatus
from groundstation.tui.screens.pane import Pane
from groundstation.tui.widgets.connection_bar import ref_text
from groundstation.tui.widgets.message_view import record_text
from protocols.wire import Fault, MavSeverity

#: (label, most verbose severity shown) of the filter, cycled by ``f``.
FILTERS = (
    ("all", MavSeverity.DEBUG),
    ("info and above", MavSeverity.INFO),
    ("warnings and errors", MavSeverity.WARNING),
    ("errors", MavSeverity.ERROR),
)


def health_text(status: ConnectionStatus) -> Text:
    """The link health block (pure)."""
    h = status.health
    out = Text()
    out.append("Link ", style="bold")
    out.append(f"{status.port or 'no port'} at {status.baud} baud, {status.link.upper()}")
    if status.hil:
        out.append(" (HIL)")
    out.append(f", session {status.session}\n")
    if status.link == "disconnected":
        out.append("not connected: ctrl+o connects", style="dim")
        return out

    def age(v: float | None) -> str:
        return "never" if v is None else f"{v:.1f} s ago"

    out.append(f"heartbeat {age(h.heartbeat_age_s)}   telemetry {h.telemetry_hz:.1f} Hz, ")
    out.append(f"last {age(h.telemetry_age_s)}\n")
    out.append(f"received {h.rx_msgs_s:.0f} msg/s {h.rx_bytes_s:.0f} B/s   ")
    out.append(f"sent {h.tx_msgs_s:.0f} msg/s {h.tx_bytes_s:.0f} B/s\n")
    out.append(f"loss {h.loss * 100:.2f} %   bad CRC {h.bad_crc}   bad signature ")
    out.append(f"{h.bad_signature}   bytes skipped {h.dropped_bytes}   port reopened ")
    out.append(f"{h.reconnects}x\n")
    ours = "signs" if h.signing_ours else "does not sign"
    theirs = "on" if status.signing else "off"
    out.append(f"signing: the ground station {ours}, the flight computer reports it {theirs}\n")
    out.append(f"FC {status.fc_state or '-'}   {ref_text(status.ref_id)}   faults ")
    out.append(Fault.describe(status.faults), style="bold red" if status.faults else "")
    return out


class MessagesPane(Pane):
    DEFAULT_CSS = """
    MessagesPane #link-health { height: auto; border-bottom: solid $accent; }
    MessagesPane #messages-filter { height: 1; color: $text-muted; }
    MessagesPane RichLog { height: 1fr; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("f", "filter", "Filter"),
        Binding("ctrl+s", "save", "Save log", priority=True),
    ]

    def __init__(self, log: MessageLog, log_dir: Path) -> None:
        super().__init__(id="messages-pane")
        self.log_ = log
        self.log_dir = log_dir
        self.filter_index = 0
        self.drawn = -1
        self.shown_status: ConnectionStatus | None = None
        self.saved: Path | None = None

    def compose(self) -> ComposeResult:
        yield Static("", id="link-health")
        yield Static("", id="messages-filter")
        # min_width 1: wrap at the widget's own width (the default 78 hides the last column
        # under the scrollbar at 80 columns)
        yield RichLog(id="messages-log", wrap=True, markup=False, highlight=False, min_width=1)

    def on_mount(self) -> None:
        self._show_filter()

    def focus_first(self) -> None:
        self.query_one(RichLog).focus()

    def draw(self, status: ConnectionStatus) -> None:
        """Timer: the health block, and the log when it changed."""
        if status != self.shown_status:
            self.shown_status = status
            self.query_one("#link-health", Static).update(health_text(status))
        if self.drawn == self.log_.version:
            return
        self.drawn = self.log_.version
        view = self.query_one(RichLog)
        view.clear()
        at_most = FILTERS[self.filter_index][1]
        for record in self.log_:
            if record.severity <= at_most:
                view.write(record_text(record))

    def _show_filter(self) -> None:
        label = FILTERS[self.filter_index][0]
        self.query_one("#messages-filter", Static).update(
            f"showing {label} (f: filter, ctrl+s: save as text, ctrl+l: the log pane)"
        )

    def action_filter(self) -> None:
        self.filter_index = (self.filter_index + 1) % len(FILTERS)
        self._show_filter()
        self.drawn = -1

    def action_save(self) -> None:
        """The whole log (every severity) as text: ``messages-<time>.txt`` in the log folder."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        path = self.log_dir / time.strftime("messages-%Y%m%d-%H%M%S.txt")
        text = "".join(f"{r.line()}\n" for r in self.log_)
        self.saved = write_atomic(path, text)
        self.report(f"saved {len(self.log_)} records to {self.saved}", source="Messages")
