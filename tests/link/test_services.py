"""Parameter and command services against scripted pymavlink peers (virtual time)."""

from __future__ import annotations

from typing import Any

import pytest

from groundstation.errors import CommandRefused, LinkTimeout
from groundstation.link import commands
from groundstation.link.commands import CommandService
from groundstation.link.messages import int32_to_param_float, param_float_to_int32
from groundstation.link.params import ParamRead, ParamReadAll, ParamRefused, ParamWrite
from protocols.wire import MavResult
from tests.link.peer import Peer, SimLink, pym

TABLE = {f"P{i:02d}": (i * 1000 - 7000) for i in range(25)}


class ParamPeer:
    """A parameter server: streams the table on PARAM_REQUEST_LIST, losing some values."""

    def __init__(self, lose: set[int] | None = None, refuse: set[str] | None = None) -> None:
        self.m = pym()
        self.values = dict(TABLE)
        self.lose = set(lose or ())
        self.refuse = set(refuse or ())
        self.reads: list[Any] = []

    def value(self, name: str) -> Any:
        names = list(self.values)
        return self.m.MAVLink_param_value_message(
            name.encode(), int32_to_param_float(self.values[name]), 6, len(names), names.index(name)
        )

    def __call__(self, msg: Any) -> list[Any]:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            return [self.value(n) for i, n in enumerate(self.values) if i not in self.lose]
        if t == "PARAM_REQUEST_READ":
            self.reads.append(msg)
            name = list(self.values)[msg.param_index] if msg.param_index >= 0 else msg.param_id
            return [self.value(name)] if name in self.values else []
        if t == "PARAM_SET":
            if msg.param_id in self.values and msg.param_id not in self.refuse:
                self.values[msg.param_id] = param_float_to_int32(msg.param_value)
            return [self.value(msg.param_id)] if msg.param_id in self.values else []
        return []


def run(responder: Any, service: Any) -> tuple[Any, SimLink, Peer]:
    peer = Peer()
    peer.on_message = responder
    sim = SimLink(peer)
    return sim.run(service), sim, peer


def test_read_all_rerequests_missing_indices_one_by_one() -> None:
    server = ParamPeer(lose={3, 17, 24})
    params, _, _ = run(server, ParamReadAll())
    assert {n: p.value for n, p in params.items()} == TABLE
    assert list(params) == list(TABLE)  # index order
    assert [r.param_index for r in server.reads] == [3, 17, 24]


def test_read_all_retries_the_list_and_gives_up() -> None:
    calls = []

    def deaf(msg: Any) -> list[Any]:
        calls.append(msg.get_type())
        return []

    with pytest.raises(LinkTimeout, match="no parameters"):
        run(deaf, ParamReadAll(first_timeout_s=0.2, retries=3))
    assert calls == ["PARAM_REQUEST_LIST"] * 4


def test_read_one_and_set_confirmed_by_echo() -> None:
    server = ParamPeer()
    p, _, _ = run(server, ParamRead("P05"))
    assert p.value == TABLE["P05"] and p.index == 5
    p, _, _ = run(server, ParamWrite("P05", -123456))
    assert p.value == -123456 and server.values["P05"] == -123456


def test_set_refused_when_the_echo_differs() -> None:
    server = ParamPeer(refuse={"P07"})
    with pytest.raises(ParamRefused, match="refused P07 = 99: it kept 0"):
        run(server, ParamWrite("P07", 99))


def test_set_unknown_name_times_out_after_retries() -> None:
    server = ParamPeer()
    with pytest.raises(LinkTimeout, match="no PARAM_VALUE echo for NOPE after 3 retries"):
        run(server, ParamWrite("NOPE", 1))


def test_int32_values_are_checked_locally() -> None:
    with pytest.raises(ValueError, match="not an integer"):
        ParamWrite("P01", 1.5)
    with pytest.raises(ValueError, match="does not fit"):
        ParamWrite("P01", 2**31)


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
