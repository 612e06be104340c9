"""Connection over real pseudo-terminals: reader thread, heartbeat, link state, loss, reconnect,
recording. The flight computer's end is played by pymavlink on the pty master."""

from __future__ import annotations

import logging
import os
import select
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from firmware_emulator.board.pty import PtyPair, open_pty_pair
from groundstation.link.b2_messages import B2Control
from groundstation.link.clock import ManualClock
from groundstation.link.connection import Connection
from groundstation.link.events import (
    EventQueue,
    LinkErrorEvent,
    LinkState,
    LinkStateEvent,
    MessageEvent,
)
from groundstation.link.messages import Heartbeat, StatusText
from groundstation.telemetry.tlog import TlogWriter, read_frames
from tests.link.peer import pym


class FcEnd:
    """The flight computer's end of a pty: pymavlink packing and parsing on the master."""

    def __init__(self, pty: PtyPair) -> None:
        self.pty = pty
        self.m = pym()
        self.mav = self.m.MAVLink(None, srcSystem=1, srcComponent=1)

    def send(self, msg: Any, seq: int | None = None) -> None:
        if seq is not None:
            self.mav.seq = seq
        os.write(self.pty.master_fd, bytes(msg.pack(self.mav)))
        self.mav.seq = (self.mav.seq + 1) % 256

    def heartbeat(self, seq: int | None = None) -> None:
        self.send(self.m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3), seq)

    def receive(self, kind: str, timeout: float = 3.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            r, _, _ = select.select([self.pty.master_fd], [], [], 0.05)
            if not r:
                continue
            for msg in self.mav.parse_buffer(os.read(self.pty.master_fd, 4096)) or []:
                if msg.get_type() == kind:
                    return msg
        raise AssertionError(f"no {kind} from the ground station within {timeout} s")


def next_event(q: EventQueue, kind: type, timeout: float = 3.0) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ev = q.get(timeout=0.05)
        if isinstance(ev, kind):
            return ev
    raise AssertionError(f"no {kind.__name__} within {timeout} s")


@pytest.fixture
def pty() -> Iterator[PtyPair]:
    with open_pty_pair() as p:
        yield p


def test_messages_heartbeat_state_and_loss(pty: PtyPair) -> None:
    clock = ManualClock(start_us=1_000_000)
    fc = FcEnd(pty)
    with Connection(pty.slave_path, clock=clock) as conn, conn.queue() as q:
        hb = fc.receive("HEARTBEAT")  # sent at once on open, MAV_TYPE_GCS from 255/190
        assert hb.type == 6 and hb.get_srcSystem() == 255 and hb.get_srcComponent() == 190
        clock.advance(1.0)
        assert fc.receive("HEARTBEAT").get_seq() == hb.get_seq() + 1
        fc.heartbeat(seq=10)
        state = next_event(q, LinkStateEvent)
        assert state.state is LinkState.CONNECTED and not state.reconnected
        ev = next_event(q, MessageEvent)
        assert isinstance(ev.message, Heartbeat) and (ev.sysid, ev.compid, ev.seq) == (1, 1, 10)
        assert conn.last_heartbeat is not None
        fc.send(fc.m.MAVLink_statustext_message(6, b"hello", 0, 0), seq=14)  # 3 lost
        ev = next_event(q, MessageEvent)
        assert ev.message == StatusText(6, "hello")
        (src,) = conn.stats().sources
        assert (src.sysid, src.received, src.lost) == (1, 2, 3)
        assert src.loss_fraction == pytest.approx(3 / 5)
        # silence for 5 s of the connection's clock: LOST; a packet: CONNECTED again
        clock.advance(5.0)
        lost = next_event(q, LinkStateEvent)
        assert lost.state is LinkState.LOST and "no packet for 5.0 s" in lost.reason
        fc.heartbeat()
        back = next_event(q, LinkStateEvent)
        assert back.state is LinkState.CONNECTED and back.reconnected
    assert conn.state is LinkState.CLOSED


def test_subscriber_types_and_a_raising_callback(pty: PtyPair, caplog: Any) -> None:
    fc = FcEnd(pty)
    got: list[Any] = []
    with Connection(pty.slave_path) as conn:

        def boom(ev: object) -> None:
            raise ZeroDivisionError("a broken subscriber")

        conn.subscribe(boom, (Heartbeat,))
        conn.subscribe(got.append, (B2Control,))
        with conn.queue((B2Control,)) as q, caplog.at_level(logging.ERROR):
            fc.heartbeat()
            fc.send(fc.m.MAVLink_b2_control_message(*([0] * 16)))
            ev = next_event(q, MessageEvent)
            assert isinstance(ev.message, B2Control)
        assert [type(e.message) for e in got] == [B2Control]
        assert "ZeroDivisionError" in caplog.text  # logged with its traceback, not swallowed
        fc.heartbeat()
        assert conn.wait_heartbeat(2.0).sysid == 1  # the reader survived


def test_reconnects_when_the_port_disappears_and_comes_back(tmp_path: Path) -> None:
    link = tmp_path / "telemetry"
    first = open_pty_pair()
    link.symlink_to(first.slave_path)
    with Connection(str(link), backoff_s=(0.02, 0.1)) as conn, conn.queue() as q:
        FcEnd(first).heartbeat()
        assert next_event(q, LinkStateEvent).state is LinkState.CONNECTED
        first.close()  # b2fc exits, USB unplugged: the device goes away
        err = next_event(q, LinkErrorEvent)
        assert str(conn.port) in str(err.error)
        assert next_event(q, LinkStateEvent).state is LinkState.LOST
        with open_pty_pair() as second:  # restarted b2fc: a new pty behind the same link
            link.unlink()
            link.symlink_to(second.slave_path)
            fc = FcEnd(second)
            fc.receive("HEARTBEAT", timeout=5.0)  # reopened by path, heartbeats again
            fc.heartbeat()
            back = next_event(q, LinkStateEvent)
            assert back.state is LinkState.CONNECTED and back.reconnected
            assert conn.stats().reconnects == 1


def test_records_both_directions_with_link_bits(pty: PtyPair, tmp_path: Path) -> None:
    clock = ManualClock(start_us=1_700_000_000_000_000)
    fc = FcEnd(pty)
    log = tmp_path / "f.tlog"
    with (
        TlogWriter(log) as rec,
        Connection(pty.slave_path, clock=clock, recorder=rec) as conn,
        conn.queue() as q,
    ):
        fc.receive("HEARTBEAT")
        fc.heartbeat()
        next_event(q, MessageEvent)
    rows = [(r.link, r.time_us, f.sysid, type(f.message)) for r, f in read_frames(log)]
    assert (3, 1_700_000_000_000_000, 255, Heartbeat) in rows
    assert (0, 1_700_000_000_000_000, 1, Heartbeat) in rows
