"""Command services against scripted pymavlink peers (virtual time); parameters:
``test_params.py``."""

from __future__ import annotations

from typing import Any

import pytest

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link import commands
from groundstation.link.commands import CommandService
from protocols.wire import MavResult
from tests.link.peer import Peer, SimLink, pym


def run(responder: Any, service: Any) -> tuple[Any, SimLink, Peer]:
    peer = Peer()
    peer.on_message = responder
    sim = SimLink(peer)
    return sim.run(service), sim, peer


class CommandPeer:
    def __init__(self, script: list[list[tuple[str, Any]]]) -> None:
        self.m = pym()
        self.script = script  # per COMMAND_LONG received: the replies
        self.received: list[Any] = []

    def __call__(self, msg: Any) -> list[Any]:
        if msg.get_type() != "COMMAND_LONG":
            return []
        self.received.append(msg)
        replies = self.script.pop(0) if self.script else []
        out = []
        for kind, value in replies:
            if kind == "ack":
                out.append(self.m.MAVLink_command_ack_message(msg.command, value, 0, 0, 255, 190))
            else:
                out.append(self.m.MAVLink_statustext_message(3, value.encode(), 0, 0))
        return out


def test_command_accepted_after_lost_attempts_counts_confirmation() -> None:
    peer = CommandPeer([[], [], [("ack", 0)]])
    res, sim, _ = run(peer, commands.arm(True, timeout_s=0.5))
    assert res.result is MavResult.ACCEPTED and res.attempts == 3
    assert [m.confirmation for m in peer.received] == [0, 1, 2]
    assert peer.received[0].command == 400 and peer.received[0].param1 == 1.0
    assert 1.0 < sim.now < 1.1


def test_command_in_progress_waits_for_the_final_ack() -> None:
    peer = CommandPeer([[("ack", MavResult.IN_PROGRESS)]])
    svc = CommandService(45301, timeout_s=0.2, in_progress_timeout_s=2.0)
    p = Peer()
    p.on_message = peer
    sim = SimLink(p)
    original = p.feed

    def late_final(data: bytes) -> list[bytes]:
        out = original(data)
        if out:  # the final ACK follows the IN_PROGRESS one after a while
            out.append(p.pack(p.m.MAVLink_command_ack_message(45301, 0, 100, 0, 255, 190)))
        return out

    p.feed = late_final  # type: ignore[method-assign]
    res = sim.run(svc)
    assert res.result is MavResult.ACCEPTED and res.attempts == 1


def test_command_denied_names_the_cause_before_or_after_the_ack() -> None:
    for replies in (
        [("text", "CRC mismatch: expected 0x12345678"), ("ack", MavResult.DENIED)],
        [("ack", MavResult.DENIED), ("text", "CRC mismatch: expected 0x12345678")],
    ):
        peer = CommandPeer([replies])
        with pytest.raises(CommandRefused, match=r"B2_ACTIVATE_REFERENCE \(DENIED\): CRC mismatch"):
            run(peer, commands.activate_reference(0xDEADBEEF))
        assert peer.received[0].param1 == 0xBEEF and peer.received[0].param2 == 0xDEAD


def test_command_without_answer_times_out_after_three_retries() -> None:
    peer = CommandPeer([])
    with pytest.raises(
        LinkTimeout, match="no COMMAND_ACK for COMPONENT_ARM_DISARM after 3 retries"
    ):
        run(peer, commands.arm(False, timeout_s=0.3))
    assert len(peer.received) == 4
