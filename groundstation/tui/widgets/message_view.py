"""Views of the message log: the docked pane (ctrl+l, the newest records) and the rendering
both it and the Messages screen use. Long records wrap; nothing is cut."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from groundstation.tui.messagelog import LogRecord, MessageLog, severity_label
from protocols.wire import MavSeverity


def severity_style(severity: int) -> str:
    if severity <= MavSeverity.ERROR:
        return "bold red"
    if severity == MavSeverity.WARNING:
        return "yellow"
    if severity == MavSeverity.NOTICE:
        return "cyan"
    return "dim" if severity >= MavSeverity.DEBUG else ""


def record_text(record: LogRecord) -> Text:
    out = Text()
    out.append(f"{record.clock()} ", style="dim")
    out.append(f"{severity_label(record.severity):5s} ", style=severity_style(record.severity))
    out.append(f"{record.source}: ", style="bold")
    out.append(record.text)
    if record.count > 1:
        out.append(f" (x{record.count})", style="bold")
    return out


PANE_ROWS = 6


class LogPane(Static):
    """The newest records of the log, newest at the bottom (shown and hidden with ctrl+l)."""

    DEFAULT_CSS = """
    LogPane {
        height: 7; border-top: solid $accent; background: $surface;
        display: none;
    }
    LogPane.-shown { display: block; }
    """

    def __init__(self, log: MessageLog, id: str | None = None) -> None:
        super().__init__("", id=id)
        self.log_ = log
        self.drawn = -1

    def on_resize(self) -> None:
        self.drawn = -1
        self.redraw()

    def redraw(self) -> None:
        """Redraw if the log changed since the last time (cheap when it did not)."""
        if self.drawn == self.log_.version or not self.has_class("-shown"):
            return
        self.drawn = self.log_.version
        if not len(self.log_):
            self.update(Text("no messages yet", style="dim"))
            return
        rows = self.content_size.height or PANE_ROWS  # before its first layout
        width = max(self.content_size.width or self.app.size.width, 20)
        # the newest records that fit, wrapped at this width, newest at the bottom
        shown: list[Text] = []
        used = 0
        for record in reversed(self.log_.tail(rows)):
            text = record_text(record)
            used += len(text.wrap(self.app.console, width))
            if used > rows and shown:
                break
            shown.append(text)
        self.update(Text("\n").join(reversed(shown)))
