"""A pane's status line: what the pane knows now, and the latest result with its time.

A result (an error above all) is true when it happens and stale minutes later, so it is shown
with its time and falls back to the pane's own summary after :data:`RESULT_S` seconds (the
message log keeps it). A reset (a new flight computer) clears it at once.
"""

from __future__ import annotations

import time

from rich.text import Text
from textual.timer import Timer
from textual.widgets import Static

RESULT_S = 30.0
_STYLE = {"error": "bold red", "warning": "yellow", "information": ""}


class StatusLine(Static):
    DEFAULT_CSS = """
    StatusLine { height: auto; }
    """

    def __init__(self, base: str = "", id: str | None = None) -> None:
        super().__init__(base, id=id, markup=False)
        self.base = base
        self.result: str | None = None
        self._timer: Timer | None = None

    @property
    def text(self) -> str:
        return self.result if self.result is not None else self.base

    def set_base(self, text: str) -> None:
        """The pane's summary, shown whenever no recent result is."""
        self.base = text
        if self.result is None:
            self.update(Text(text))

    def say(self, text: str, severity: str = "information", *, lasting: bool = False) -> None:
        """Show ``text`` with its time; it gives way to the summary after RESULT_S unless
        ``lasting`` (a step in progress, which its own result replaces)."""
        stamp = time.strftime("%H:%M:%S")
        self.result = f"{stamp} {text}"
        self.update(Text(self.result, style=_STYLE.get(severity, "")))
        if self._timer is not None:
            self._timer.stop()
            self._timer = None
        if not lasting:
            self._timer = self.set_timer(RESULT_S, self.clear_result)

    def clear_result(self) -> None:
        self.result = None
        if self._timer is not None:
            self._timer.stop()
            self._timer = None
        self.update(Text(self.base))
