"""The B2 ground-station app and its one factory, :func:`make_app`.

The CLI (``b2gs tui``), the Pilot tests and the snapshot tests all build the app with
:func:`make_app`; only the backend differs (the real adapter, or a fake with fixed state for
snapshots). The app holds no protocol logic: panes call the :class:`Backend` from thread
workers and get discrete events as messages; live values (link status, 100 Hz telemetry) are
polled from the backend on a timer at ``refresh_hz``, so the UI never queues per-sample work.
"""

from __future__ import annotations

from collections import deque
from typing import cast

from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.notifications import SeverityLevel
from textual.widgets import Footer, TabbedContent, TabPane

from groundstation.tui.config import TuiConfig
from groundstation.tui.messages import BackendEvent
from groundstation.tui.model import (
    Backend,
    Event,
    FcStateEvent,
    LinkEvent,
    ParamEvent,
    StatusTextEvent,
)
from groundstation.tui.screens.connect import ConnectScreen
from groundstation.tui.screens.flight import FlightPane
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.screens.logs import LogsPane
from groundstation.tui.screens.pane import Pane
from groundstation.tui.screens.params import ParamsPane
from groundstation.tui.screens.plan import PlanPane
from groundstation.tui.screens.upload import UploadPane
from groundstation.tui.widgets.connection_bar import ConnectionBar

#: (tab id, title, key) of the panes, in tab order.
PANES: tuple[tuple[str, str, str], ...] = (
    ("plan", "Plan", "f2"),
    ("upload", "Upload", "f3"),
    ("params", "Parameters", "f4"),
    ("flight", "Flight", "f5"),
    ("logs", "Logs", "f6"),
)


def notify_severity(mav_severity: int) -> SeverityLevel:
    """MAV_SEVERITY (0 emergency .. 7 debug) to a notification severity."""
    if mav_severity <= 3:
        return "error"
    return "warning" if mav_severity == 4 else "information"


class B2App(App[int]):
    """The terminal ground station."""

    TITLE = "B2 ground station"
    ENABLE_COMMAND_PALETTE = False
    # The panes focus their own first widget when their tab is shown; a screen-level
    # auto-focus landing late would switch the tab back (modal screens set their own).
    AUTO_FOCUS = None
    CSS = """
    Screen { layout: vertical; }
    TabbedContent { height: 1fr; }
    TabPane { padding: 0 1; }
    .form { width: 32; height: 1fr; }
    .form Input { width: 100%; }
    .form Label { margin-top: 0; }
    .note { color: $text-muted; }
    .result { height: auto; color: $text; }
    Button { min-width: 10; margin: 0 1 0 0; }
    .buttons { height: 1; }
    Checkbox { border: none; height: 1; padding: 0; }
    """
    BINDINGS = [  # noqa: RUF012  (Textual's declared class attribute)
        Binding("f1", "help", "Help"),
        Binding("question_mark", "help", "Help", show=False),
        *(Binding(key, f"show_tab('{tab}')", title, show=False) for tab, title, key in PANES),
        Binding("ctrl+o", "toggle_connection", "Connect"),
        Binding("ctrl+r", "toggle_recording", "Record"),
        Binding("ctrl+q", "quit", "Quit", priority=True),
    ]

    def __init__(self, config: TuiConfig, backend: Backend) -> None:
        super().__init__()
        self.config = config
        self.backend = backend
        self.refresh_count = 0
        #: every notification shown, as "title: message" (toasts expire; this does not)
        self.notices: deque[str] = deque(maxlen=500)

    def notify(
        self,
        message: str,
        *,
        title: str = "",
        severity: SeverityLevel = "information",
        timeout: float | None = None,
        markup: bool = False,
    ) -> None:
        """Show a toast and keep it in :attr:`notices`. Markup is always off: messages quote
        the flight computer and file paths, whose brackets are not markup."""
        self.notices.append(f"{title}: {message}" if title else message)
        super().notify(message, title=title, severity=severity, timeout=timeout, markup=False)

    # ------------------------------------------------------------------ layout
    def compose(self) -> ComposeResult:
        self.bar = ConnectionBar(self.backend.status(), id="connection-bar")
        self.panes: dict[str, Pane] = {
            "plan": PlanPane(self.backend, self.config.plan_dir),
            "upload": UploadPane(self.backend, self.config.plan_dir),
            "params": ParamsPane(self.backend),
            "flight": FlightPane(self.backend, hil=self.config.hil),
            "logs": LogsPane(self.backend),
        }
        yield self.bar
        with TabbedContent(initial="plan", id="tabs"):
            for tab, title, key in PANES:
                with TabPane(f"{key.upper()} {title}", id=tab):
                    yield self.panes[tab]
        yield Footer()

    @property
    def tabs(self) -> TabbedContent:
        return self.screen_stack[0].query_one(TabbedContent)

    @property
    def plan_pane(self) -> PlanPane:
        return cast(PlanPane, self.panes["plan"])

    @property
    def upload_pane(self) -> UploadPane:
        return cast(UploadPane, self.panes["upload"])

    @property
    def params_pane(self) -> ParamsPane:
        return cast(ParamsPane, self.panes["params"])

    @property
    def flight_pane(self) -> FlightPane:
        return cast(FlightPane, self.panes["flight"])

    @property
    def logs_pane(self) -> LogsPane:
        return cast(LogsPane, self.panes["logs"])

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        """Move the focus into the shown pane, so its key bindings apply at once."""
        self.call_after_refresh(self._focus_pane, event.pane.id or "")

    def _focus_pane(self, tab: str) -> None:
        # Only if the tab is still the active one: a stale call would switch back to it.
        pane = self.panes.get(tab)
        if pane is not None and self.tabs.active == tab and self.screen is self.screen_stack[0]:
            pane.focus_first()

    def on_mount(self) -> None:
        self.backend.attach(self._sink)
        self.set_interval(1.0 / self.config.refresh_hz, self.refresh_live)
        if self.config.autoconnect and (self.config.port or self.config.hil):
            self.connect_link(self.config.port, self.config.baud)

    def on_unmount(self) -> None:
        self.backend.close()

    def _sink(self, event: Event) -> None:
        """Called from backend threads: hand the event to the event loop."""
        self.post_message(BackendEvent(event))

    # ------------------------------------------------------------------ live refresh
    def refresh_live(self) -> None:
        """Timer (``refresh_hz``): pull the link status and the telemetry ring, redraw."""
        if not self.is_running:  # shutting down: the widgets are being removed
            return
        self.refresh_count += 1
        self.bar.show(self.backend.status())
        if self.tabs.active == "flight":
            self.flight_pane.draw()

    # ------------------------------------------------------------------ events
    def on_backend_event(self, message: BackendEvent) -> None:
        if not self.is_running:
            return
        event = message.event
        if isinstance(event, LinkEvent):
            if event.link == "lost":
                self.notify(event.detail or "link lost", title="Link lost", severity="error")
            elif event.link == "reconnected":
                self.notify(event.detail or "link back", title="Link reconnected")
        elif isinstance(event, StatusTextEvent):
            if event.severity <= 6:  # MAV_SEVERITY_INFO and more urgent; DEBUG is not shown
                self.notify(
                    event.text, title="Flight computer", severity=notify_severity(event.severity)
                )
        elif isinstance(event, ParamEvent):
            self.params_pane.confirmed(event.row)
        elif isinstance(event, FcStateEvent):
            self.flight_pane.state_changed(event)
        self.bar.show(self.backend.status())

    # ------------------------------------------------------------------ actions
    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())

    def action_show_tab(self, tab: str) -> None:
        if self.tabs.active == tab:
            if self.focused is None:
                self.panes[tab].focus_first()
            return
        # Drop the focus first: a focused widget in the pane being hidden would otherwise
        # pass the focus to its neighbour in the old pane, which switches the tab back.
        self.screen_stack[0].set_focus(None)
        self.tabs.active = tab

    def action_toggle_connection(self) -> None:
        if self.backend.status().link != "disconnected":
            self.disconnect_link()
            return

        def chosen(result: tuple[str, int] | None) -> None:
            if result is not None:
                self.connect_link(*result)

        self.push_screen(
            ConnectScreen(self.config.port or self.backend.status().port, self.config.baud),
            chosen,
        )

    def action_toggle_recording(self) -> None:
        self.toggle_recording()

    # ------------------------------------------------------------------ workers
    @work(thread=True, exclusive=True, group="link", exit_on_error=False)
    def connect_link(self, port: str | None, baud: int) -> None:
        try:
            self.backend.connect(port, baud)
        except Exception as exc:
            self.call_from_thread(self.notify, str(exc), title="Connect failed", severity="error")
            raise
        if self.config.record_on_connect:
            self.backend.start_recording()

    @work(thread=True, exclusive=True, group="link", exit_on_error=False)
    def disconnect_link(self) -> None:
        self.backend.disconnect()

    @work(thread=True, exclusive=True, group="record", exit_on_error=False)
    def toggle_recording(self) -> None:
        try:
            if self.backend.status().recording is None:
                path = self.backend.start_recording()
                self.call_from_thread(self.notify, f"recording to {path}", title="Recorder")
                self.call_from_thread(self.logs_pane.reload)
            else:
                done = self.backend.stop_recording()
                self.call_from_thread(self.notify, f"saved {done}", title="Recorder")
                self.call_from_thread(self.logs_pane.reload)
        except Exception as exc:
            self.call_from_thread(self.notify, str(exc), title="Recorder", severity="error")
            raise


def make_app(config: TuiConfig, backend: Backend | None = None) -> B2App:
    """Build the app. Without ``backend``, the real adapter over the link, planning, HIL and
    telemetry layers is used."""
    if backend is None:
        # Imported here: the real adapter pulls in the planner (CasADi) and the link layers.
        from groundstation.tui.backend import LinkBackend  # noqa: PLC0415

        backend = LinkBackend(config)
    return B2App(config, backend)
