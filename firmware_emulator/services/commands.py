"""COMMAND_LONG -> COMMAND_ACK, and SETUP_SIGNING.

=====================================  =====================================================
command                                result
=====================================  =====================================================
COMPONENT_ARM_DISARM (400)             param1 1: arm, 0: disarm. Handed to the control core
                                       as a request; the ACK follows the next control tick:
                                       ACCEPTED when the state machine went ARMED (or left
                                       it), DENIED with one STATUSTEXT per failed pre-arm
                                       check. Disarm when not armed: ACCEPTED (nothing to do)
B2_ACTIVATE_REFERENCE (45300)          ACCEPTED, or DENIED + STATUSTEXT naming the cause
                                       (also while ARMED/FLYING); see services/refstore.py
B2_CLEAR_FAULTS (45301)                ACCEPTED (request to the core, board faults cleared);
                                       DENIED while ARMED/FLYING
PREFLIGHT_REBOOT_SHUTDOWN (246)        param1 1: ACCEPTED, then reboot (re-init from flash);
                                       param1 0: ACCEPTED, nothing; other: UNSUPPORTED;
                                       DENIED while ARMED/FLYING
SET_MESSAGE_INTERVAL (511)             param1 message id, param2 us (-1 off, 0 default);
                                       DENIED for a message the firmware does not stream
REQUEST_MESSAGE (512)                  param1 message id; sent once; DENIED if unknown
REQUEST_AUTOPILOT_CAPABILITIES (520)   AUTOPILOT_VERSION (capabilities: MAVLINK2, FTP,
                                       PARAM_ENCODE_C_CAST)
any other                              UNSUPPORTED
=====================================  =====================================================

Retries: a COMMAND_LONG with ``confirmation > 0`` whose command, params and sender equal the
previous one's is answered with the previous ACK again, without acting twice. A retry of an
arm/disarm still waiting for its tick is ignored (its ACK is coming).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from firmware_emulator.mavlink import Frame
from firmware_emulator.services import Out, statustext, statustexts
from firmware_emulator.services.telemetry import AUTOPILOT_VERSION
from protocols.wire import B2Command, FcState, MavCmd, MavResult, MavSeverity

ACCEPTED, DENIED, UNSUPPORTED = MavResult.ACCEPTED, MavResult.DENIED, MavResult.UNSUPPORTED
ERROR = MavSeverity.ERROR
_BUSY = (FcState.ARMED, FcState.FLYING)


class CommandTarget(Protocol):
    """What the commands act on (the firmware implements it)."""

    def fc_state(self) -> int: ...
    def request_arm(self, arm: bool) -> None: ...
    def request_clear(self) -> None: ...
    def activate_reference(self, identity: int) -> str | None: ...
    def schedule_reboot(self) -> None: ...
    def set_message_interval(self, msgid: int, interval_us: int) -> bool: ...
    def request_message(self, msgid: int) -> bool: ...


@dataclass
class CommandCounters:
    received: int = 0
    retries_answered: int = 0
    unsupported: int = 0


@dataclass
class CommandService:
    target: CommandTarget
    counters: CommandCounters = field(default_factory=CommandCounters)
    _last_key: tuple[object, ...] | None = None
    _last_ack: list[Out] = field(default_factory=list)
    _pending: tuple[tuple[object, ...], int, int, int] | None = None  # key, cmd, sysid, compid

    def handle(self, frame: Frame) -> list[Out]:
        f = frame.fields
        cmd = f["command"]
        params = tuple(f[f"param{i}"] for i in range(1, 8))
        key = (cmd, params, frame.sysid, frame.compid)
        self.counters.received += 1
        if f["confirmation"] > 0:
            if self._pending is not None and self._pending[0] == key:
                self.counters.retries_answered += 1
                return []
            if key == self._last_key:
                self.counters.retries_answered += 1
                return list(self._last_ack)
        out = self._run(cmd, params, frame)
        if out is None:  # deferred to the next tick
            self._pending = (key, cmd, frame.sysid, frame.compid)
            return []
        self._last_key, self._last_ack = key, out
        return out

    @property
    def pending(self) -> bool:
        """An arm/disarm request waits for the next control tick."""
        return self._pending is not None

    def tick_done(self, state: int, prearm_texts: Sequence[str]) -> list[Out]:
        """After a control tick: the ACK of a pending arm/disarm (and pre-arm reasons)."""
        if self._pending is None:
            return []
        key, cmd, sysid, compid = self._pending
        self._pending = None
        params = key[1]
        assert isinstance(params, tuple)
        arm = params[0] == 1.0
        out: list[Out] = []
        if arm:
            ok = state in _BUSY
            out += [statustext(ERROR, text) for text in prearm_texts]
            if not ok and not prearm_texts:
                out.append(statustext(ERROR, f"arm refused in {FcState.name_of(state)}"))
        else:
            ok = state not in _BUSY
            if not ok:
                out.append(statustext(ERROR, f"disarm refused in {FcState.name_of(state)}"))
        out.append(command_ack(cmd, ACCEPTED if ok else DENIED, sysid, compid))
        self._last_key, self._last_ack = key, out
        return out

    def _run(self, cmd: int, p: tuple[float, ...], frame: Frame) -> list[Out] | None:
        t = self.target
        s, c = frame.sysid, frame.compid
        state = t.fc_state()
        if cmd == MavCmd.COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                return [
                    command_ack(cmd, DENIED, s, c),
                    statustext(ERROR, "arm: param1 must be 0/1"),
                ]
            if p[0] == 0.0 and state not in _BUSY:
                return [command_ack(cmd, ACCEPTED, s, c)]
            t.request_arm(p[0] == 1.0)
            return None
        if cmd == B2Command.ACTIVATE_REFERENCE:
            if state in _BUSY:
                why = f"activate refused while {FcState.name_of(state)}"
                return [statustext(ERROR, why), command_ack(cmd, DENIED, s, c)]
            lo, hi = p[0], p[1]
            if not (_u16(lo) and _u16(hi)):
                why = "activate: identity halves must be integers 0..65535"
                return [statustext(ERROR, why), command_ack(cmd, DENIED, s, c)]
            cause = t.activate_reference(int(lo) | (int(hi) << 16))
            if cause:
                return [*statustexts(ERROR, cause), command_ack(cmd, DENIED, s, c)]
            return [
                statustext(MavSeverity.INFO, "reference activated"),
                command_ack(cmd, ACCEPTED, s, c),
            ]
        if cmd == B2Command.CLEAR_FAULTS:
            if state in _BUSY:
                why = f"clear faults refused while {FcState.name_of(state)}"
                return [statustext(ERROR, why), command_ack(cmd, DENIED, s, c)]
            t.request_clear()
            return [command_ack(cmd, ACCEPTED, s, c)]
        if cmd == MavCmd.PREFLIGHT_REBOOT_SHUTDOWN:
            if p[0] not in (0.0, 1.0):
                return [command_ack(cmd, UNSUPPORTED, s, c)]
            if state in _BUSY:
                why = f"reboot refused while {FcState.name_of(state)}"
                return [statustext(ERROR, why), command_ack(cmd, DENIED, s, c)]
            if p[0] == 1.0:
                t.schedule_reboot()
            return [command_ack(cmd, ACCEPTED, s, c)]
        if cmd == MavCmd.SET_MESSAGE_INTERVAL:
            msgid, interval = _as_int(p[0]), _as_int(p[1])
            ok = msgid is not None and interval is not None
            ok = ok and t.set_message_interval(msgid, interval)  # type: ignore[arg-type]
            return [command_ack(cmd, ACCEPTED if ok else DENIED, s, c)]
        if cmd in (MavCmd.REQUEST_MESSAGE, MavCmd.REQUEST_AUTOPILOT_CAPABILITIES):
            msgid = (
                AUTOPILOT_VERSION if cmd == MavCmd.REQUEST_AUTOPILOT_CAPABILITIES else _as_int(p[0])
            )
            ok = msgid is not None and t.request_message(msgid)
            return [command_ack(cmd, ACCEPTED if ok else DENIED, s, c)]
        self.counters.unsupported += 1
        return [command_ack(cmd, UNSUPPORTED, s, c)]


def _as_int(v: float) -> int | None:
    """An integral, finite float param as int (None otherwise)."""
    if not math.isfinite(v) or v != int(v):
        return None
    return int(v)


def _u16(v: float) -> bool:
    i = _as_int(v)
    return i is not None and 0 <= i <= 0xFFFF


def command_ack(cmd: int, result: MavResult, sysid: int, compid: int) -> Out:
    """COMMAND_ACK of ``cmd`` to its sender."""
    return Out(
        "COMMAND_ACK",
        {"command": cmd, "result": result, "target_system": sysid, "target_component": compid},
    )
