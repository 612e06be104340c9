"""The B2 ground-station app and its one factory, :func:`make_app`.

The CLI (``b2gs tui``), the Pilot tests and the snapshot tests all build the app with
:func:`make_app`; only the backend differs (the real adapter, or a fake with fixed state for
snapshots). The app holds no protocol logic: panes call the :class:`Backend` from thread
workers and get discrete events as messages; live values (link status, 100 Hz telemetry) are
polled from the backend on a timer at ``refresh_hz``, so the UI never queues per-sample work.

What the app itself owns: the message log (every record of the session) and the notice line
that shows what needs attention now (the words are :mod:`reports`'); the session rule (a new
flight computer resets every pane); confirmations before disconnecting an armed robot; and,
from its base :class:`~groundstation.tui.keygate.KeyGatedApp`, the key gate, which holds keys
typed while the focus moves to a new tab or dialog and replays them there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import cast

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.notifications import SeverityLevel
from textual.widgets import Footer, TabbedContent, TabPane

from groundstation.tui import reports
from groundstation.tui.config import TuiConfig
from groundstation.tui.interface import Backend
from groundstation.tui.keygate import KeyGatedApp
from groundstation.tui.messagelog import MessageLog, NoticeBoard
from groundstation.tui.messages import BackendEvent, PlanSaved
from groundstation.tui.model import (
    Event,
    FaultEvent,
    FcStateEvent,
    LinkEvent,
    ParamEvent,
    StatusTextEvent,
)
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.connect import ConnectScreen, remember_port
from groundstation.tui.screens.flight import FlightPane
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.screens.logs import LogsPane
from groundstation.tui.screens.messages import MessagesPane
from groundstation.tui.screens.pane import Pane, describe
from groundstation.tui.screens.params import ParamsPane
from groundstation.tui.screens.plan import PlanPane
from groundstation.tui.screens.upload import UploadPane
from groundstation.tui.widgets.connection_bar import ConnectionBar
from groundstation.tui.widgets.message_view import LogPane
from groundstation.tui.widgets.notice import NoticeLine
from protocols.wire import MavSeverity

#: (tab id, title, key) of the panes, in tab order.
PANES: tuple[tuple[str, str, str], ...] = (
    ("plan", "Plan", "f2"),
    ("upload", "Upload", "f3"),
    ("params", "Parameters", "f4"),
    ("flight", "Flight", "f5"),
    ("logs", "Logs", "f6"),
    ("messages", "Messages", "f7"),
)
#: Workers whose result (or refusal) quotes the STATUSTEXT the flight computer sends with it.
COMMAND_WORKERS = frozenset(
    {"Arm", "Disarm", "Clear faults", "Upload", "Set parameter", "Load parameters to FC"}
)


class B2App(KeyGatedApp[int]):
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
    Footer { height: 1; }
    """
    BINDINGS = [  # noqa: RUF012  (Textual's declared class attribute)
        # priority: run at once, before the next key of a burst is delivered (a binding that
        # is not waits for the key to bubble up through the focused widgets' queues)
        Binding("f1", "help", "Help", priority=True),
        Binding("question_mark", "help", "Help", show=False),
        *(
            Binding(key, f"show_tab('{tab}')", title, show=False, priority=True)
            for tab, title, key in PANES
        ),
        Binding("ctrl+o", "toggle_connection", "Connect", priority=True),
        Binding("ctrl+r", "toggle_recording", "Record", priority=True),
        Binding("ctrl+l", "toggle_log", "Log", show=False, priority=True),
        Binding("ctrl+q", "quit", "Quit", priority=True, show=False),  # in the help (F1)
    ]

    def __init__(self, config: TuiConfig, backend: Backend) -> None:
        super().__init__()
        self.config = config
        self.backend = backend
        self.refresh_count = 0
        self.message_log = MessageLog()
        self.board = NoticeBoard()
        self.session = 0
        #: every notice shown, as "title: message" (the notice line fades; this does not)
        self.notices: list[str] = []

    # ------------------------------------------------------------------ reporting
    def report(self, text: str, *, severity: int, source: str, notice: bool = True) -> None:
        """Log ``text``; with ``notice``, show it on the notice line too."""
        self.message_log.add(severity, source, text)
        if notice:
            line = f"{source}: {text}" if source else text
            self.notices.append(line)
            posted = self.board.post(line, severity, time.monotonic(), body=text)
            self.notice_line.show(posted)
        self.log_pane.redraw()

    def say(self, report: reports.Report) -> None:
        """Log (and show) what :mod:`groundstation.tui.reports` says about an event."""
        self.report(report.text, severity=report.severity, source=report.source,
                    notice=report.notice)  # fmt: skip

    def notify(
        self,
        message: str,
        *,
        title: str = "",
        severity: SeverityLevel = "information",
        timeout: float | None = None,
        markup: bool = False,
    ) -> None:
        """Every notification goes to the message log and the notice line (no toasts: they
        cover the plots). Markup is never used: messages quote the flight computer and file
        paths, whose brackets are not markup."""
        self.report(
            message, severity=reports.NOTIFY_SEVERITY.get(severity, MavSeverity.INFO), source=title
        )

    def confirm(self, question: str, then: Callable[[], object], yes: str = "Yes") -> None:
        """Ask ``question``; run ``then`` only on yes."""

        def answered(ok: bool | None) -> None:
            if ok:
                then()
            else:
                self.report("cancelled", severity=MavSeverity.INFO, source=question[:40])

        self.push_screen(ConfirmScreen(question, yes), answered)

    # ------------------------------------------------------------------ layout
    def compose(self) -> ComposeResult:
        self.bar = ConnectionBar(self.backend.status(), id="connection-bar")
        self.notice_line = NoticeLine(id="notice-line")
        self.log_pane = LogPane(self.message_log, id="log-pane")
        self.panes: dict[str, Pane] = {
            "plan": PlanPane(self.backend, self.config.plan_dir),
            "upload": UploadPane(self.backend, self.config.plan_dir),
            "params": ParamsPane(self.backend, self.config.plan_dir),
            "flight": FlightPane(self.backend, hil=self.config.hil),
            "logs": LogsPane(self.backend),
            "messages": MessagesPane(self.message_log, self.config.log_dir),
        }
        yield self.bar
        with TabbedContent(initial="plan", id="tabs"):
            for tab, title, key in PANES:
                with TabPane(f"{key.upper()} {title}", id=tab):
                    yield self.panes[tab]
        yield self.log_pane
        yield self.notice_line
        yield Footer(compact=True)

    @property
    def tabs(self) -> TabbedContent:
        return self.screen_stack[0].query_one(TabbedContent)

    def pane(self, tab: str) -> Pane:
        return self.panes[tab]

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

    @property
    def messages_pane(self) -> MessagesPane:
        return cast(MessagesPane, self.panes["messages"])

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
        status = self.backend.status()
        self.bar.show(status)
        self.notice_line.show(self.board.active(time.monotonic()))
        active = self.tabs.active
        if active == "flight":
            self.flight_pane.draw(status)
        elif active == "messages":
            self.messages_pane.draw(status)
        elif active == "logs":
            self.logs_pane.tick()
        elif active == "upload":
            self.upload_pane.show_active(status)

    # ------------------------------------------------------------------ events
    def on_backend_event(self, message: BackendEvent) -> None:
        if not self.is_running:
            return
        event = message.event
        if isinstance(event, LinkEvent):
            self._link_changed(event)
        elif isinstance(event, StatusTextEvent):
            self.say(reports.statustext_report(event, command_running=self.command_running()))
        elif isinstance(event, ParamEvent):
            self.params_pane.confirmed(event.row)
        elif isinstance(event, FcStateEvent):
            self._state_changed(event)
        elif isinstance(event, FaultEvent):
            self.say(reports.fault_report(event))
        self.bar.show(self.backend.status())

    def on_plan_saved(self, message: PlanSaved) -> None:
        """A plan was saved: the Upload screen lists it and has it chosen."""
        self.upload_pane.refresh_tree()
        self.upload_pane.choose(message.path)

    def command_running(self) -> bool:
        """A command whose result quotes the flight computer's STATUSTEXT is in flight."""
        return any(pane.busy & COMMAND_WORKERS for pane in self.panes.values())

    def _link_changed(self, event: LinkEvent) -> None:
        if event.link == "lost":
            self.say(reports.link_report(event))
            self.flight_pane.link_lost()
            return
        if event.session != self.session:
            self.session = event.session
            for pane in self.panes.values():
                pane.reset()
        self.say(reports.link_report(event))
        if event.link in ("connected", "reconnected"):
            self.params_pane.action_fetch()  # what the flight computer holds, as QGC does

    def _state_changed(self, event: FcStateEvent) -> None:
        self.flight_pane.state_changed(event)
        self.say(reports.state_report(event))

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
        self.panes[tab].shown()

    def action_toggle_log(self) -> None:
        self.log_pane.toggle_class("-shown")
        self.log_pane.drawn = -1
        self.log_pane.redraw()

    def action_toggle_connection(self) -> None:
        status = self.backend.status()
        if status.link != "disconnected":
            question = reports.disconnect_question(
                status, hil=self.config.hil, changed=self.params_pane.changed_this_session()
            )
            if question is None:
                self.disconnect_link()
            else:
                self.confirm(question, self.disconnect_link, yes="Disconnect")
            return

        def chosen(result: tuple[str, int] | None) -> None:
            if result is not None:
                self.connect_link(*result)

        if self.config.hil:  # nothing to choose: a fresh b2fc on new ptys
            self.report(
                "starting a fresh HIL flight computer (b2fc, empty flash unless --flash)",
                severity=MavSeverity.INFO,
                source="Link",
            )
            self.connect_link(None, self.config.baud)
            return
        self.push_screen(
            ConnectScreen(
                self.backend,
                self.config.port or status.port,
                self.config.baud,
                self.config.recent_ports_file,
            ),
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
            self.call_from_thread(self.notify, describe(exc), title="Connect failed",
                                  severity="error")  # fmt: skip
            raise
        if port is not None and not self.config.hil:
            self.call_from_thread(self._remember_port, port)
        if self.config.record_on_connect:
            self.backend.start_recording()

    def _remember_port(self, port: str) -> None:
        remember_port(self.config.recent_ports_file, port)

    @work(thread=True, exclusive=True, group="link", exit_on_error=False)
    def disconnect_link(self) -> None:
        self.backend.disconnect()

    @work(thread=True, exclusive=True, group="record", exit_on_error=False)
    def toggle_recording(self) -> None:
        try:
            if self.backend.status().recording is None:
                path = self.backend.start_recording()
                self.call_from_thread(self.notify, f"recording to {path}", title="Recorder")
            else:
                done = self.backend.stop_recording()
                self.call_from_thread(self.notify, f"saved {done}", title="Recorder")
            self.call_from_thread(self.logs_pane.reload)
        except Exception as exc:
            self.call_from_thread(self.notify, describe(exc), title="Recorder", severity="error")
            raise


def make_app(config: TuiConfig, backend: Backend | None = None) -> B2App:
    """Build the app. Without ``backend``, the real adapter over the link, planning, HIL and
    telemetry layers is used."""
    if backend is None:
        # Imported here: the real adapter pulls in the planner (CasADi) and the link layers.
        from groundstation.tui.backend import LinkBackend  # noqa: PLC0415

        backend = LinkBackend(config)
    return B2App(config, backend)
