"""The FTP server against the spec's tables (https://mavlink.io/en/services/ftp.html), opcode
by opcode, and as an attacker on the link would use it.

Requests are packed here with ``struct`` and the spec's numbers written out (not with the
server's or the client's code); replies are read the same way.
"""

from __future__ import annotations

import errno
import struct
from pathlib import Path
from typing import NamedTuple

import pytest

from firmware_emulator.board import FTP_RAM_BYTES, RAM_BUDGET, SRAM_BYTES
from firmware_emulator.board.flash import FaultPlan, FlashOp, FlashStore
from firmware_emulator.services.ftp import RAM_BYTES, FtpServer
from firmware_emulator.services.ftp.server import RESEND_SENDERS, SESSION_IDLE_US

# opcodes and NAK codes as the spec numbers them
NONE, TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE = range(9)
MKDIR, RMDIR, OPEN_WO, TRUNCATE, RENAME, CRC32, BURST = range(9, 16)
ACK, NAK = 128, 129
FAIL, FAIL_ERRNO, INVALID_SIZE, INVALID_SESSION, NO_SESSIONS, EOF = 1, 2, 3, 4, 5, 6
UNKNOWN, EXISTS, PROTECTED, NOT_FOUND = 7, 8, 9, 10

GCS, OTHER = (255, 190), (254, 1)


class Reply(NamedTuple):
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes


def req(
    seq: int, op: int, data: bytes = b"", *, session: int = 0, offset: int = 0, size: int = -1
) -> bytes:
    n = len(data) if size < 0 else size
    return struct.pack("<HBBBBBBI", seq, session, op, n, 0, 0, 0, offset) + data.ljust(239, b"\0")


def parse(payload: bytes) -> Reply:
    seq, session, op, size, req_op, burst, _pad, offset = struct.unpack_from("<HBBBBBBI", payload)
    return Reply(seq, session, op, size, req_op, burst, offset, payload[12 : 12 + min(size, 239)])


def spec_crc32(data: bytes) -> int:
    """MAVLink's CRC-32, bit by bit from its definition (mavlink.io/en/guide/crc.html):
    reflected polynomial 0xEDB88320, initial value 0, no final XOR."""
    crc = 0
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


class Client:
    """One sender talking to the server: a running sequence number, a clock."""

    def __init__(self, server: FtpServer, sender: tuple[int, int] = GCS) -> None:
        self.server, self.sender, self.seq, self.now_us = server, sender, 0, 0

    def raw(self, payload: bytes) -> Reply | None:
        out = self.server.handle(payload, self.sender, self.now_us)
        return None if out is None else parse(out)

    def __call__(self, op: int, data: bytes = b"", **kw: int) -> Reply:
        self.seq += 1
        r = self.raw(req(self.seq, op, data, **kw))
        assert r is not None
        assert r.seq == self.seq + 1 and r.req_opcode == op
        assert r.session == kw.get("session", 0)  # every reply echoes the request's session
        return r


def nak(r: Reply) -> tuple[int, ...]:
    assert r.opcode == NAK, r
    assert r.size == (2 if r.data[0] == FAIL_ERRNO else 1)
    return tuple(r.data)


@pytest.fixture
def flash(tmp_path: Path) -> FlashStore:
    return FlashStore(tmp_path / "flash")


@pytest.fixture
def server(flash: FlashStore) -> FtpServer:
    return FtpServer(flash)


@pytest.fixture
def c(server: FtpServer) -> Client:
    return Client(server)


def tree(flash: FlashStore) -> dict[str, bytes | None]:
    """Everything on the flash (directories as None)."""
    return {
        p.relative_to(flash.root).as_posix(): None if p.is_dir() else p.read_bytes()
        for p in sorted(flash.root.rglob("*"))
    }


def put(flash: FlashStore, path: str, data: bytes) -> None:
    host = flash.root / path.lstrip("/")
    host.parent.mkdir(parents=True, exist_ok=True)
    host.write_bytes(data)


# --- opcode by opcode ------------------------------------------------------------------------


def test_none_is_always_acked(c: Client) -> None:
    r = c(NONE)
    assert r.opcode == ACK and r.size == 0


def test_list_directory_entries_offsets_and_eof(c: Client, flash: FlashStore) -> None:
    for k in range(30):
        put(flash, f"/ref/file{k:02}.b2r", bytes(k))
    put(flash, "/ref/.hidden.tmp", b"x")
    (flash.root / "ref" / "sub").mkdir()
    names: list[bytes] = []
    while True:
        r = c(LIST, b"/ref", offset=len(names))
        if r.opcode == NAK:
            assert nak(r) == (EOF,)
            break
        assert r.offset == len(names) and r.size <= 239 and r.data.endswith(b"\0")
        page = r.data[:-1].split(b"\0")
        assert page and len(r.data) == r.size
        names += page
    assert names == [f"Ffile{k:02}.b2r\t{k}".encode() for k in range(30)] + [b"Dsub"]
    assert nak(c(LIST, b"/ref/", offset=31)) == (EOF,)  # trailing slash, index past the end


def test_list_advances_past_an_entry_longer_than_a_payload(c: Client, flash: FlashStore) -> None:
    """Issue 14 item 10: the index must move past a name that can never fit."""
    put(flash, "/ref/a", b"1")
    put(flash, "/ref/b" + "x" * 240, b"22")
    put(flash, "/ref/c", b"333")
    r = c(LIST, b"/ref")
    assert r.opcode == ACK and r.data.split(b"\0")[:-1] == [b"Fa\t1", b"S", b"Fc\t3"]
    assert c(LIST, b"/ref", offset=2).data == b"Fc\t3\0"
    assert nak(c(LIST, b"/ref", offset=3)) == (EOF,)


def test_list_errors(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/f", b"x")
    assert nak(c(LIST, b"/ref/none")) == (NOT_FOUND,)
    assert nak(c(LIST, b"/ref/f")) == (FAIL_ERRNO, errno.ENOTDIR)
    assert nak(c(LIST, b"")) == (INVALID_SIZE,)  # size 0: no path
    root = c(LIST, b"/").data.split(b"\0")
    assert b"Dref" in root and not any(e.startswith(b"F.") for e in root)


def test_open_read_and_read(c: Client, flash: FlashStore) -> None:
    data = bytes(range(256)) * 3
    put(flash, "/ref/t.b2r", data)
    r = c(OPEN_RO, b"/ref/t.b2r", session=7)
    assert r.opcode == ACK and r.size == 4 and struct.unpack("<I", r.data)[0] == len(data)
    assert c(READ, session=7, offset=0, size=239).data == data[:239]
    assert c(READ, session=7, offset=700, size=239).data == data[700:]  # short read at the end
    assert c(READ, session=7, offset=10, size=5).data == data[10:15]
    assert c(READ, session=7, offset=0, size=0).data == data[:239]  # 0: a full payload
    assert nak(c(READ, session=7, offset=len(data))) == (EOF,)
    assert nak(c(READ, session=8)) == (INVALID_SESSION,)
    assert nak(c(WRITE, b"x", session=7)) == (FAIL,)  # a read session
    assert c(TERMINATE, session=7).opcode == ACK
    assert nak(c(READ, session=7)) == (INVALID_SESSION,)
    assert nak(c(TERMINATE, session=7)) == (INVALID_SESSION,)


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        (b"/ref/none.b2r", (NOT_FOUND,)),
        (b"/ref", (FAIL_ERRNO, errno.EISDIR)),
        (b"/ref/active.b2r/x", (FAIL_ERRNO, errno.ENOTDIR)),  # issue 14 item 1
        (b"/signing.bin", (PROTECTED,)),
        (b"/params.bin", (PROTECTED,)),
        (b"/ref/.active.b2r.tmp", (PROTECTED,)),
        (b"../../etc/passwd", (FAIL_ERRNO, errno.EACCES)),
        (b"/ref/../../outside", (FAIL_ERRNO, errno.EACCES)),
        (b"/ref/a\0b", (INVALID_SIZE,)),
        (b"/ref/\xff", (FAIL_ERRNO, errno.EINVAL)),
    ],
)
def test_open_read_and_crc_refusals(
    c: Client, flash: FlashStore, path: bytes, expected: tuple[int, ...]
) -> None:
    put(flash, "/ref/active.b2r", b"table")
    put(flash, "/signing.bin", bytes(44))
    put(flash, "/params.bin", bytes(8))
    put(flash, "/ref/.active.b2r.tmp", b"half")
    for op in (OPEN_RO, CRC32):
        assert nak(c(op, path, session=3)) == expected
    assert c.server._session is None


def test_burst_read_streams_to_the_end(c: Client, server: FtpServer, flash: FlashStore) -> None:
    data = bytes(k % 251 for k in range(1000))
    put(flash, "/ref/t.b2r", data)
    c(OPEN_RO, b"/ref/t.b2r", session=4)
    c.seq += 1
    assert c.raw(req(c.seq, BURST, session=4, offset=100, size=239)) is None  # no direct reply
    assert server.streaming()
    packets = []
    while (p := server.next_burst(0)) is not None:
        assert p.to == GCS
        packets.append(parse(p.payload))
    assert not server.streaming()
    assert [p.seq for p in packets] == [c.seq + 1 + k for k in range(len(packets))]
    assert all(p.req_opcode == BURST and p.session == 4 for p in packets)
    assert [p.offset for p in packets] == [100, 339, 578, 817]
    assert b"".join(p.data for p in packets) == data[100:]
    assert [p.burst_complete for p in packets] == [0, 0, 0, 1]  # the short packet ends it
    assert all(p.opcode == ACK for p in packets)


def test_burst_ending_on_a_full_packet_sends_eof(
    c: Client, server: FtpServer, flash: FlashStore
) -> None:
    put(flash, "/ref/t", bytes(300))
    c(OPEN_RO, b"/ref/t")
    c.seq += 1
    c.raw(req(c.seq, BURST, offset=0, size=100))  # the requested packet size is honoured
    packets = []
    while (p := server.next_burst(0)) is not None:
        packets.append(parse(p.payload))
    assert [(p.opcode, p.size, p.offset) for p in packets[:3]] == [(ACK, 100, 0), (ACK, 100, 100),
                                                                    (ACK, 100, 200)]  # fmt: skip
    assert packets[3].opcode == NAK and packets[3].data == bytes((EOF,))
    assert packets[3].offset == 300 and packets[3].seq == c.seq + 4


def test_a_burst_is_at_most_64_packets(c: Client, server: FtpServer, flash: FlashStore) -> None:
    """Stock clients give a transfer up after a few seconds without sending: a burst ends
    with ``burst_complete`` on a full packet after 64, and the next one continues."""
    data = bytes(k % 253 for k in range(64 * 239 + 10))
    put(flash, "/ref/t", data)
    c(OPEN_RO, b"/ref/t")
    c.seq += 1
    c.raw(req(c.seq, BURST, offset=0, size=239))
    first = []
    while (p := server.next_burst(0)) is not None:
        first.append(parse(p.payload))
    assert len(first) == 64 and first[-1].burst_complete == 1 and first[-1].size == 239
    assert [p.burst_complete for p in first[:-1]] == [0] * 63
    c.seq += 1
    c.raw(req(c.seq, BURST, offset=64 * 239, size=239))
    (last,) = [parse(p.payload) for p in iter(lambda: server.next_burst(0), None)]
    assert last.data == data[64 * 239 :] and last.burst_complete == 1
    assert b"".join(p.data for p in first) + last.data == data


def test_burst_refusals_start_no_stream(c: Client, server: FtpServer, flash: FlashStore) -> None:
    put(flash, "/ref/t", bytes(10))
    assert nak(c(BURST, session=1)) == (INVALID_SESSION,)
    c(OPEN_RO, b"/ref/t", session=1)
    assert nak(c(BURST, session=1, offset=10)) == (EOF,)
    assert nak(c(BURST, session=2)) == (INVALID_SESSION,)
    assert not server.streaming() and server.next_burst(0) is None
    c.seq += 1
    c.raw(req(c.seq, BURST, session=1))
    assert server.streaming()
    assert c(TERMINATE, session=1).opcode == ACK
    assert not server.streaming()  # closing the session ends its burst


def test_create_write_terminate(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/x.b2r", b"old contents")
    assert c(CREATE, b"/ref/x.b2r", session=9).opcode == ACK  # truncates, as ArduPilot does
    r = c(WRITE, b"abc", session=9, offset=5)
    assert r.opcode == ACK and r.offset == 5
    assert nak(c(READ, session=9)) == (FAIL,)  # a write session
    assert c(TERMINATE, session=9).opcode == ACK
    assert (flash.root / "ref" / "x.b2r").read_bytes() == b"\0" * 5 + b"abc"
    assert c(OPEN_WO, b"/ref/x.b2r", session=9).opcode == ACK  # no truncation
    c(WRITE, b"Z", session=9, offset=0)
    c(TERMINATE, session=9)
    assert (flash.root / "ref" / "x.b2r").read_bytes() == b"Z" + b"\0" * 4 + b"abc"
    assert c(OPEN_WO, b"/ref/new", session=1).opcode == ACK  # created when missing
    c(TERMINATE, session=1)
    assert (flash.root / "ref" / "new").read_bytes() == b""


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        (b"/ref/active.b2r", (PROTECTED,)),
        (b"/params.bin", (PROTECTED,)),
        (b"/ref", (PROTECTED,)),
        (b"/ref/.x.tmp", (PROTECTED,)),
        (b"/ref/missing/x", (NOT_FOUND,)),
        (b"/ref/staged.b2r/x", (FAIL_ERRNO, errno.ENOTDIR)),
        (b"/ref/d", (FAIL_ERRNO, errno.EISDIR)),
        (b"/ref/../../x", (FAIL_ERRNO, errno.EACCES)),
    ],
)
def test_create_and_open_write_refusals(
    c: Client, flash: FlashStore, path: bytes, expected: tuple[int, ...]
) -> None:
    put(flash, "/ref/staged.b2r", b"s")
    (flash.root / "ref" / "d").mkdir()
    before = tree(flash)
    for op in (CREATE, OPEN_WO):
        assert nak(c(op, path)) == expected
    assert tree(flash) == before and c.server._session is None


def test_write_budgets(c: Client, server: FtpServer, flash: FlashStore) -> None:
    c(CREATE, b"/ref/staged.b2r")
    assert nak(c(WRITE, bytes(200), offset=65536 - 100)) == (FAIL_ERRNO, errno.ENOSPC)
    assert c(WRITE, bytes(200), offset=65536 - 200).opcode == ACK  # up to the 64 KiB exactly
    assert nak(c(WRITE, bytes(240), size=240)) == (INVALID_SIZE,)
    assert nak(c(WRITE, b"x", session=1)) == (INVALID_SESSION,)
    assert server.counters.budget_refused == 1
    assert (flash.root / "ref" / "staged.b2r").stat().st_size == 65536


def test_remove_file(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/a", b"1")
    put(flash, "/ref/active.b2r", b"t")
    (flash.root / "ref" / "d").mkdir()
    assert c(REMOVE, b"/ref/a").opcode == ACK and not (flash.root / "ref" / "a").exists()
    assert nak(c(REMOVE, b"/ref/a")) == (NOT_FOUND,)
    assert nak(c(REMOVE, b"/ref/active.b2r")) == (PROTECTED,)
    assert nak(c(REMOVE, b"/params.bin")) == (PROTECTED,)
    assert nak(c(REMOVE, b"/ref/d")) == (FAIL_ERRNO, errno.EISDIR)


def test_create_and_remove_directory(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/staged.b2r", b"s")
    assert c(MKDIR, b"/ref/d").opcode == ACK
    assert nak(c(MKDIR, b"/ref/d")) == (EXISTS,)
    assert nak(c(MKDIR, b"/ref/a/b")) == (NOT_FOUND,)  # issue 14 item 1: no exception
    assert nak(c(MKDIR, b"/ref/staged.b2r/x")) == (FAIL_ERRNO, errno.ENOTDIR)
    assert nak(c(MKDIR, b"/other")) == (PROTECTED,)
    (flash.root / "ref" / "staged.b2r").unlink()
    assert nak(c(MKDIR, b"/ref/staged.b2r")) == (PROTECTED,)  # it would block every upload
    put(flash, "/ref/staged.b2r", b"s")
    put(flash, "/ref/d/f", b"x")
    assert nak(c(RMDIR, b"/ref/d")) == (FAIL_ERRNO, errno.ENOTEMPTY)
    (flash.root / "ref" / "d" / "f").unlink()
    assert c(RMDIR, b"/ref/d").opcode == ACK and not (flash.root / "ref" / "d").exists()
    assert nak(c(RMDIR, b"/ref/d")) == (NOT_FOUND,)
    assert nak(c(RMDIR, b"/ref")) == (PROTECTED,)
    assert nak(c(RMDIR, b"/ref/staged.b2r")) == (FAIL_ERRNO, errno.ENOTDIR)


def test_truncate_file(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/t", b"0123456789")
    put(flash, "/ref/active.b2r", b"table")
    assert c(TRUNCATE, b"/ref/t", offset=4).opcode == ACK
    assert (flash.root / "ref" / "t").read_bytes() == b"0123"
    assert c(TRUNCATE, b"/ref/t", offset=6).opcode == ACK  # extends with zeros
    assert (flash.root / "ref" / "t").read_bytes() == b"0123\0\0"
    assert nak(c(TRUNCATE, b"/ref/none", offset=0)) == (NOT_FOUND,)
    assert nak(c(TRUNCATE, b"/ref/active.b2r", offset=0)) == (PROTECTED,)
    assert nak(c(TRUNCATE, b"/ref", offset=0)) == (PROTECTED,)
    (flash.root / "ref" / "d").mkdir()
    assert nak(c(TRUNCATE, b"/ref/d", offset=0)) == (FAIL_ERRNO, errno.EISDIR)
    assert nak(c(TRUNCATE, b"/ref/t", offset=65537)) == (FAIL_ERRNO, errno.ENOSPC)
    assert (flash.root / "ref" / "active.b2r").read_bytes() == b"table"


def test_rename(c: Client, flash: FlashStore) -> None:
    put(flash, "/ref/a", b"A")
    put(flash, "/ref/staged.b2r", b"S")
    put(flash, "/ref/active.b2r", b"T")
    (flash.root / "ref" / "d").mkdir()
    assert c(RENAME, b"/ref/a\0/ref/b").opcode == ACK
    assert (flash.root / "ref" / "b").read_bytes() == b"A"
    assert c(RENAME, b"/ref/b\0/ref/staged.b2r\0").opcode == ACK  # a trailing NUL is allowed
    assert (flash.root / "ref" / "staged.b2r").read_bytes() == b"A"
    before = tree(flash)
    for data, expected in (
        (b"/ref/staged.b2r\0/ref/active.b2r", (PROTECTED,)),  # onto the active table
        (b"/ref/active.b2r\0/ref/old", (PROTECTED,)),
        (b"/ref/staged.b2r\0/ref/.active.b2r.tmp", (PROTECTED,)),
        (b"/ref/staged.b2r\0/params.bin", (PROTECTED,)),
        (b"/ref/staged.b2r\0/../x", (FAIL_ERRNO, errno.EACCES)),
        (b"/ref/d\0/ref/staged.b2r", (PROTECTED,)),  # a directory would block uploads
        (b"/ref/none\0/ref/x", (NOT_FOUND,)),
        (b"/ref/staged.b2r", (INVALID_SIZE,)),  # no second name
        (b"/ref/staged.b2r\0", (INVALID_SIZE,)),
        (b"/ref/staged.b2r\0/ref/d", (FAIL_ERRNO, errno.EISDIR)),
    ):
        assert nak(c(RENAME, data)) == expected, data
    assert tree(flash) == before


def test_crc32_is_mavlinks_crc_of_the_whole_file(c: Client, flash: FlashStore) -> None:
    data = bytes(range(256)) * 40 + b"tail"
    put(flash, "/ref/t.b2r", data)
    r = c(CRC32, b"/ref/t.b2r")
    assert r.opcode == ACK and r.size == 4
    assert struct.unpack("<I", r.data)[0] == spec_crc32(data)
    put(flash, "/ref/nine", b"123456789")
    assert struct.unpack("<I", c(CRC32, b"/ref/nine").data)[0] == spec_crc32(b"123456789")
    put(flash, "/ref/empty", b"")
    assert c(CRC32, b"/ref/empty").data == bytes(4)  # starts at 0, no final XOR


def test_unknown_opcodes_and_oversized_requests(c: Client) -> None:
    for op in (16, 99, 127, 255):
        assert nak(c(op)) == (UNKNOWN,)
    for op in (LIST, OPEN_RO, WRITE, RENAME, NONE):
        assert nak(c(op, b"/ref", size=240)) == (INVALID_SIZE,)


def test_replies_sent_to_us_are_never_answered(c: Client, server: FtpServer) -> None:
    for op in (ACK, NAK):
        assert c.raw(req(1, op)) is None
    assert server.counters.ignored == 2 and server.counters.requests == 0


# --- sessions and the resend cache -----------------------------------------------------------


def test_a_retry_is_answered_again_without_redoing_it(c: Client, flash: FlashStore) -> None:
    c(CREATE, b"/ref/x", session=2)
    w = req(50, WRITE, b"abc", session=2)
    first = c.raw(w)
    (flash.root / "ref" / "x").write_bytes(b"")  # a redone write would show here
    again = c.raw(w)
    assert first == again and first is not None and first.opcode == ACK
    assert (flash.root / "ref" / "x").read_bytes() == b""
    assert c.server.counters.resends == 1


def test_the_first_session_belongs_to_its_sender(server: FtpServer, flash: FlashStore) -> None:
    """Issue 14 item 4: a second sender cannot use, close or answer for the first one's."""
    a, b = Client(server, GCS), Client(server, OTHER)
    assert a(CREATE, b"/ref/up", session=5).opcode == ACK
    a(WRITE, b"mine", session=5)
    assert nak(b(CREATE, b"/ref/other", session=5)) == (NO_SESSIONS,)
    assert nak(b(OPEN_RO, b"/ref/up", session=6)) == (NO_SESSIONS,)
    assert nak(b(WRITE, b"evil", session=5)) == (INVALID_SESSION,)
    assert nak(b(TERMINATE, session=5)) == (INVALID_SESSION,)
    assert b(RESET).opcode == ACK  # resets only b's sessions
    # the same (session, seq, opcode) from b is not a's retry: it is executed (and refused)
    b.seq = a.seq - 1
    assert nak(b(WRITE, b"mine", session=5)) == (INVALID_SESSION,)
    a(WRITE, b"!", session=5, offset=4)
    assert a(TERMINATE, session=5).opcode == ACK
    assert (flash.root / "ref" / "up").read_bytes() == b"mine!"
    assert not (flash.root / "ref" / "other").exists()
    assert server.counters.sessions_refused == 2 and server.counters.invalid_session == 3


def test_reset_sessions_closes_only_the_senders_own(server: FtpServer) -> None:
    a, b = Client(server, GCS), Client(server, OTHER)
    a(CREATE, b"/ref/up", session=1)
    b(RESET)
    assert a(WRITE, b"x", session=1).opcode == ACK
    a(RESET)
    assert nak(a(WRITE, b"x", session=1)) == (INVALID_SESSION,)
    assert b(CREATE, b"/ref/b", session=3).opcode == ACK


def test_no_sessions_available_is_not_cached(server: FtpServer) -> None:
    a, b = Client(server, GCS), Client(server, OTHER)
    a(CREATE, b"/ref/up", session=1)
    open_b = req(10, CREATE, b"/ref/b", session=2)
    first = b.raw(open_b)
    assert first is not None and nak(first) == (NO_SESSIONS,)
    a(TERMINATE, session=1)
    again = b.raw(open_b)  # the same request, retried once the session is free: executed
    assert again is not None and again.opcode == ACK


def test_an_idle_session_may_be_taken_over(server: FtpServer, flash: FlashStore) -> None:
    """A client that died must not lock the others out (ArduPilot's 3 s rule)."""
    a, b = Client(server, GCS), Client(server, OTHER)
    a(CREATE, b"/ref/up", session=1)
    b.now_us = SESSION_IDLE_US - 1
    assert nak(b(CREATE, b"/ref/b", session=2)) == (NO_SESSIONS,)
    b.now_us = a.now_us = SESSION_IDLE_US
    assert b(CREATE, b"/ref/b", session=2).opcode == ACK
    assert server.counters.sessions_expired == 1
    assert nak(a(WRITE, b"late", session=1)) == (INVALID_SESSION,)
    assert (flash.root / "ref" / "up").read_bytes() == b""


def test_a_flood_of_senders_never_evicts_the_session_owners_cache(server: FtpServer) -> None:
    a = Client(server, GCS)
    a(CREATE, b"/ref/up", session=1)
    w = req(77, WRITE, b"abc", session=1)
    first = a.raw(w)
    for k in range(3 * RESEND_SENDERS):
        Client(server, (100 + k, 1))(LIST, b"/ref")
    resends = server.counters.resends
    assert a.raw(w) == first and server.counters.resends == resends + 1


# --- the attacker's table --------------------------------------------------------------------


def test_hostile_requests_are_refused_with_the_spec_code_change_nothing_and_are_counted(
    server: FtpServer, flash: FlashStore
) -> None:
    put(flash, "/ref/active.b2r", b"active table")
    put(flash, "/ref/staged.b2r", b"staged table")
    put(flash, "/signing.bin", bytes(44))
    (flash.root / "ref" / "key").symlink_to(flash.root / "signing.bin")
    victim, attacker = Client(server, GCS), Client(server, (66, 66))
    victim(OPEN_WO, b"/ref/staged.b2r", session=3)
    before = tree(flash)
    table = [
        (WRITE, b"evil", {"session": 3}, (INVALID_SESSION,)),  # the victim's session
        (WRITE, b"evil", {"session": 0}, (INVALID_SESSION,)),
        (TERMINATE, b"", {"session": 3}, (INVALID_SESSION,)),
        (READ, b"", {"session": 3, "offset": 2**32 - 1}, (INVALID_SESSION,)),
        (BURST, b"", {"session": 3}, (INVALID_SESSION,)),
        (CREATE, b"/ref/x", {"session": 9}, (NO_SESSIONS,)),
        (LIST, b"/ref", {"size": 255}, (INVALID_SIZE,)),
        (LIST, b"/ref", {"offset": 2**32 - 1}, (EOF,)),
        (REMOVE, b"/ref/active.b2r", {}, (PROTECTED,)),
        (REMOVE, b"/signing.bin", {}, (PROTECTED,)),
        (CRC32, b"/signing.bin", {}, (PROTECTED,)),
        (OPEN_RO, b"/ref/../signing.bin", {"session": 9}, (FAIL_ERRNO, errno.EACCES)),
        (CRC32, b"/ref/../signing.bin", {}, (FAIL_ERRNO, errno.EACCES)),
        (CRC32, b"/ref/key", {}, (PROTECTED,)),  # a symlink to the key: resolved, refused
        (CRC32, b"/../../etc/passwd", {}, (FAIL_ERRNO, errno.EACCES)),
        (MKDIR, b"/evil", {}, (PROTECTED,)),
        (TRUNCATE, b"/ref/active.b2r", {"offset": 0}, (PROTECTED,)),
        (TRUNCATE, b"/ref/staged.b2r", {"offset": 2**32 - 1}, (FAIL_ERRNO, errno.ENOSPC)),
        (RENAME, b"/ref/staged.b2r\0/ref/active.b2r", {}, (PROTECTED,)),
        (RENAME, b"/ref/staged.b2r\0/signing.bin", {}, (PROTECTED,)),
        (RENAME, b"/signing.bin\0/ref/key", {}, (PROTECTED,)),
        (RMDIR, b"/ref", {}, (PROTECTED,)),
    ]
    for op, data, kw, expected in table:
        assert nak(attacker(op, data, **kw)) == expected, (op, data)
    assert tree(flash) == before
    k = server.counters
    assert k.naks == len(table) and k.acks == 1  # the victim's open
    assert k.invalid_session == 5 and k.sessions_refused == 1 and k.traversal_refused == 3
    assert k.protected_refused == 10 and k.budget_refused == 1
    assert victim(WRITE, b"ok", session=3).opcode == ACK  # the victim's session is intact


def test_flash_errors_are_failerrno_naks(flash: FlashStore) -> None:
    plan = FaultPlan()
    flash.faults = plan
    server = FtpServer(flash)
    c = Client(server)
    plan.add(errno.EIO, ops=[FlashOp.WRITE], path="/ref/x")
    c(CREATE, b"/ref/x")
    assert nak(c(WRITE, b"abc")) == (FAIL_ERRNO, errno.EIO)
    assert c(WRITE, b"abc").opcode == ACK  # one fault: the retry goes through
    c(TERMINATE)
    plan.add(errno.ENOSPC, ops=[FlashOp.OPEN])
    assert nak(c(CREATE, b"/ref/y")) == (FAIL_ERRNO, errno.ENOSPC)
    plan.add(errno.EIO, ops=[FlashOp.READ])
    assert nak(c(CRC32, b"/ref/x")) == (FAIL_ERRNO, errno.EIO)
    plan.add(errno.EROFS, ops=[FlashOp.MKDIR, FlashOp.RENAME, FlashOp.REMOVE], times=3)
    assert nak(c(MKDIR, b"/ref/d")) == (FAIL_ERRNO, errno.EROFS)
    assert nak(c(RENAME, b"/ref/x\0/ref/z")) == (FAIL_ERRNO, errno.EROFS)
    assert nak(c(REMOVE, b"/ref/x")) == (FAIL_ERRNO, errno.EROFS)
    c(OPEN_WO, b"/ref/x", session=4)
    plan.add(errno.EIO, ops=[FlashOp.SYNC])
    assert nak(c(TERMINATE, session=4)) == (FAIL_ERRNO, errno.EIO)  # as ArduPilot's close()
    assert c(CREATE, b"/ref/y", session=5).opcode == ACK  # the session was closed anyway
    assert server.counters.flash_errors == 7
    assert (flash.root / "ref" / "x").read_bytes() == b"abc"


# --- the ROM mount and the RAM budget --------------------------------------------------------


def test_rom_files_are_read_listed_and_never_written(flash: FlashStore) -> None:
    meta = b'{"version": 1, "parameters": []}' * 20
    server = FtpServer(flash, rom={"/etc/extras/parameters.json": meta})
    c = Client(server)
    assert b"Detc" in c(LIST, b"/").data.split(b"\0")
    assert c(LIST, b"/etc").data == b"Dextras\0"
    assert c(LIST, b"/etc/extras").data == f"Fparameters.json\t{len(meta)}\0".encode()
    r = c(CRC32, b"/etc/extras/parameters.json")
    assert struct.unpack("<I", r.data)[0] == spec_crc32(meta)
    r = c(OPEN_RO, b"etc/extras/parameters.json", session=2)
    assert struct.unpack("<I", r.data)[0] == len(meta)
    got = b""
    while (r := c(READ, session=2, offset=len(got), size=239)).opcode == ACK:
        got += r.data
    assert got == meta and nak(r) == (EOF,)
    c(TERMINATE, session=2)
    for op, data in (
        (CREATE, b"/etc/extras/parameters.json"),
        (OPEN_WO, b"/etc/extras/parameters.json"),
        (REMOVE, b"/etc/extras/parameters.json"),
        (TRUNCATE, b"/etc/extras/parameters.json"),
        (RENAME, b"/etc/extras/parameters.json\0/ref/p.json"),
        (MKDIR, b"/etc/extras/d"),
        (RMDIR, b"/etc/extras"),
    ):
        assert nak(c(op, data)) == (PROTECTED,), op
    assert nak(c(OPEN_RO, b"/etc/extras")) == (FAIL_ERRNO, errno.EISDIR)
    assert not (flash.root / "etc").exists()


@pytest.mark.parametrize("path", ["etc/x", "/ref/x.json", "/", "/etc/../x", "/etc/.x"])
def test_rom_paths_are_checked(flash: FlashStore, path: str) -> None:
    with pytest.raises(ValueError, match="ROM path"):
        FtpServer(flash, rom={path: b""})


def test_the_servers_ram_fits_its_line_of_the_budget() -> None:
    assert sum(RAM_BYTES.values()) <= FTP_RAM_BYTES
    assert FTP_RAM_BYTES in RAM_BUDGET.values() and sum(RAM_BUDGET.values()) == SRAM_BYTES
