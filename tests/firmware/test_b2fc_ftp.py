"""Reference store over MAVLink FTP against a running b2fc (pymavlink on a pty): uploads,
activation, confinement, budgets, the NAK rules, senders, bursts."""

from __future__ import annotations

import errno
import struct
from pathlib import Path
from typing import Any

from protocols import b2r
from protocols.ftp import file_crc32
from tests.firmware.ground import (
    ACK,
    CRC32,
    CREATE,
    EOF_,
    FAIL_ERRNO,
    FC_COMPID,
    FC_SYSID,
    FILE_EXISTS,
    FILE_NOT_FOUND,
    FILE_PROTECTED,
    INVALID_SESSION,
    LIST,
    MAV,
    MKDIR,
    NAK,
    NO_SESSIONS,
    OPEN_RO,
    OPEN_WO,
    READ,
    REMOVE,
    RESET,
    TERMINATE,
    UNKNOWN_COMMAND,
    WRITE,
    FcHandles,
    Peer,
    ftp_fields,
    reference_bytes,
    upload,
)

ACTIVATE = 45300
STAGED = "/ref/staged.b2r"


def _activate(tel: Peer, crc: int) -> Any:
    return tel.command_ack(ACTIVATE, crc & 0xFFFF, crc >> 16)


def _status(tel: Peer, **fields: Any) -> Any:
    return tel.wait(
        lambda m: (
            m.get_type() == "B2_FC_STATUS" and all(getattr(m, k) == v for k, v in fields.items())
        )
    )


def _read_back(tel: Peer, path: str, seq: int) -> bytes:
    r = ftp_fields(tel.ftp(seq, OPEN_RO, data=path.encode()))
    assert r[2] == ACK
    size = struct.unpack("<I", r[5])[0]
    out = b""
    while True:
        seq += 2
        r = ftp_fields(tel.ftp(seq, READ, offset=len(out), size=239))
        if r[2] == NAK:
            assert r[5][0] == EOF_
            break
        out += r[5]
    tel.ftp(seq + 2, TERMINATE)
    assert len(out) == size
    return out


def test_upload_crc_activate_and_read_back(fc: FcHandles) -> None:
    _, tel, _ = fc
    ref = reference_bytes(n=300)
    seq = upload(tel, STAGED, ref)
    r = ftp_fields(tel.ftp(seq, CRC32, data=STAGED.encode()))
    assert r[2] == ACK and struct.unpack("<I", r[5])[0] == file_crc32(ref)
    ack = _activate(tel, b2r.identity(ref))
    assert ack.result == 0  # MAV_RESULT_ACCEPTED
    st = _status(tel, state=2)  # REFERENCE_LOADED
    assert st.ref_id == b2r.identity(ref)
    assert _read_back(tel, "/ref/active.b2r", seq + 2) == ref
    r = ftp_fields(tel.ftp(seq + 40, LIST, data=b"/ref"))
    assert r[2] == ACK
    entries = r[5].split(b"\0")
    assert f"Factive.b2r\t{len(ref)}".encode() in entries
    assert f"Fstaged.b2r\t{len(ref)}".encode() in entries


def test_partial_or_bad_upload_leaves_previous_table_active(fc: FcHandles) -> None:
    _, tel, _ = fc
    good = reference_bytes(n=100)
    seq = upload(tel, STAGED, good)
    assert _activate(tel, b2r.identity(good)).result == 0
    _status(tel, state=2)

    # an upload cut short: the staged file is a prefix of a new table
    new = reference_bytes(n=200)
    part = new[: len(new) // 2]
    seq = upload(tel, STAGED, part, seq0=seq)
    tel.seen.clear()
    assert _activate(tel, b2r.identity(new)).result == 2  # DENIED: the staged file is a prefix
    assert "truncated" in tel.texts()
    # a whole table staged, but not the one the ground asks for: refused by its identity
    other = reference_bytes(n=150)
    seq = upload(tel, STAGED, other, seq0=seq)
    tel.seen.clear()
    assert _activate(tel, b2r.identity(new)).result == 2
    assert f"staged table is 0x{b2r.identity(other):08x}" in tel.texts()
    st = _status(tel, state=2)
    assert st.ref_id == b2r.identity(good)

    # a table without a required channel is refused by name
    bad = b2r.encode(b2r.from_columns({"pitch": [0.0], "alt": [0.0]}, 10_000))
    upload(tel, STAGED, bad, seq0=seq + 100)
    tel.seen.clear()
    assert _activate(tel, b2r.identity(bad)).result == 2
    assert "required channels" in tel.texts()
    assert _status(tel, state=2).ref_id == b2r.identity(good)


def test_path_traversal_refused(fc: FcHandles) -> None:
    _, tel, _ = fc
    for k, path in enumerate((b"../../etc/passwd", b"/ref/../../outside.b2r")):
        for j, op in enumerate((OPEN_RO, CREATE, CRC32)):
            r = ftp_fields(tel.ftp(10 + 10 * k + 2 * j, op, data=path))
            assert r[2] == NAK and r[5] == bytes((FAIL_ERRNO, errno.EACCES)), (path, op)


def test_over_budget_write_refused(fc: FcHandles) -> None:
    _, tel, _ = fc
    assert ftp_fields(tel.ftp(1, CREATE, data=STAGED.encode()))[2] == ACK
    r = ftp_fields(tel.ftp(3, WRITE, offset=65536 - 100, data=bytes(200)))
    assert r[2] == NAK and r[5] == bytes((FAIL_ERRNO, errno.ENOSPC))
    assert ftp_fields(tel.ftp(5, WRITE, offset=65536 - 200, data=bytes(200)))[2] == ACK


def _used_bytes_and_entries(tel: Peer, seq: int) -> tuple[int, int]:
    """Bytes of the files and number of entries in /ref/, by ListDirectory pages."""
    entries: list[bytes] = []
    while True:
        r = ftp_fields(tel.ftp(seq, LIST, offset=len(entries), data=b"/ref"))
        if r[2] == NAK:
            assert r[5][0] == EOF_
            break
        entries += [e for e in r[5].split(b"\0") if e]
        seq += 2
    used = sum(int(e.split(b"\t")[1]) for e in entries if e.startswith(b"F"))
    return used, len(entries)


def test_the_ref_partition_is_bounded_in_bytes_and_in_files(fc: FcHandles) -> None:
    """Many uploads that each fit the 64 KB table budget cannot fill the flash: the /ref/
    partition holds 256 KB and 32 entries, beyond that ENOSPC; removing a file frees room."""
    _, tel, _ = fc
    used, n_entries = _used_bytes_and_entries(tel, 1)
    seq, k = 10, 0
    room = 256 * 1024 - used
    while room > 0:  # fill the partition exactly, one (sparse) file of <= 64 KB at a time
        size = min(room, 65536)
        assert ftp_fields(tel.ftp(seq, CREATE, data=f"/ref/fill{k}.bin".encode()))[2] == ACK
        r = ftp_fields(tel.ftp(seq + 2, WRITE, offset=size - 1, data=b"x"))
        assert r[2] == ACK, (k, size)
        tel.ftp(seq + 4, TERMINATE)
        room, seq, k = room - size, seq + 6, k + 1
    assert ftp_fields(tel.ftp(seq, CREATE, data=b"/ref/one_more.bin"))[2] == ACK
    r = ftp_fields(tel.ftp(seq + 2, WRITE, offset=0, data=b"y"))
    assert r[2] == NAK and r[5] == bytes((FAIL_ERRNO, errno.ENOSPC))
    tel.ftp(seq + 4, TERMINATE)
    assert ftp_fields(tel.ftp(seq + 6, REMOVE, data=b"/ref/fill0.bin"))[2] == ACK
    assert ftp_fields(tel.ftp(seq + 8, OPEN_WO, data=b"/ref/one_more.bin"))[2] == ACK
    assert ftp_fields(tel.ftp(seq + 10, WRITE, offset=0, data=b"y"))[2] == ACK
    tel.ftp(seq + 12, TERMINATE)

    seq += 20
    _, n_entries = _used_bytes_and_entries(tel, seq)
    for j in range(32 - n_entries):  # empty files up to the entry limit
        assert ftp_fields(tel.ftp(seq + 2, CREATE, data=f"/ref/e{j}".encode()))[2] == ACK
        tel.ftp(seq + 4, TERMINATE)
        seq += 6
    for op, path in ((CREATE, b"/ref/e_last"), (MKDIR, b"/ref/d_last")):
        r = ftp_fields(tel.ftp(seq, op, data=path))
        assert r[2] == NAK and r[5] == bytes((FAIL_ERRNO, errno.ENOSPC)), op
        seq += 2
    assert _used_bytes_and_entries(tel, seq)[1] == 32


def test_nak_codes_and_resend_rule(fc: FcHandles) -> None:
    _, tel, _ = fc
    assert ftp_fields(tel.ftp(1, RESET))[2] == ACK
    r = ftp_fields(tel.ftp(3, OPEN_RO, data=b"/ref/none.b2r"))
    assert r[2] == NAK and r[5] == bytes((FILE_NOT_FOUND,))
    assert ftp_fields(tel.ftp(5, READ, size=10))[5] == bytes((INVALID_SESSION,))
    assert ftp_fields(tel.ftp(7, OPEN_WO, data=b"/ref/a.b2r"))[2] == ACK
    # a retry (same seq) is answered again without opening a second session
    first = tel.ftp(9, OPEN_WO, data=b"/ref/b.b2r")
    again = tel.ftp(9, OPEN_WO, data=b"/ref/b.b2r")
    assert ftp_fields(first)[5] == bytes((NO_SESSIONS,))
    assert bytes(again.payload) == bytes(first.payload)
    assert ftp_fields(tel.ftp(11, TERMINATE))[2] == ACK
    # OpenFileRO retried: still ACK (redoing it would say NoSessionsAvailable)
    r1 = tel.ftp(13, OPEN_RO, data=b"/ref/a.b2r")
    r2 = tel.ftp(13, OPEN_RO, data=b"/ref/a.b2r")
    assert ftp_fields(r1)[2] == ACK and bytes(r2.payload) == bytes(r1.payload)
    assert ftp_fields(tel.ftp(15, TERMINATE))[2] == ACK
    assert ftp_fields(tel.ftp(17, CREATE, data=b"/ref/active.b2r"))[5] == bytes((FILE_PROTECTED,))
    assert ftp_fields(tel.ftp(19, CREATE, data=b"/params.bin"))[5] == bytes((FILE_PROTECTED,))
    assert ftp_fields(tel.ftp(21, MKDIR, data=b"/ref"))[5] == bytes((FILE_PROTECTED,))
    assert ftp_fields(tel.ftp(23, MKDIR, data=b"/ref/d"))[2] == ACK
    assert ftp_fields(tel.ftp(25, MKDIR, data=b"/ref/d"))[5] == bytes((FILE_EXISTS,))
    assert ftp_fields(tel.ftp(27, 99))[5] == bytes((UNKNOWN_COMMAND,))
    assert ftp_fields(tel.ftp(29, REMOVE, data=b"/ref/a.b2r"))[2] == ACK
    assert ftp_fields(tel.ftp(31, REMOVE, data=b"/ref/a.b2r"))[5] == bytes((FILE_NOT_FOUND,))


RMDIR, RENAME, TRUNCATE, BURST = 10, 13, 12, 15


def _other_sender(tel: Peer, sysid: int = 66) -> Any:
    """A second ground system on the same link: its own MAVLink object on the port."""
    return MAV.MAVLink(tel.port, srcSystem=sysid, srcComponent=1)


def _ftp_from(tel: Peer, mav: Any, seq: int, op: int, *, session: int = 0, **kw: Any) -> Any:
    data = kw.get("data", b"")
    head = struct.pack("<HBBBBBBI", seq, session, op, len(data), 0, 0, 0, kw.get("offset", 0))
    payload = (head + data).ljust(251, b"\0")
    mav.send(mav.file_transfer_protocol_encode(0, FC_SYSID, FC_COMPID, list(payload)))
    return tel.wait(
        lambda m: (
            m.get_type() == "FILE_TRANSFER_PROTOCOL"
            and m.target_system == mav.srcSystem
            and struct.unpack_from("<H", bytes(m.payload))[0] == (seq + 1) & 0xFFFF
        )
    )


def test_a_second_sender_cannot_touch_the_first_ones_session_or_cache(
    fc: FcHandles, tmp_path: Path
) -> None:
    """Issue 14 item 4, as it was found: a second system id wrote into the first one's open
    file and terminated it, and got its cached replies."""
    _, tel, _ = fc
    other = _other_sender(tel)
    assert ftp_fields(tel.ftp(1, CREATE, session=7, data=STAGED.encode()))[1:3] == (7, ACK)
    assert ftp_fields(tel.ftp(3, WRITE, session=7, data=b"ground"))[2] == ACK
    # the same seq, session and opcode from the other sender: executed for it, refused
    r = ftp_fields(_ftp_from(tel, other, 3, WRITE, session=7, data=b"EVIL!!"))
    assert r[2] == NAK and r[5] == bytes((INVALID_SESSION,))
    for seq, op in ((5, TERMINATE), (7, RESET)):
        _ftp_from(tel, other, seq, op, session=7)
    r = ftp_fields(_ftp_from(tel, other, 9, CREATE, session=8, data=b"/ref/mine.b2r"))
    assert r[2] == NAK and r[5] == bytes((NO_SESSIONS,))
    assert ftp_fields(tel.ftp(5, WRITE, session=7, offset=6, data=b" only"))[2] == ACK
    assert ftp_fields(tel.ftp(7, TERMINATE, session=7))[2] == ACK
    assert (tmp_path / "flash" / "ref" / "staged.b2r").read_bytes() == b"ground only"
    assert not (tmp_path / "flash" / "ref" / "mine.b2r").exists()


def test_path_errors_are_naks_and_b2fc_keeps_running(fc: FcHandles) -> None:
    """Issue 14 item 1: each of these ended b2fc with a traceback."""
    b2fc, tel, _ = fc
    upload(tel, STAGED, reference_bytes(n=20))
    assert _activate(tel, b2r.identity(reference_bytes(n=20))).result == 0
    for k, (op, path, expected) in enumerate(
        (
            (MKDIR, b"/ref/a/b", bytes((FILE_NOT_FOUND,))),
            (OPEN_RO, b"/ref/active.b2r/x", bytes((FAIL_ERRNO, errno.ENOTDIR))),
            (CRC32, b"/ref/active.b2r/x", bytes((FAIL_ERRNO, errno.ENOTDIR))),
            (RMDIR, b"/ref/active.b2r", bytes((FILE_PROTECTED,))),
            (RENAME, b"/ref/staged.b2r\0/ref/active.b2r", bytes((FILE_PROTECTED,))),
            (TRUNCATE, b"/ref/active.b2r", bytes((FILE_PROTECTED,))),
        )
    ):
        r = ftp_fields(tel.ftp(500 + 2 * k, op, data=path))
        assert r[2] == NAK and r[5] == expected, (op, path)
    assert b2fc.proc.poll() is None
    assert _status(tel, state=2).ref_id == b2r.identity(reference_bytes(n=20))


def test_a_burst_download_of_the_active_table(fc: FcHandles) -> None:
    _, tel, _ = fc
    ref = reference_bytes(n=300)
    seq = upload(tel, STAGED, ref)
    assert _activate(tel, b2r.identity(ref)).result == 0
    r = ftp_fields(tel.ftp(seq, OPEN_RO, session=9, data=b"/ref/active.b2r"))
    assert r[1:3] == (9, ACK) and struct.unpack("<I", r[5])[0] == len(ref)
    head = struct.pack("<HBBBBBBI", seq + 2, 9, BURST, 239, 0, 0, 0, 0).ljust(251, b"\0")
    tel.send(tel.mav.file_transfer_protocol_encode(0, FC_SYSID, FC_COMPID, list(head)))
    got = b""
    while True:
        m = tel.wait(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL")
        seqn, session, opcode, size, req_op, complete, _pad, offset = struct.unpack_from(
            "<HBBBBBBI", bytes(m.payload)
        )
        assert (session, opcode, req_op, offset) == (9, ACK, BURST, len(got))
        assert seqn == (seq + 3 + len(got) // 239) & 0xFFFF
        got += bytes(m.payload)[12 : 12 + size]
        if complete:
            break
    assert got == ref
    assert ftp_fields(tel.ftp(seq + 300, TERMINATE, session=9))[2] == ACK
