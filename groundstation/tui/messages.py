"""Textual messages the backend's threads and the workers post to the UI.

``post_message`` is thread-safe, so worker threads and the link's reader thread use it (or
``call_from_thread``) and never touch widgets. Progress messages coalesce: a newer one
replaces an older one still waiting in the queue (:meth:`Message.can_replace`), so a fast
producer (IPOPT iterations, FTP chunks) never makes the UI fall behind.
"""

from __future__ import annotations

from pathlib import Path

from textual.message import Message

from groundstation.tui.model import Event, PlanProgress


class BackendEvent(Message):
    """A discrete event from the backend (link state, STATUSTEXT, PARAM_VALUE, FC state)."""

    def __init__(self, event: Event) -> None:
        super().__init__()
        self.event = event


class PlanProgressed(Message):
    """The planner finished an iteration."""

    def __init__(self, progress: PlanProgress) -> None:
        super().__init__()
        self.progress = progress

    def can_replace(self, message: Message) -> bool:
        return isinstance(message, PlanProgressed)


class UploadProgressed(Message):
    """Bytes of a ``.b2r`` the flight computer has acknowledged so far."""

    def __init__(self, sent: int, total: int) -> None:
        super().__init__()
        self.sent = sent
        self.total = total

    def can_replace(self, message: Message) -> bool:
        return isinstance(message, UploadProgressed)


class PlanSaved(Message):
    """The Plan screen saved a ``.b2r`` (the Upload screen lists and chooses it)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path


class DownloadProgressed(Message):
    """Bytes of an on-board flight log received so far."""

    def __init__(self, flight: int, received: int, total: int) -> None:
        super().__init__()
        self.flight = flight
        self.received = received
        self.total = total

    def can_replace(self, message: Message) -> bool:
        return isinstance(message, DownloadProgressed)
