"""The dispatch guard: nothing a frame makes a handler do, and nothing the flash does, ends
the flight computer.

Every received frame's handler runs under :meth:`Guard.frame`, every flash task that no frame
asked for (the signing timestamp's periodic save, the save before a reboot, boot's loads)
under :meth:`Guard.task`. What a handler returns is packed inside the guard, so a reply the
codec cannot carry is that handler's failure too, and nothing half-answered goes out.

A failure is answered to the sender the way its protocol expects, and counted:

==========================  ==========================================================
request                     answer
==========================  ==========================================================
FILE_TRANSFER_PROTOCOL      FTP NAK built from the request (seq + 1, its session and
                            opcode): ``FailErrno`` + errno for a flash error, else ``Fail``
COMMAND_LONG, COMMAND_INT   COMMAND_ACK ``MAV_RESULT_FAILED``
anything else               (the STATUSTEXT below only)
==========================  ==========================================================

plus a STATUSTEXT naming the request and the cause. A *known refusal* (``OSError``: the
flash said no; :class:`~firmware_emulator.services.Refused`: a service said why) is counted in
:attr:`GuardCounters.refused` and logged as one warning line; anything else is a bug, counted
in :attr:`GuardCounters.failed` and logged with its traceback (stderr under ``b2fc``). The
log takes the 1st, 2nd, 4th, 8th, ... of each request name and kind, with the count so far,
so a peer repeating a refused request at the line rate cannot flood it. Either way the loop
goes on: the control tick is never inside the guard, so a failing service never
stops a flight. An ``OSError`` also calls ``on_flash_error`` (the firmware latches
``Fault.FLASH``).
"""

from __future__ import annotations

import errno as errno_mod
import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from firmware_emulator.mavlink import Frame
from firmware_emulator.services import Out, Refused, statustexts
from firmware_emulator.services.commands import command_ack
from protocols.ftp import FtpError, FtpOpcode, FtpPayload
from protocols.wire import MavResult, MavSeverity

LOG = logging.getLogger("firmware_emulator")
FTP_PAYLOAD_LEN = 251
_KNOWN = (OSError, Refused)


@dataclass
class GuardCounters:
    """Failures by request name (or task): known refusals, and unexpected ones (bugs)."""

    refused: Counter[str] = field(default_factory=Counter)
    failed: Counter[str] = field(default_factory=Counter)


def cause_of(exc: BaseException, flash_root: Path | None = None) -> str:
    """One line naming why: ``flash: No space left on device (/params.bin)`` (a host path
    under ``flash_root`` shown as the firmware's path), a refusal's own text, or the type of
    an unexpected exception."""
    if isinstance(exc, OSError):
        name = str(exc.filename) if exc.filename else ""
        if flash_root is not None and name.startswith(f"{flash_root}/"):
            name = name[len(str(flash_root)) :]
        where = f" ({name})" if name else ""
        return f"flash: {exc.strerror or errno_mod.errorcode.get(exc.errno or 0, exc)}{where}"
    if isinstance(exc, Refused):
        return str(exc)
    return f"internal error ({type(exc).__name__})"


def failure_answer(frame: Frame, exc: BaseException, cause: str) -> list[Out]:
    """What the sender of ``frame`` is told when its handler raised ``exc``."""
    f = frame.fields
    to = {"target_system": frame.sysid, "target_component": frame.compid}
    outs = statustexts(MavSeverity.ERROR, f"{frame.name} refused: {cause}")
    if frame.name == "FILE_TRANSFER_PROTOCOL":
        req = FtpPayload.decode(bytes(f["payload"]))
        err = exc.errno if isinstance(exc, OSError) else None
        if err is not None and 0 < err < 256:
            data = bytes((FtpError.FAIL_ERRNO, err))
        else:
            data = bytes((FtpError.FAIL,))
        nak = FtpPayload(
            req.seq + 1, req.session, FtpOpcode.NAK, len(data), req_opcode=req.opcode, data=data
        )
        payload = nak.encode().ljust(FTP_PAYLOAD_LEN, b"\0")
        outs.insert(
            0, Out("FILE_TRANSFER_PROTOCOL", {"target_network": 0, **to, "payload": payload})
        )
    elif frame.name in ("COMMAND_LONG", "COMMAND_INT"):
        outs.insert(0, command_ack(f["command"], MavResult.FAILED, frame.sysid, frame.compid))
    return outs


class Guard:
    """Runs handlers and tasks so that their failures are answered, counted and logged."""

    def __init__(
        self,
        send: Callable[[list[Out]], None],
        on_flash_error: Callable[[], None],
        *,
        flash_root: Path | None = None,
        log: logging.Logger = LOG,
    ) -> None:
        self._send = send
        self._on_flash_error = on_flash_error
        self.flash_root = flash_root
        self.log = log
        self.counters = GuardCounters()

    def frame(self, frame: Frame, handler: Callable[[Frame], list[Out]]) -> None:
        """Run ``handler(frame)`` and send what it returns, or the failure answer."""
        try:
            self._send(handler(frame))
        except Exception as exc:  # the guard: every failure is answered
            who = f"{frame.name} from {frame.sysid}/{frame.compid}"
            self._send(failure_answer(frame, exc, self._count(frame.name, who, exc)))

    def task(self, what: str, fn: Callable[[], list[Out] | None]) -> None:
        """Run a task nobody asked for over the link, and send what it returns; a failure is
        told in a STATUSTEXT ``WHAT failed: cause``."""
        try:
            self._send(fn() or [])
        except Exception as exc:  # the guard
            cause = self._count(what, what, exc)
            self._send(statustexts(MavSeverity.ERROR, f"{what} failed: {cause}"))

    def _count(self, key: str, who: str, exc: Exception) -> str:
        """Count and log a failure; returns its cause."""
        cause = cause_of(exc, self.flash_root)
        if isinstance(exc, OSError):
            self._on_flash_error()
        known = isinstance(exc, _KNOWN)
        counter = self.counters.refused if known else self.counters.failed
        counter[key] += 1
        n = counter[key]
        if n & (n - 1):
            return cause  # logged on the 1st, 2nd, 4th, 8th, ... only
        so_far = f" ({n} so far)" if n > 1 else ""
        if known:
            self.log.warning("%s refused: %s%s", who, cause, so_far)
        else:
            self.log.error("%s failed%s", who, so_far, exc_info=exc)
        return cause
