"""Ask for the telemetry port (a pyserial URL) and baud rate."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.validation import Function, Integer
from textual.widgets import Input, Label


class ConnectScreen(ModalScreen[tuple[str, int] | None]):
    AUTO_FOCUS = "Input"
    DEFAULT_CSS = """
    ConnectScreen { align: center middle; }
    ConnectScreen > Vertical {
        width: 64; height: auto; border: thick $accent; background: $surface; padding: 0 1;
    }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]  # noqa: RUF012

    def __init__(self, port: str | None, baud: int) -> None:
        super().__init__()
        self.port = port
        self.baud = baud

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label("Telemetry port (pyserial URL: /dev/ttyACM0, /dev/pts/7, socket://...)")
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
            yield Label("Enter: connect   Escape: cancel", classes="note")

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
