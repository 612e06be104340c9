"""Ask for the telemetry port and baud rate: pick one of this machine's serial ports
(``serial.tools.list_ports``) or a recent port, or type any pyserial URL."""

from __future__ import annotations

from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.validation import Function, Integer
from textual.widgets import Input, Label, OptionList, Static
from textual.widgets.option_list import Option

from groundstation.fileio import write_atomic
from groundstation.tui.interface import Backend
from groundstation.tui.model import PortInfo

RECENT_MAX = 8


def recent_ports(path: Path | None) -> list[str]:
    """The ports connected to before, newest first (none when there is no file yet)."""
    if path is None or not path.is_file():
        return []
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    return [p for p in (line.strip() for line in lines) if p][:RECENT_MAX]


def remember_port(path: Path | None, port: str) -> None:
    """Put ``port`` first in the recent ports (kept to RECENT_MAX)."""
    if path is None:
        return
    ports = [port, *(p for p in recent_ports(path) if p != port)][:RECENT_MAX]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, "".join(f"{p}\n" for p in ports))


class ConnectScreen(ModalScreen[tuple[str, int] | None]):
    AUTO_FOCUS = "#connect-port"
    DEFAULT_CSS = """
    ConnectScreen { align: center middle; }
    ConnectScreen > Vertical {
        width: 76; max-width: 100%; height: auto; max-height: 100%;
        border: thick $accent; background: $surface; padding: 0 1;
    }
    ConnectScreen Label, ConnectScreen Static { width: 100%; height: auto; }
    ConnectScreen OptionList { height: auto; max-height: 8; border: none; padding: 0; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]  # noqa: RUF012

    def __init__(
        self, backend: Backend, port: str | None, baud: int, recent_file: Path | None = None
    ) -> None:
        super().__init__()
        self.backend = backend
        self.port = port
        self.baud = baud
        self.recent_file = recent_file
        self.ports: list[PortInfo] = []

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(
                "Telemetry port: a device or any pyserial URL (/dev/ttyACM0, /dev/pts/7, "
                "socket://host:port)"
            )
            yield Input(
                self.port or "",
                id="connect-port",
                validators=[Function(lambda s: bool(s.strip()), "enter a port")],
                compact=True,
            )
            yield Label("Baud")
            yield Input(
                str(self.baud),
                id="connect-baud",
                validators=[Integer(50, 12_000_000)],
                compact=True,
            )
            yield Label("Serial ports and recent ports (Enter picks one):")
            yield OptionList(id="connect-ports", compact=True)
            yield Static("Enter: connect   Tab: to the list   Escape: cancel", classes="note")

    def on_mount(self) -> None:
        self.list_ports()

    @work(thread=True, exclusive=True, exit_on_error=False)
    def list_ports(self) -> None:
        ports = list(self.backend.serial_ports())
        recent = recent_ports(self.recent_file)
        self.app.call_from_thread(self._show_ports, ports, recent)

    def _show_ports(self, ports: list[PortInfo], recent: list[str]) -> None:
        """Recent ports first (newest first), then this machine's other serial ports."""
        listed = {p.device: p for p in ports}
        first = [
            PortInfo(r, f"recent, {listed[r].description}" if r in listed else "recent")
            for r in recent
        ]
        self.ports = first + [p for p in ports if p.device not in recent]
        options = self.query_one(OptionList)
        options.clear_options()
        if not self.ports:
            options.add_option(Option("no serial ports found: type a port or URL", disabled=True))
            return
        options.add_options(Option(f"{p.device}  {p.description}".rstrip()) for p in self.ports)

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        if 0 <= event.option_index < len(self.ports):
            box = self.query_one("#connect-port", Input)
            box.value = self.ports[event.option_index].device
            box.focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        port = self.query_one("#connect-port", Input)
        baud = self.query_one("#connect-baud", Input)
        for widget in (port, baud):
            result = widget.validate(widget.value)
            if result is not None and not result.is_valid:
                self.notify("; ".join(result.failure_descriptions), severity="error")
                widget.focus()
                return
        self.dismiss((port.value.strip(), int(baud.value)))

    def action_cancel(self) -> None:
        self.dismiss(None)
