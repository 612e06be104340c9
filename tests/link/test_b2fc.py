"""Integration with the real flight computer: ``b2fc`` as a child process over ptys, with the
fault-injecting relay of :mod:`tests.link.relay` between it and the ground station."""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.errors import CommandRefused, LinkError, LinkTimeout
from groundstation.hil.line import FaultConfig
from groundstation.link import commands
from groundstation.link.b2_messages import B2FcStatus
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.events import LinkState, LinkStateEvent
from groundstation.link.ftp import FtpUpload
from groundstation.link.service import run_service
from protocols import b2r
from protocols.ftp import file_crc32
from tests.link.relay import B2fc, Relay

pytestmark = pytest.mark.slow


def reference(n: int, phase: float = 0.0) -> bytes:
    cols = {
        "time": [k * 0.01 for k in range(n)],
        "pitch": [0.3 * math.sin(k / 40 + phase) for k in range(n)],
        "alt": [0.01 * k for k in range(n)],
        "tail": [0.05] * n,
        "throttle": [0.8] * n,
        "climb": [1.0] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[Relay, B2fc, Connection]]:
    relay = Relay()
    fc = B2fc(relay.fc.slave_path, tmp_path / "flash")
    conn = Connection(relay.ground.slave_path, 115200)
    try:
        conn.open()
        conn.wait_heartbeat(15.0)
        yield relay, fc, conn
    finally:
        conn.close()
        fc.stop()
        relay.close()


def active(fc: B2fc) -> bytes:
    return (fc.flash / "ref" / "active.b2r").read_bytes()


def test_upload_is_bit_identical_through_byte_loss_and_bit_flips(tmp_path: Path) -> None:
    faults = FaultConfig(drop=0.01, bitflip=0.001)
    data = reference(200)  # 4.9 KB
    with (
        Relay(faults_up=faults, faults_down=faults, seed=3) as relay,
        B2fc(relay.fc.slave_path, tmp_path / "flash") as fc,
        Connection(relay.ground.slave_path) as conn,
    ):
        conn.wait_heartbeat(15.0)
        result = FlightComputer(conn).upload_reference(data)
        assert active(fc) == data
        assert result.upload.crc32 == file_crc32(data) and result.identity == b2r.identity(data)
        assert result.upload.retransmissions > 0  # the faults did bite
        status = FlightComputer(conn).wait_status(5.0)
        assert status.ref_id == b2r.identity(data)
        assert relay.up.counters.dropped > 0 and relay.up.counters.bitflips > 0


def test_upload_cut_half_way_keeps_the_old_reference(rig: tuple[Relay, B2fc, Connection]) -> None:
    relay, fc, conn = rig
    client = FlightComputer(conn)
    old = reference(300)
    client.upload_reference(old)
    new = reference(2000, phase=1.0)
    cut_at = relay.up_bytes + len(new) // 2

    def progress(done: int, total: int) -> None:
        if relay.up_bytes >= cut_at:
            relay.cut_up()

    with pytest.raises(LinkTimeout, match="previous reference stays active"):
        client.upload_reference(new, on_progress=progress)
    relay.restore_up()
    assert active(fc) == old
    st = client.wait_status(5.0)
    assert st.ref_id == b2r.identity(old)
    # and the link is usable again: the next upload goes through (stale session reset)
    client.upload_reference(new)
    assert active(fc) == new


def test_activation_refused_names_the_cause(rig: tuple[Relay, B2fc, Connection]) -> None:
    _, fc, conn = rig
    client = FlightComputer(conn)
    good = reference(100)
    client.upload_reference(good)
    # a staged file whose CRC is right but which is not a flight-ready table
    bad = b2r.encode(b2r.from_columns({"pitch": [0.0] * 10}, 10_000))
    run_service(conn, FtpUpload(bad, "/ref/staged.b2r", baud=115200))
    with pytest.raises(CommandRefused, match="DENIED"):
        client.command(commands.activate_reference(b2r.identity(bad)))
    assert active(fc) == good


def test_signing_refuses_unsigned_and_wrong_key_commands(
    rig: tuple[Relay, B2fc, Connection],
) -> None:
    relay, _, conn = rig
    key = hashlib.sha256(b"correct horse").digest()
    FlightComputer(conn).setup_signing(key)
    # signed: parameters read fine
    assert FlightComputer(conn).read_param("TRIG_COUNT").value == 3
    before = FlightComputer(conn).wait_status(3.0).rx_bad_signature
    conn.close()
    for other in (None, hashlib.sha256(b"wrong").digest()):
        with Connection(relay.ground.slave_path, heartbeat_period_s=None) as bad:
            if other is not None:
                bad.enable_signing(other)
            with pytest.raises(LinkTimeout, match=r"no PARAM_VALUE|no answer"):
                FlightComputer(bad).read_param("TRIG_COUNT")
    with Connection(relay.ground.slave_path) as good:
        good.enable_signing(key)
        client = FlightComputer(good)
        # B2_FC_STATUS comes at 2 Hz: wait for one sent after the last refused frame
        ev = client.wait_for(B2FcStatus, 5.0, lambda ev: ev.message.rx_bad_signature >= before + 8)
        assert isinstance(ev.message, B2FcStatus) and ev.message.signing == 1
        assert client.read_param("TRIG_COUNT").value == 3


def test_link_recovers_after_b2fc_restarts(rig: tuple[Relay, B2fc, Connection]) -> None:
    _, fc, conn = rig
    states: list[LinkStateEvent] = []
    back = threading.Event()

    def on_state(ev: object) -> None:
        if isinstance(ev, LinkStateEvent):
            states.append(ev)
            if ev.reconnected:
                back.set()

    conn.subscribe(on_state, (LinkStateEvent,))
    fc.stop()
    conn.monitor.lost_after_s = 1.0  # keep the test short; the default is 5 s
    deadline = time.monotonic() + 10
    while conn.state is not LinkState.LOST and time.monotonic() < deadline:
        back.wait(0.05)
    assert conn.state is LinkState.LOST
    fc.restart()
    assert back.wait(20.0)
    assert FlightComputer(conn).read_param("TRIG_COUNT").value == 3
    assert [s.state for s in states] == [LinkState.LOST, LinkState.CONNECTED]


def test_a_link_error_reaches_the_caller(rig: tuple[Relay, B2fc, Connection]) -> None:
    relay, _, conn = rig
    relay.ground.close()  # the ground's pty goes away under a running operation
    with pytest.raises(LinkError):
        FlightComputer(conn).upload_reference(reference(2000))
