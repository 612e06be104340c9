"""Services of the flight computer on the telemetry link: FTP, parameters, commands, telemetry.

Each service is sans-I/O: it takes decoded frames (``firmware_emulator.mavlink.Frame``) and
returns :class:`Out` records (a message name, its fields, whether it is a priority reply);
the firmware's main loop packs them and queues them on the telemetry UART.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from protocols.wire import MavSeverity

# Old names of the severities, still imported by services/params.py (use MavSeverity).
SEV_ERROR = MavSeverity.ERROR
SEV_WARNING = MavSeverity.WARNING

STATUSTEXT_MAX = 50


@dataclass(frozen=True, slots=True)
class Out:
    """One message to send: ``priority`` replies go before telemetry in the TX queue."""

    name: str
    fields: dict[str, Any]
    priority: bool = True


_chunk_id = [0]


class Refused(Exception):
    """A request a service refuses for the cause in its message: the dispatch guard answers
    and counts it like a flash failure, without a traceback (``firmware_emulator.dispatch``)."""


def statustext(severity: MavSeverity, text: str) -> Out:
    """A STATUSTEXT event of at most 50 bytes of UTF-8 (longer: see :func:`statustexts`).
    Cut in bytes, not characters: a name with non-ASCII bytes (decoded with U+FFFD, three
    bytes each) must not overflow ``char[50]``."""
    raw = text.encode("utf-8", "replace")[:STATUSTEXT_MAX]
    return Out("STATUSTEXT", {"severity": severity, "text": raw})


def statustexts(severity: MavSeverity, text: str) -> list[Out]:
    """A STATUSTEXT event of any length, chunked as MAVLink 2 has it.

    Up to 50 characters: one frame with ``id`` 0. Longer: frames sharing a non-zero ``id``
    with ``chunk_seq`` 0, 1, ...; the last chunk is shorter than 50 bytes (an empty chunk
    follows when the text is a multiple of 50), which tells the receiver it is complete.
    """
    raw = text.encode("utf-8", "replace")
    if len(raw) <= STATUSTEXT_MAX:
        return [Out("STATUSTEXT", {"severity": severity, "text": raw})]
    _chunk_id[0] = _chunk_id[0] % 0xFFFF + 1
    chunks = [raw[i : i + STATUSTEXT_MAX] for i in range(0, len(raw), STATUSTEXT_MAX)]
    if len(chunks[-1]) == STATUSTEXT_MAX:
        chunks.append(b"")
    return [
        Out(
            "STATUSTEXT",
            {"severity": severity, "text": c, "id": _chunk_id[0], "chunk_seq": k},
        )
        for k, c in enumerate(chunks)
    ]
