"""Commands with acknowledgement (https://mavlink.io/en/services/command.html), sans-I/O.

COMMAND_LONG is re-sent when no COMMAND_ACK arrives within the timeout, at most 3 times,
with ``confirmation`` counting the re-sends. ``MAV_RESULT_IN_PROGRESS`` stops the re-sends
and waits (longer) for the final ACK. A refusal (DENIED, FAILED, ...) raises
:class:`~groundstation.errors.CommandRefused` quoting the STATUSTEXT the flight computer
sent with it, which names the cause.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link.events import MessageEvent
from groundstation.link.messages import CommandAck, CommandLong, StatusText
from groundstation.link.service import Outgoing, Service, due
from protocols.wire import FC_COMPID, FC_SYSID, GCS_SYSID, B2Command, MavCmd, MavResult


@dataclass(frozen=True, slots=True)
class CommandResult:
    command: int
    result: MavResult
    progress: int
    result_param2: int
    attempts: int
    status_texts: tuple[str, ...]


def command_name(command: int) -> str:
    """The command's name without ``MAV_CMD_`` (``COMPONENT_ARM_DISARM``,
    ``B2_ACTIVATE_REFERENCE``), or its number when this ground station does not know it."""
    if command in MavCmd.__members__.values():
        return MavCmd(command).name
    if command in B2Command.__members__.values():
        return "B2_" + B2Command(command).name
    return str(command)


class CommandService(Service[CommandResult]):
    """Send one COMMAND_LONG and wait for its final COMMAND_ACK."""

    def __init__(
        self,
        command: int,
        params: tuple[float, ...] = (),
        *,
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
        timeout_s: float = 1.0,
        retries: int = 3,
        in_progress_timeout_s: float = 5.0,
        status_grace_s: float = 0.25,
        my_sysid: int = GCS_SYSID,
    ) -> None:
        if len(params) > 7:
            raise ValueError("COMMAND_LONG has 7 parameters")
        self.command = command
        self.params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        self.target = target
        self.timeout = timeout_s
        self.retries = retries
        self.in_progress_timeout = in_progress_timeout_s
        self.status_grace = status_grace_s
        self.my_sysid = my_sysid
        self.done = False
        self.deadline = None
        self.attempts = 0
        self._texts: list[str] = []
        self._chunked: dict[int, int] = {}  # STATUSTEXT chunk id -> its text in _texts
        self._final: CommandAck | None = None
        self._in_progress = False
        self._error: Exception | None = None

    def _send(self, now: float) -> Outgoing:
        msg = CommandLong(self.target[0], self.target[1], self.command, self.attempts, *self.params)
        self.attempts += 1
        self.deadline = now + self.timeout
        return [msg]

    def start(self, now: float) -> Outgoing:
        return self._send(now)

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        if self.done or (event.sysid, event.compid) != self.target:
            return []
        msg = event.message
        if isinstance(msg, StatusText):
            k = self._chunked.get(msg.id) if msg.id else None
            if k is None:
                self._texts.append(msg.text)
                if msg.id:
                    self._chunked[msg.id] = len(self._texts) - 1
            else:  # a MAVLink 2 STATUSTEXT chunk: the same text goes on
                self._texts[k] += msg.text
            if self._final is not None:
                self._finish()
            return []
        if not isinstance(msg, CommandAck) or msg.command != self.command:
            return []
        if msg.target_system not in (0, self.my_sysid):
            return []
        result = _result(msg.result)
        if result is MavResult.IN_PROGRESS:
            self._in_progress = True
            self.deadline = now + self.in_progress_timeout
            return []
        self._final = msg
        if result is MavResult.ACCEPTED or self._texts:
            self._finish()
        else:
            self.deadline = now + self.status_grace  # the cause may follow the ACK
        return []

    def _finish(self) -> None:
        assert self._final is not None
        self.done = True
        self.deadline = None
        result = _result(self._final.result)
        if result is not MavResult.ACCEPTED:
            cause = "; ".join(self._texts) or "no reason given"
            self._error = CommandRefused(
                f"flight computer refused {command_name(self.command)} ({result.name}): {cause}"
            )

    def poll(self, now: float) -> Outgoing:
        if self.done or self.deadline is None or not due(now, self.deadline):
            return []
        if self._final is not None:
            self._finish()
            return []
        if self._in_progress:
            self._error = LinkTimeout(
                f"{command_name(self.command)} reported IN_PROGRESS but never finished "
                f"within {self.in_progress_timeout:g} s"
            )
            self.done = True
            self.deadline = None
            return []
        if self.attempts > self.retries:
            self._error = LinkTimeout(
                f"no COMMAND_ACK for {command_name(self.command)} after {self.retries} "
                f"retries: is the flight computer answering (signing key right)?"
            )
            self.done = True
            self.deadline = None
            return []
        return self._send(now)

    def result(self) -> CommandResult:
        if self._error is not None:
            raise self._error
        assert self._final is not None
        return CommandResult(
            self.command,
            _result(self._final.result),
            self._final.progress,
            self._final.result_param2,
            self.attempts,
            tuple(self._texts),
        )


def _result(value: int) -> MavResult:
    try:
        return MavResult(value)
    except ValueError:
        return MavResult.FAILED


def arm(armed: bool = True, *, timeout_s: float = 1.0, retries: int = 3) -> CommandService:
    """``MAV_CMD_COMPONENT_ARM_DISARM(1)`` to arm, ``(0)`` to disarm."""
    return CommandService(
        MavCmd.COMPONENT_ARM_DISARM,
        (1.0 if armed else 0.0,),
        timeout_s=timeout_s,
        retries=retries,
    )


def activate_reference(
    identity: int, *, timeout_s: float = 1.0, retries: int = 3
) -> CommandService:
    """``MAV_CMD_B2_ACTIVATE_REFERENCE(id & 0xFFFF, id >> 16)``: activate the staged table
    if its identity (``protocols.b2r.identity``) is ``identity``."""
    return CommandService(
        B2Command.ACTIVATE_REFERENCE,
        (float(identity & 0xFFFF), float(identity >> 16)),
        timeout_s=timeout_s,
        retries=retries,
    )
