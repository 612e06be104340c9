"""The always-visible connection bar, two lines.

1. port and baud, the link state, HIL, the flight computer's state (marked stale while the
   link is LOST), the active reference's identity (``B2_FC_STATUS.ref_id``), signing and the
   recorder;
2. link health: latched faults (decoded), heartbeat age, telemetry rate, messages and bytes
   per second each way, packet loss, bad CRCs and signatures.
"""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from groundstation.tui.model import ConnectionStatus, LinkHealth
from protocols.wire import Fault

_LINK_STYLE = {
    "disconnected": "bold white on grey37",
    "connecting": "bold black on yellow",
    "connected": "bold white on dark_green",
    "reconnected": "bold white on dark_green",
    "lost": "bold white on red",
}
_SHORT = {"REFERENCE_LOADED": "REF LOADED"}
#: the HIL robot's whereabouts (ConnectionStatus.robot), short
_ROBOT = {
    "held": "in hand",
    "throw": "throw",
    "free": "in air",
    "landed": "landed",
    "stopped": "no plant",
}
_STATE_STYLE = {
    "ARMED": "bold black on yellow",
    "FLYING": "bold white on blue",
    "ABORT": "bold white on red",
    "DONE": "bold white on dark_cyan",
}
PORT_MAX = 24


def ref_text(ref_id: int) -> str:
    return f"ref {ref_id:08x}" if ref_id else "no ref"


def _rate(per_s: float) -> str:
    if per_s >= 10_000:
        return f"{per_s / 1000:.0f}k"
    if per_s >= 1000:
        return f"{per_s / 1000:.1f}k"
    return f"{per_s:.0f}"


def _age(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds:.1f}s"


def render_health(status: ConnectionStatus, width: int = 80) -> Text:
    """Line 2 of the bar (pure). When everything does not fit in ``width``, the message
    rates go first (the Messages screen has them all), then the telemetry rate."""
    for detail in (2, 1, 0):
        out = _health(status, detail)
        if out.cell_len <= width:
            return out
    return out


def _health(status: ConnectionStatus, detail: int) -> Text:
    out = Text(no_wrap=True, overflow="ellipsis")
    if status.faults:
        out.append(f" faults {Fault.describe(status.faults)} ", style="bold white on red")
    if status.link == "disconnected":
        out.append(" no link: ctrl+o connects", style="dim")
        return out
    h: LinkHealth = status.health
    stale = h.heartbeat_age_s is not None and h.heartbeat_age_s > 3.0
    out.append(f" hb {_age(h.heartbeat_age_s)}", style="bold red" if stale else "")
    if detail >= 1:
        out.append(f"  tel {h.telemetry_hz:.0f}Hz")
    rx = f"{_rate(h.rx_msgs_s)}/s " if detail >= 2 else ""
    tx = f"{_rate(h.tx_msgs_s)}/s " if detail >= 2 else ""
    out.append(f"  rx {rx}{_rate(h.rx_bytes_s)}B/s")
    out.append(f"  tx {tx}{_rate(h.tx_bytes_s)}B/s")
    loss = h.loss * 100.0
    out.append(f"  loss {loss:.1f}%", style="bold red" if loss >= 5.0 else "")
    out.append(f"  crc {h.bad_crc}", style="bold red" if h.bad_crc else "")
    if h.bad_signature:
        out.append(f"  badsig {h.bad_signature}", style="bold red")
    if h.reconnects:
        out.append(f"  reopened {h.reconnects}x", style="yellow")
    return out


def render_status(status: ConnectionStatus, width: int = 80) -> Text:
    """The bar's two lines for ``status`` at ``width`` columns (pure: tested without an
    app)."""
    out = Text(no_wrap=True, overflow="ellipsis")
    port = status.port or "no port"
    if len(port) > PORT_MAX:
        port = "…" + port[-(PORT_MAX - 1) :]
    out.append(f" {port}@{status.baud} ")
    out.append(f" {status.link.upper()} ", style=_LINK_STYLE[status.link])
    if status.hil:
        out.append(" HIL ", style="bold black on magenta")
        if status.robot is not None:
            out.append(f" {_ROBOT.get(status.robot, status.robot)}")
    out.append(" FC")
    state = _SHORT.get(status.fc_state or "-", status.fc_state or "-")
    if status.link == "lost" and status.fc_state:
        out.append(f" {state}? ", style="bold yellow on grey23")  # last known, not confirmed
    else:
        out.append(f" {state} ", style=_STATE_STYLE.get(state, "bold"))
    if status.fc_state is not None:
        out.append(f" {ref_text(status.ref_id)} ", style="bold cyan" if status.ref_id else "dim")
    if status.signing:
        out.append(" SIGNED ", style="bold green")
    else:
        out.append(" unsigned ", style="dim")
    if status.recording is not None:
        out.append(" ● REC ", style="bold red")
    else:
        out.append(" rec off ", style="dim")
    out.append("\n")
    out.append_text(render_health(status, width))
    return out


class ConnectionBar(Static):
    DEFAULT_CSS = """
    ConnectionBar { height: 2; background: $panel; }
    """

    def __init__(self, status: ConnectionStatus, id: str | None = None) -> None:
        super().__init__(render_status(status), id=id)
        self.status = status
        self.width = 80

    def show(self, status: ConnectionStatus) -> None:
        width = self.size.width or 80
        if status != self.status or width != self.width:
            self.status, self.width = status, width
            self.update(render_status(status, width))
