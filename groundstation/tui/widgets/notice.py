"""The notice line: one line above the footer, for what needs attention now.

It takes the place of Textual's toasts, which stack over the right half of the screen, where
the plots draw their newest samples (and at 80x24 over the connection bar). The line is part
of the layout, so it covers nothing; what it says comes from :class:`NoticeBoard` (merged,
deduplicated, expiring) and every notice is also in the message log.
"""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from groundstation.tui.messagelog import Notice
from protocols.wire import MavSeverity

_STYLE = {
    MavSeverity.ERROR: "bold white on dark_red",
    MavSeverity.WARNING: "bold black on dark_orange",
}


def render_notice(notice: Notice | None) -> Text:
    out = Text(no_wrap=True, overflow="ellipsis")
    if notice is None:
        return out
    style = "bold white on dark_red" if notice.severity < MavSeverity.ERROR else None
    style = style or _STYLE.get(MavSeverity(notice.severity), "white on dark_green")
    out.append(f" {notice.text} ", style=style)
    if notice.count > 1:
        out.append(f" x{notice.count}", style="bold")
    if notice.replaced:
        out.append(f"  (+{notice.replaced} in the log: ctrl+l)", style="dim")
    return out


class NoticeLine(Static):
    DEFAULT_CSS = """
    NoticeLine { height: 1; background: $panel; }
    """

    def __init__(self, id: str | None = None) -> None:
        super().__init__("", id=id)
        self.notice: Notice | None = None

    def show(self, notice: Notice | None) -> None:
        if notice != self.notice:
            self.notice = notice
            self.update(render_notice(notice))
