"""Idempotent commands (arm, disarm, activate) whose COMMAND_ACK is lost are confirmed by
the flight computer's B2_FC_STATUS, and sent again only when the status does not show them.

A scripted flight computer on a real pty pair, speaking pymavlink's own bindings, swallows
every ACK and reports (or not) the command's effect in its status stream.
"""

from __future__ import annotations

import os
import select
import threading
from collections.abc import Iterator

import pytest

from firmware_emulator.board.pty import PtyPair, open_pty_pair
from groundstation.errors import LinkTimeout
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from protocols import dialect

MAV = dialect.load()
ARM = 400


class AckLessFc:
    """Heartbeats and B2_FC_STATUS at 20 Hz; records COMMAND_LONGs and never ACKs them."""

    def __init__(self, pty: PtyPair, *, applies: bool) -> None:
        self.fd = pty.master_fd
        self.applies = applies
        self.state = 2  # REFERENCE_LOADED
        self.commands: list[int] = []
        self.stop = threading.Event()
        self.mav = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        parser = MAV.MAVLink(None)
        while not self.stop.is_set():
            readable, _, _ = select.select([self.fd], [], [], 0.05)
            if readable:
                try:
                    data = os.read(self.fd, 4096)
                except OSError:
                    return
                for msg in parser.parse_buffer(data) or []:
                    if msg.get_type() == "COMMAND_LONG":
                        self.commands.append(msg.command)
                        if self.applies and msg.command == ARM:
                            self.state = 3 if msg.param1 == 1 else 2
            hb = self.mav.heartbeat_encode(10, 0, 0, self.state, 3).pack(self.mav)
            st = self.mav.b2_fc_status_encode(0, 0, 0, 0, 0, 0, 0, 0, 0, self.state, 0)
            try:
                os.write(self.fd, hb + st.pack(self.mav))
            except OSError:
                return


@pytest.fixture
def rig(request: pytest.FixtureRequest) -> Iterator[tuple[AckLessFc, FlightComputer]]:
    pty = open_pty_pair()
    fc = AckLessFc(pty, applies=request.param)
    conn = Connection(pty.slave_path, 115200, reconnect=False)
    try:
        conn.open()
        conn.wait_heartbeat(5.0)
        yield fc, FlightComputer(conn)
    finally:
        conn.close()
        fc.stop.set()
        fc.thread.join(2.0)
        pty.close()


@pytest.mark.parametrize("rig", [True], indirect=True)
def test_arm_with_lost_ack_is_confirmed_by_the_status(
    rig: tuple[AckLessFc, FlightComputer],
) -> None:
    fc, client = rig
    client.arm()  # no ACK ever comes: the status shows ARMED
    assert fc.state == 3
    assert fc.commands.count(ARM) == 4  # one command round (1 + 3 retries), not two
    client.disarm()
    assert fc.state == 2


@pytest.mark.parametrize("rig", [False], indirect=True)
def test_a_command_without_effect_is_resent_then_reported(
    rig: tuple[AckLessFc, FlightComputer],
) -> None:
    fc, client = rig
    with pytest.raises(LinkTimeout, match="no COMMAND_ACK"):
        client.arm()
    assert fc.commands.count(ARM) == 8  # two rounds of 1 + 3 retries
    assert fc.state == 2
