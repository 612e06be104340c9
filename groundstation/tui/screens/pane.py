"""Base of the tab panes: blocking backend calls run in thread workers, and a worker's
failure becomes a notification naming the cause (the UI stays responsive)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from textual.containers import Vertical
from textual.worker import Worker, WorkerState

from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError

#: Failures with a message meant for the user; anything else is shown with its type (a bug).
USER_ERRORS = (B2Error, ProtocolError, DialectError, OSError)


def describe(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return text if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__}: {text}"


class Pane(Vertical):
    """A tab's content. Subclasses start work with :meth:`background` and get the result in
    :meth:`worker_done` (on the event loop)."""

    busy: set[str]

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self.busy = set()

    def background(self, name: str, fn: Callable[..., Any], *args: Any) -> Worker[Any]:
        """Run ``fn(*args)`` in a thread worker named ``name`` (one at a time per name)."""
        self.busy.add(name)
        return self.run_worker(
            lambda: fn(*args),
            name=name,
            group=name,
            thread=True,
            exclusive=True,
            exit_on_error=False,
        )

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        worker = event.worker
        if event.state in (WorkerState.SUCCESS, WorkerState.ERROR, WorkerState.CANCELLED):
            self.busy.discard(worker.name)
        if event.state == WorkerState.ERROR and worker.error is not None:
            self.worker_failed(worker.name, worker.error)
            self.notify(describe(worker.error), title=f"{worker.name} failed", severity="error")
        elif event.state == WorkerState.SUCCESS:
            self.worker_done(worker.name, worker.result)

    def focus_first(self) -> None:
        """Focus the pane's main widget (called when its tab is shown)."""
        for widget in self.query("*"):
            if widget.focusable:
                widget.focus()
                return

    def worker_done(self, name: str, result: Any) -> None:
        """A worker finished; override to show its result."""

    def worker_failed(self, name: str, error: BaseException) -> None:
        """A worker raised (already notified); override to reset the pane's state."""
