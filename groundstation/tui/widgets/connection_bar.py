"""The always-visible connection bar: port and baud, link state, packet loss, flight-computer
state, signing and recording (the file being recorded is named on the Logs screen)."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from groundstation.tui.model import ConnectionStatus

_LINK_STYLE = {
    "disconnected": "bold white on grey37",
    "connecting": "bold black on yellow",
    "connected": "bold white on dark_green",
    "reconnected": "bold white on dark_green",
    "lost": "bold white on red",
}
_SHORT = {"REFERENCE_LOADED": "REF LOADED"}
_STATE_STYLE = {
    "ARMED": "bold black on yellow",
    "FLYING": "bold white on blue",
    "ABORT": "bold white on red",
    "DONE": "bold white on dark_cyan",
}


def render_status(status: ConnectionStatus) -> Text:
    """The bar's text for ``status`` (pure: tested without an app)."""
    out = Text(overflow="fold")
    port = status.port or "no port"
    out.append(f" {port}@{status.baud} ")
    out.append(f" {status.link.upper()} ", style=_LINK_STYLE[status.link])
    if status.hil:
        out.append(" HIL ", style="bold black on magenta")
    loss = status.packet_loss * 100.0
    out.append(f" loss {loss:.1f}% ", style="red" if loss >= 5.0 else "")
    state = _SHORT.get(status.fc_state or "-", status.fc_state or "-")
    out.append(" FC")
    out.append(f" {state} ", style=_STATE_STYLE.get(state, "bold"))
    if status.faults:
        out.append(f" faults 0x{status.faults:02x} ", style="bold red")
    if status.signing:
        out.append(" SIGNED ", style="bold green")
    else:
        out.append(" unsigned ", style="dim")
    if status.recording is not None:
        out.append(" ● REC ", style="bold red")
    else:
        out.append(" rec off ", style="dim")
    return out


class ConnectionBar(Static):
    DEFAULT_CSS = """
    ConnectionBar { dock: top; height: auto; max-height: 2; background: $panel; }
    """

    def __init__(self, status: ConnectionStatus, id: str | None = None) -> None:
        super().__init__(render_status(status), id=id)
        self.status = status

    def show(self, status: ConnectionStatus) -> None:
        if status != self.status:
            self.status = status
            self.update(render_status(status))
