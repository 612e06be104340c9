"""The message log and the notice line's rules, pure (no Textual, no clock of their own).

:class:`MessageLog` keeps every record the ground station saw or did: each STATUSTEXT, each
command's result, refusals, faults (decoded), link changes, with the wall-clock time and a
``MAV_SEVERITY``. A record equal to the one before it (same source, severity and text) is
counted on that record instead of added, so a flood of one message is one line with its count.

:class:`NoticeBoard` decides what the one-line notice shows: only what needs attention now,
each thing once. A notice the same as the one shown (or one that contains it, or is contained
in it, within :data:`MERGE_S`: the flight computer's STATUSTEXT "arm refused: ..." followed by
the command's refusal quoting it) is merged into it rather than shown again. A notice expires
after its severity's lifetime; it stays in the log for good.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, replace

from protocols.wire import MavSeverity

#: How long a notice stays, by severity (s): errors longest.
LIFETIME_S = {MavSeverity.ERROR: 12.0, MavSeverity.WARNING: 9.0}
DEFAULT_LIFETIME_S = 5.0
#: A notice that contains the one shown (or is contained in it) within this time merges.
MERGE_S = 3.0
#: Consecutive equal records within this time are counted on one record.
REPEAT_S = 60.0

SEVERITY_LABEL = {
    MavSeverity.EMERGENCY: "EMERG",
    MavSeverity.ALERT: "ALERT",
    MavSeverity.CRITICAL: "CRIT",
    MavSeverity.ERROR: "ERROR",
    MavSeverity.WARNING: "WARN",
    MavSeverity.NOTICE: "NOTE",
    MavSeverity.INFO: "INFO",
    MavSeverity.DEBUG: "DEBUG",
}


def severity_label(severity: int) -> str:
    try:
        return SEVERITY_LABEL[MavSeverity(severity)]
    except ValueError:
        return f"SEV{severity}"


@dataclass(frozen=True)
class LogRecord:
    """One line of the message log. ``time_s`` is wall-clock (``time.time()``)."""

    time_s: float
    severity: int  # MAV_SEVERITY: 0 emergency .. 7 debug
    source: str  # "FC" (STATUSTEXT), "link", "Arm", "Upload", ... (who said it)
    text: str
    count: int = 1
    last_s: float = 0.0  # time of the last repeat (== time_s for a single record)

    def clock(self) -> str:
        return time.strftime("%H:%M:%S", time.localtime(self.time_s))

    def line(self) -> str:
        """The record as one line of text (the log file's format)."""
        times = f" (x{self.count})" if self.count > 1 else ""
        return (
            f"{self.clock()} {severity_label(self.severity):5s} {self.source}: {self.text}{times}"
        )


class MessageLog:
    """Every record, oldest first, up to ``maxlen``. ``version`` changes with every change, so
    a view redraws only when there is something new."""

    def __init__(self, maxlen: int = 5000) -> None:
        self._records: deque[LogRecord] = deque(maxlen=maxlen)
        self.version = 0

    def add(self, severity: int, source: str, text: str, now: float | None = None) -> LogRecord:
        now = time.time() if now is None else now
        self.version += 1
        last = self._records[-1] if self._records else None
        if (
            last is not None
            and (last.severity, last.source, last.text) == (severity, source, text)
            and now - last.last_s <= REPEAT_S
        ):
            record = replace(last, count=last.count + 1, last_s=now)
            self._records[-1] = record
            return record
        record = LogRecord(now, severity, source, text, 1, now)
        self._records.append(record)
        return record

    def clear(self) -> None:
        self._records.clear()
        self.version += 1

    def __iter__(self) -> Iterator[LogRecord]:
        return iter(tuple(self._records))

    def __len__(self) -> int:
        return len(self._records)

    def tail(self, n: int, at_most: int = MavSeverity.DEBUG) -> list[LogRecord]:
        """The newest ``n`` records of severity ``at_most`` or more urgent, oldest first."""
        out: list[LogRecord] = []
        for record in reversed(self._records):
            if record.severity <= at_most:
                out.append(record)
                if len(out) >= n:
                    break
        out.reverse()
        return out

    def find(self, fragment: str) -> list[LogRecord]:
        return [r for r in self._records if fragment in r.text]


@dataclass(frozen=True)
class Notice:
    text: str  # as shown: "source: what"
    severity: int
    shown_s: float
    expires_s: float
    count: int = 1
    replaced: int = 0  # other notices it replaced while they were still showing
    body: str = ""  # what it says without the source (what merging compares)


class NoticeBoard:
    """What the notice line shows now (see the module docstring)."""

    def __init__(self) -> None:
        self.current: Notice | None = None
        self.posted = 0  # notices posted (merged ones included)

    def post(self, text: str, severity: int, now: float, *, body: str | None = None) -> Notice:
        """Show ``text``; ``body`` (default: ``text``) is what it says without its source,
        which the merge compares: "FC: PreArm: ..." is in "Arm failed: ... PreArm: ..."."""
        self.posted += 1
        body = text if body is None else body
        life = LIFETIME_S.get(MavSeverity(min(max(severity, 0), 7)), DEFAULT_LIFETIME_S)
        if severity < MavSeverity.ERROR:
            life = LIFETIME_S[MavSeverity.ERROR]
        cur = self.active(now)
        if cur is not None:
            if text == cur.text:
                self.current = replace(cur, count=cur.count + 1, expires_s=now + life)
                return self.current
            if now - cur.shown_s <= MERGE_S and (body in cur.body or cur.body in body):
                keep = (text, body) if len(body) >= len(cur.body) else (cur.text, cur.body)
                self.current = Notice(keep[0], min(severity, cur.severity), now, now + life,
                                      cur.count, cur.replaced, keep[1])  # fmt: skip
                return self.current
            self.current = Notice(text, severity, now, now + life, 1, cur.replaced + 1, body)
            return self.current
        self.current = Notice(text, severity, now, now + life, body=body)
        return self.current

    def active(self, now: float) -> Notice | None:
        cur = self.current
        if cur is not None and now >= cur.expires_s:
            self.current = cur = None
        return cur

    def clear(self) -> None:
        self.current = None
