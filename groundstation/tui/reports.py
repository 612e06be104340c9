"""What the app says about the link and the flight computer: the words, severity and source of
a link change, a STATUSTEXT, a state change and a latched fault, what disconnecting now would
throw away, and the notification levels as MAV_SEVERITY.

Pure: the app logs each :class:`Report` (and shows it on the notice line when it is a notice);
here is only what it says.
"""

from __future__ import annotations

from dataclasses import dataclass

from textual.notifications import SeverityLevel

from groundstation.tui.model import (
    ConnectionStatus,
    FaultEvent,
    FcStateEvent,
    LinkEvent,
    StatusTextEvent,
)
from protocols.wire import Fault, MavSeverity

#: A notification's level (``App.notify``) as MAV_SEVERITY (any other: INFO).
NOTIFY_SEVERITY = {"error": MavSeverity.ERROR, "warning": MavSeverity.WARNING}

#: What to do after a flight ends, shown when the flight computer reports it.
NEXT_STEP = "c clears it, then a arms for the next flight"


@dataclass(frozen=True)
class Report:
    """One record for the message log (and, with ``notice``, the notice line)."""

    text: str
    severity: int  # MAV_SEVERITY
    source: str
    notice: bool = True


def notify_severity(mav_severity: int) -> SeverityLevel:
    """MAV_SEVERITY (0 emergency .. 7 debug) to a notification severity."""
    if mav_severity <= MavSeverity.ERROR:
        return "error"
    return "warning" if mav_severity == MavSeverity.WARNING else "information"


def link_report(event: LinkEvent) -> Report:
    if event.link == "lost":
        return Report(event.detail or "link lost", MavSeverity.ERROR, "Link lost")
    text = {
        "connected": "connected",
        "reconnected": "link back: the flight computer may have restarted, so every "
        "screen shows only what it confirms from now on",
        "disconnected": "disconnected",
    }.get(event.link, event.link)
    severity = MavSeverity.WARNING if event.link == "reconnected" else MavSeverity.INFO
    return Report(f"{text} ({event.detail})", severity, "Link")


def statustext_report(event: StatusTextEvent, *, command_running: bool) -> Report:
    """Every STATUSTEXT is logged; only what needs attention is a notice, and not while a
    command runs: its result quotes the STATUSTEXT sent with it (one notice for a refusal, not
    one per line of it and another for the refusal)."""
    notice = event.severity <= MavSeverity.WARNING and not command_running
    return Report(event.text, event.severity, event.source, notice)


def state_report(event: FcStateEvent) -> Report:
    text = f"{event.old or '-'} -> {event.new}"
    if event.new in ("DONE", "ABORT"):
        ended = "flight ended" if event.new == "DONE" else "flight ABORTED"
        severity = MavSeverity.WARNING if event.new == "DONE" else MavSeverity.ERROR
        return Report(f"{ended} ({text}): {NEXT_STEP}", severity, "FC")
    return Report(text, MavSeverity.INFO, "FC state", notice=False)


def fault_report(event: FaultEvent) -> Report:
    raised = event.new & ~event.old
    if raised:
        return Report(
            f"fault {Fault.describe(raised)} latched (faults now "
            f"{Fault.describe(event.new)}, 0x{event.new:02x}); c clears them",
            MavSeverity.ERROR,
            "FC",
        )
    return Report(
        f"faults now {Fault.describe(event.new)} (0x{event.new:02x})",
        MavSeverity.INFO,
        "FC",
        notice=False,
    )


def disconnect_question(status: ConnectionStatus, *, hil: bool, changed: list[str]) -> str | None:
    """What disconnecting now would throw away (None: nothing; disconnect at once).
    ``changed``: the parameters set since the flight computer connected."""
    lost: list[str] = []
    if status.armed:
        lost.append(
            f"The robot is {status.fc_state}: disconnecting leaves it armed with no ground "
            "station to disarm it."
        )
    if hil:
        parts = []
        if status.ref_id:
            parts.append(f"the uploaded plan (table {status.ref_id:08x})")
        if changed:
            parts.append(f"{len(changed)} parameter change(s) ({', '.join(changed[:4])})")
        if parts:
            lost.append(
                "This stops the HIL flight computer (b2fc); the next connect starts a fresh "
                f"one, so {' and '.join(parts)} will be gone."
            )
    return " ".join(lost) + " Disconnect?" if lost else None
