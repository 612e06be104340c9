"""Base of the tab panes: blocking backend calls run in thread workers, a worker's failure goes
to the message log and the notice line naming the cause (the UI stays responsive), and every
pane forgets what a previous flight computer confirmed when the session changes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, cast

from textual.containers import Vertical
from textual.worker import Worker, WorkerState

from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError
from protocols.wire import MavSeverity

#: Failures with a message meant for the user; anything else is shown with its type (a bug).
USER_ERRORS = (B2Error, ProtocolError, DialectError, OSError)


def describe(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return text if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__}: {text}"


class Reporter(Protocol):
    """What the app offers its panes (:class:`groundstation.tui.app.B2App`)."""

    def report(self, text: str, *, severity: int, source: str, notice: bool = True) -> None: ...

    def confirm(self, question: str, then: Callable[[], object], yes: str = "Yes") -> None: ...


class Pane(Vertical):
    """A tab's content. Subclasses start work with :meth:`background` and get the result in
    :meth:`worker_done` (on the event loop)."""

    busy: set[str]

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self.busy = set()

    @property
    def reporter(self) -> Reporter:
        return cast(Reporter, self.app)

    def report(
        self,
        text: str,
        severity: int = MavSeverity.INFO,
        *,
        source: str | None = None,
        notice: bool = True,
    ) -> None:
        """Put ``text`` in the message log (and, with ``notice``, on the notice line)."""
        self.reporter.report(text, severity=severity, source=source or "UI", notice=notice)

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
            text = describe(worker.error)
            hint = self.failure_hint(worker.name, worker.error)
            self.report(
                f"{text}{'; ' + hint if hint else ''}",
                MavSeverity.ERROR,
                source=f"{worker.name} failed",
            )
            self.worker_failed(worker.name, worker.error)
        elif event.state == WorkerState.SUCCESS:
            self.worker_done(worker.name, worker.result)

    def focus_first(self) -> None:
        """Focus the pane's main widget (called when its tab is shown)."""
        for widget in self.query("*"):
            if widget.focusable:
                widget.focus()
                return

    def shown(self) -> None:
        """The pane's tab was just shown; override to refresh what may have changed."""

    def reset(self) -> None:
        """A new session (connect, reconnect, disconnect): drop what the flight computer
        confirmed before; override in panes that show confirmed state."""

    def failure_hint(self, name: str, error: BaseException) -> str:
        """What to do next after ``name`` failed (empty: nothing to add)."""
        return ""

    def worker_done(self, name: str, result: Any) -> None:
        """A worker finished; override to show its result."""

    def worker_failed(self, name: str, error: BaseException) -> None:
        """A worker raised (already reported); override to reset the pane's state."""
