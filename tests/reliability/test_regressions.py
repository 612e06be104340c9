"""Regression tests of the defects the reliability campaign found (docs/reliability.md,
"Defects found"): each was a crash, an unbounded buffer or a leak before its fix."""

from __future__ import annotations

import errno
import os
import re
import select
import struct
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.reliability import wire
from bench.reliability.fuzz import reference
from bench.reliability.fuzzftp import FTP_PATHS
from bench.reliability.proc import FcChild, PtyReader, open_raw
from bench.reliability.rig import InProcessFc, rss_kib
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mainloop import HOST_RX_BACKLOG
from firmware_emulator.services import STATUSTEXT_MAX, statustext
from firmware_emulator.services.ftp import FtpServer
from firmware_emulator.services.refstore import ReferenceStore
from protocols import b2r
from protocols.ftp import FtpError, FtpOpcode, FtpPayload

OP_ACK, OP_NAK, ERR_FILE_PROTECTED = FtpOpcode.ACK, FtpOpcode.NAK, FtpError.FILE_PROTECTED
OP_CREATE_FILE, OP_CREATE_DIRECTORY = FtpOpcode.CREATE_FILE, FtpOpcode.CREATE_DIRECTORY
OP_OPEN_FILE_RO, OP_CALC_FILE_CRC32 = FtpOpcode.OPEN_FILE_RO, FtpOpcode.CALC_FILE_CRC32
GCS = (255, 190)


def test_statustext_is_cut_in_bytes_not_characters(tmp_path: Path) -> None:
    """A PARAM_SET naming a parameter with non-UTF-8 bytes crashed the firmware: the
    refusal text (U+FFFD is 3 bytes) overflowed STATUSTEXT's char[50]."""
    out = statustext(4, "no parameter '" + "\ufffd" * 16 + "'")
    assert len(out.fields["text"]) == STATUSTEXT_MAX
    rig = InProcessFc(tmp_path)
    rig.step()
    rig.send(wire.frame_v2(*wire.param_set(b"\xff" * 16, 5)))
    rig.run_until_idle()
    rig.step()
    assert rig.out.texts and rig.fw.telem_parser.counters.frames_ok == 1


def _ftp(server: FtpServer, seq: int, op: int, path: bytes) -> tuple[int, bytes]:
    r = server.handle(FtpPayload(seq, 0, op, len(path), data=path).encode(), GCS, 0)
    assert r is not None
    return r[3], r[12 : 12 + r[4]]


def test_ftp_cannot_make_the_flash_unusable(tmp_path: Path) -> None:
    """CreateDirectory ``/ref/staged.b2r`` crashed the next activation (IsADirectoryError)
    and blocked every upload; a directory at the atomic write's temporary name crashed
    activation too."""
    ftp = FtpServer(FlashStore(tmp_path))
    for k, path in enumerate((b"/ref/staged.b2r", b"/ref/.active.b2r.tmp", b"/ref/.x")):
        assert _ftp(ftp, 2 * k, OP_CREATE_DIRECTORY, path) == (OP_NAK, bytes((ERR_FILE_PROTECTED,)))
    assert _ftp(ftp, 10, OP_CREATE_FILE, b"/ref/.params.tmp")[0] == OP_NAK
    assert not any(p.is_dir() for p in (tmp_path / "ref").iterdir())
    # the signing key never leaves the board, not even its CRC
    (tmp_path / "signing.bin").write_bytes(bytes(44))
    for k, op in enumerate((OP_OPEN_FILE_RO, OP_CALC_FILE_CRC32)):
        assert _ftp(ftp, 20 + 2 * k, op, b"/signing.bin") == (OP_NAK, bytes((ERR_FILE_PROTECTED,)))
    assert _ftp(ftp, 30, OP_OPEN_FILE_RO, b"/ref")[0] == OP_NAK  # a directory: EISDIR, no crash


def test_activation_with_unreadable_or_unwritable_flash_is_refused(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path)
    good = reference()
    flash.write_atomic("/ref/active.b2r", good)
    store = ReferenceStore(flash)
    assert store.boot_load() is None and store.identity == b2r.identity(good)
    (tmp_path / "ref" / "staged.b2r").mkdir()  # made behind the server's back
    why = store.activate(b2r.identity(good))
    assert why is not None and "unreadable" in why
    (tmp_path / "ref" / "staged.b2r").rmdir()
    (tmp_path / "ref" / "staged.b2r").write_bytes(good)
    (tmp_path / "ref" / ".active.b2r.tmp").mkdir()
    why = store.activate(b2r.identity(good))
    assert why is not None and "flash write failed" in why
    assert (
        tmp_path / "ref" / "active.b2r"
    ).read_bytes() == good and store.identity == b2r.identity(good)
    (tmp_path / "ref" / "active.b2r").unlink()
    (tmp_path / "ref" / "active.b2r").mkdir()
    problem = ReferenceStore(flash).boot_load()
    assert problem is not None and "unreadable" in problem


_ops = st.sampled_from([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 99, 255])
_request = st.tuples(
    _ops,
    st.integers(0, 3),  # session
    st.one_of(st.sampled_from(FTP_PATHS), st.binary(max_size=239)),
    st.one_of(st.none(), st.integers(0, 255)),  # size
    st.sampled_from([0, 1, 239, 65_300, 65_535, 65_536, 2**32 - 1]),  # offset
)


@settings(max_examples=150, deadline=None)
@given(st.lists(_request, min_size=1, max_size=25), st.integers(0, 2**32 - 1))
def test_any_ftp_sequence_then_activation_never_raises(
    tmp_path_factory: object, requests: list[tuple[int, int, bytes, int | None, int]], crc: int
) -> None:
    """Hypothesis: whatever FTP requests come first, the server answers each one and
    activation and boot return a cause instead of raising; the active table stays."""
    root = tmp_path_factory.mktemp("flash")  # type: ignore[attr-defined]
    flash = FlashStore(root)
    good = reference()
    flash.write_atomic("/ref/active.b2r", good)
    ftp = FtpServer(flash)
    for k, (op, session, data, size, offset) in enumerate(requests):
        payload = wire.ftp_payload(k, op, session=session, size=size, offset=offset, data=data)
        reply = ftp.handle(payload, GCS, k)
        if reply is None:  # a burst started: its packets are the answer
            assert op == FtpOpcode.BURST_READ_FILE and ftp.streaming()
            while (packet := ftp.next_burst(k)) is not None:
                assert packet.to == GCS and packet.payload[3] in (OP_ACK, OP_NAK)
            continue
        assert len(reply) == 251 and reply[3] in (OP_ACK, OP_NAK)
        assert struct.unpack_from("<H", reply)[0] == (k + 1) & 0xFFFF
    ftp.close()
    store = ReferenceStore(flash)
    assert store.boot_load() is None
    store.activate(crc)  # a refusal or (never by chance) an activation; must not raise
    assert (root / "ref" / "active.b2r").read_bytes() == good


def test_a_flooding_peer_waits_in_the_host_buffer_not_in_memory(tmp_path: Path) -> None:
    """A peer writing faster than the line grew the UART's wire model without bound
    (910 MB RSS after 8 s on a pty); now at most HOST_RX_BACKLOG bytes are taken ahead."""
    rig = InProcessFc(tmp_path)
    frame = wire.frame_v2(*wire.param_read(3))
    n = 40_000
    rig.send(frame * n)  # 1.3 MB at once: 111 s of line time at 115200 baud
    rig.step()
    assert rig.fw.telem_uart.rx_pending() <= 2 * HOST_RX_BACKLOG
    while rig.fw.telem_uart.rx_pending() or rig.g_tel._rx:
        rig.step(500_000)
        assert rig.fw.telem_uart.rx_pending() <= 2 * HOST_RX_BACKLOG
    rig.run_until_idle()
    assert rig.fw.telem_parser.counters.frames_ok == n  # nothing lost, only delayed
    assert rig.fw.telem_uart.overruns == 0


def test_real_b2fc_rss_stays_flat_under_a_flood(tmp_path: Path) -> None:
    with FcChild(tmp_path / "flash", "--pty") as fc:
        fd = open_raw(fc.paths["telemetry"])
        reader = PtyReader(fd)
        try:
            assert reader.wait_for(lambda t: t.frames["HEARTBEAT"] >= 1, 15.0)
            rss0 = rss_kib(fc.pid)
            blob = wire.frame_v2(*wire.param_read(3)) * 2000
            written, t0 = 0, time.monotonic()
            while time.monotonic() - t0 < 3.0:  # write as fast as the pty takes it
                try:
                    written += os.write(fd, blob)
                except BlockingIOError:
                    select.select([], [fd], [], 0.05)
                except OSError as exc:
                    assert exc.errno == errno.EAGAIN
            grown = rss_kib(fc.pid) - rss0
            assert fc.alive()
        finally:
            reader.close()
            os.close(fd)
    # the line takes 11.5 kB/s: the writer was held back by the pty, not absorbed in RAM
    assert written < 400_000 and grown < 4096


def test_a_chunked_refusal_is_quoted_whole() -> None:
    """The ground quoted MAVLink 2 STATUSTEXT chunks joined by "; " ("is not v; alid")."""
    from groundstation.errors import CommandRefused  # noqa: PLC0415
    from groundstation.link.commands import CommandService  # noqa: PLC0415
    from groundstation.link.events import MessageEvent  # noqa: PLC0415
    from groundstation.link.messages import CommandAck, StatusText  # noqa: PLC0415

    svc = CommandService(45300, (1.0, 2.0))
    svc.start(0.0)
    text = "reference refused: channel 1 name 'PITCH' is not valid"
    chunks = [text[:50], text[50:]]
    for k, c in enumerate(chunks):
        svc.handle(MessageEvent(StatusText(3, c, id=7, chunk_seq=k), 1, 1, k, False, 0.1), 0.1)
    svc.handle(MessageEvent(StatusText(3, "another", id=0), 1, 1, 2, False, 0.1), 0.1)
    svc.handle(MessageEvent(CommandAck(45300, 2, target_system=255), 1, 1, 3, False, 0.1), 0.1)
    assert svc.done
    with pytest.raises(CommandRefused, match=re.escape(f"(DENIED): {text}; another")):
        svc.result()


def test_sequence_counter_memory_is_bounded_and_still_exact() -> None:
    """The HIL ground's loss count (now the link's one counter, ``SequenceLoss``) kept every
    sequence number ever seen: a 30-minute session held ~250,000 of them."""
    from groundstation.link.monitor import SequenceLoss  # noqa: PLC0415

    def skipped(v: int) -> bool:
        return v % 97 == 5 or v % 1013 == 0

    c = SequenceLoss()
    lost = 0
    for v in range(1, 250_000):  # (0 would be skipped: loss before the first is unseen)
        if skipped(v):
            lost += 1
            continue
        c.add(v % 256)
        if v % 50 == 0 and v > 3 and not skipped(v - 3):
            c.add((v - 3) % 256)  # a repeat behind the top: not loss, not counted twice
        assert c.pending <= 2  # only the last gap or two are still awaited
    assert c.lost == lost
