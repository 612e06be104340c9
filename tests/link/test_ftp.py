"""The FTP upload state machine against a scripted pymavlink peer on a virtual-time link."""

from __future__ import annotations

import os
import random
from typing import Any

import pytest

from groundstation.errors import LinkTimeout
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import FtpDownload, FtpList, FtpRefused, FtpUpload
from groundstation.link.messages import FileTransferProtocol
from protocols.ftp import FtpOpcode as Op
from protocols.ftp import FtpPayload, ListEntry
from tests.link.peer import Peer, SimLink, mavlink_crc32

PATH = "/ref/staged.b2r"
DATA = random.Random(7).randbytes(48156)  # the size of a 2,000 x 6 reference


def upload(peer: Peer, data: bytes = DATA, **kw: object) -> tuple[object, FtpUpload, SimLink]:
    sim_kw = {k: kw.pop(k) for k in ("drop_up", "drop_down") if k in kw}
    sim = SimLink(peer, **sim_kw)  # type: ignore[arg-type]
    up = FtpUpload(data, PATH, baud=115200, **kw)  # type: ignore[arg-type]
    return sim.run(up), up, sim


def test_clean_upload_is_bit_identical_paced_and_never_retries() -> None:
    peer = Peer()
    progress: list[tuple[int, int]] = []
    res, _, _ = upload(peer, on_progress=lambda d, t: progress.append((d, t)))
    assert bytes(peer.ftp.files[PATH]) == DATA
    assert res.crc32 == mavlink_crc32(DATA)  # type: ignore[attr-defined]
    # the ACK timers start when a frame has left the wire: no spurious re-sends
    assert res.retransmissions == 0 and res.timeouts == 0  # type: ignore[attr-defined]
    # 48156 bytes at 115200 baud: 4.18 s raw; framing and the round trips add ~12 %
    assert 4.18 < res.elapsed_s < 4.18 / 0.85  # type: ignore[attr-defined]
    assert [d for d, _ in progress] == sorted(d for d, _ in progress)
    assert progress[-1] == (len(DATA), len(DATA))
    ops = peer.ftp.requests
    assert ops[0] == Op.CREATE_FILE and ops[-2:] == [
        Op.TERMINATE_SESSION,
        Op.CALC_FILE_CRC32,
    ]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_lost_frames_both_ways_are_recovered(seed: int) -> None:
    rng = random.Random(seed)
    peer = Peer()
    res, _, _ = upload(
        peer,
        drop_up=lambda i, f: rng.random() < 0.15,
        drop_down=lambda i, f: rng.random() < 0.15,
    )
    assert bytes(peer.ftp.files[PATH]) == DATA
    assert res.retransmissions > 0  # type: ignore[attr-defined]


def test_lost_replies_to_control_requests_are_retried_with_the_same_seq() -> None:
    peer = Peer()
    down: list[bytes] = []

    def drop_down(i: int, frame: bytes) -> bool:
        down.append(frame)
        return i in (0, 1)  # the first two CreateFile ACKs are lost

    res, _, _ = upload(peer, drop_down=drop_down)
    assert bytes(peer.ftp.files[PATH]) == DATA
    assert peer.ftp.requests[:3] == [Op.CREATE_FILE] * 3
    seqs = [
        m.payload[0] | m.payload[1] << 8
        for m in peer.received
        if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.payload[3] == Op.CREATE_FILE
    ]
    assert seqs == [seqs[0]] * 3  # a retry repeats the sequence number
    assert res.timeouts == 2  # type: ignore[attr-defined]


def test_write_nak_fails_with_the_servers_reason_and_frees_the_session() -> None:
    peer = Peer()
    peer.ftp.nak_write_at = 239 * 10
    with pytest.raises(FtpRefused, match=r"WriteFile at offset 2390: FAIL_ERRNO \(errno 28\)"):
        upload(peer)
    assert peer.ftp.requests[-1] == Op.TERMINATE_SESSION
    assert peer.ftp.session_path is None


def test_crc_mismatch_is_reported() -> None:
    peer = Peer()
    original = peer.ftp._do

    def corrupt(seq: int, session: int, op: int, *, size: int, offset: int, data: bytes) -> bytes:
        if op == Op.WRITE_FILE and offset == 0:
            data = b"\xff" + data[1:]
        return original(seq, session, op, size=size, offset=offset, data=data)

    peer.ftp._do = corrupt  # type: ignore[method-assign]
    with pytest.raises(FtpRefused, match=r"CRC32 .* on the flight computer, .* locally"):
        upload(peer)


def test_a_silent_peer_gives_up_after_six_retries() -> None:
    peer = Peer()
    peer.on_message = lambda msg: []  # never answers
    sim = SimLink(peer)
    up = FtpUpload(DATA, PATH, baud=115200)
    with pytest.raises(LinkTimeout, match="CREATE_FILE after 6 retries"):
        sim.run(up)
    creates = [m for m in peer.received if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert len(creates) == 7
    # the 50 ms ACK timeout, three times, then doubled per silent try (capped at 1 s)
    waited = sum(min(0.05 * 2 ** max(k - 2, 0), 1.0) for k in range(7))
    assert waited == pytest.approx(0.05 * 3 + 0.1 + 0.2 + 0.4 + 0.8)
    assert waited < sim.now < waited + 0.05


def _answered_by_heartbeats(peer: Peer, op: Op, lost: int, offset: int | None = None) -> list[int]:
    """The peer answers the first ``lost`` requests ``op`` (at ``offset``, if given) with a
    HEARTBEAT only (it is alive, its FTP reply is lost); later ones normally. Returns the
    count of such requests seen."""
    seen = [0]

    def respond(msg: Any) -> list[Any]:
        if msg.get_type() == "FILE_TRANSFER_PROTOCOL":
            req = FtpPayload.decode(bytes(msg.payload))
            if req.opcode == op and offset in (None, req.offset):
                seen[0] += 1
                if seen[0] <= lost:
                    return [peer.m.MAVLink_heartbeat_message(2, 0, 0, 0, 4, 3)]
        return peer.default_respond(msg)

    peer.on_message = respond
    return seen


def test_control_requests_lost_on_a_live_link_are_retried_past_the_silence_limit() -> None:
    # a CRC reply lost 10 times while the flight computer is heard: not silence (6 retries)
    peer = Peer()
    seen = _answered_by_heartbeats(peer, Op.CALC_FILE_CRC32, lost=10)
    res, up, _ = upload(peer, data=DATA[:2000])
    assert seen[0] == 11 and res.crc32 == mavlink_crc32(DATA[:2000])  # type: ignore[attr-defined]
    assert up.retransmissions >= 10


def test_the_last_write_lost_on_a_live_link_is_retried_past_the_silence_limit() -> None:
    # the only write in flight, its ACK lost 10 times behind heartbeats (no other ACK comes)
    peer = Peer()
    data = DATA[:2000]
    seen = _answered_by_heartbeats(peer, Op.WRITE_FILE, lost=10, offset=len(data) - 16)
    res, _, _ = upload(peer, data=data, chunk_size=16, adaptive=False)
    assert seen[0] == 11 and bytes(peer.ftp.files[PATH]) == data
    assert res.crc32 == mavlink_crc32(data)  # type: ignore[attr-defined]


def test_a_live_flight_computer_whose_ftp_never_answers_fails_with_that_cause() -> None:
    peer = Peer()
    seen = _answered_by_heartbeats(peer, Op.CALC_FILE_CRC32, lost=10**6)
    sim = SimLink(peer)
    with pytest.raises(LinkTimeout, match="CALC_FILE_CRC32 in 16 sends while the flight computer"):
        sim.run(FtpUpload(DATA[:2000], PATH, baud=115200))
    assert seen[0] == 16
    # heard all along: no backoff, 16 CRC timeouts of 0.5 s after a 0.2 s upload
    assert 16 * 0.5 < sim.now < 16 * 0.5 + 0.5


def test_a_peer_that_stops_mid_upload_fails_on_silence() -> None:
    peer = Peer()
    seen = [0]
    inner = peer.default_respond

    def respond(msg: object) -> list[object]:
        seen[0] += 1
        return inner(msg) if seen[0] <= 40 else []

    peer.on_message = respond
    sim = SimLink(peer)
    up = FtpUpload(DATA, PATH, baud=115200)
    with pytest.raises(LinkTimeout, match=r"WriteFile at offset .* after 6 retries"):
        sim.run(up)
    assert 0 < up.acked_bytes < len(DATA)


def test_existing_file_and_busy_session_are_handled() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(b"old")
    peer.ftp.create_exists_nak = True
    upload(peer)
    assert bytes(peer.ftp.files[PATH]) == DATA
    assert peer.ftp.requests[:3] == [
        Op.CREATE_FILE,
        Op.REMOVE_FILE,
        Op.CREATE_FILE,
    ]

    # a session left open: NAK NoSessionsAvailable, then ResetSessions and CreateFile again
    peer = Peer()
    answers = iter([bytes([5])])
    original = peer.ftp._do

    def busy(seq: int, session: int, op: int, *, size: int, offset: int, data: bytes) -> bytes:
        if op == Op.CREATE_FILE:
            code = next(answers, None)
            if code is not None:
                return peer.ftp._reply(seq, 0, op, nak=code[0])
        if op == Op.RESET_SESSIONS:
            return peer.ftp._reply(seq, 0, op)
        return original(seq, session, op, size=size, offset=offset, data=data)

    peer.ftp._do = busy  # type: ignore[method-assign]
    upload(peer, data=DATA[:1000])
    assert peer.ftp.requests[:3] == [
        Op.CREATE_FILE,
        Op.RESET_SESSIONS,
        Op.CREATE_FILE,
    ]
    assert bytes(peer.ftp.files[PATH]) == DATA[:1000]


def test_empty_and_tiny_files() -> None:
    for data in (b"", b"x", os.urandom(240)):
        peer = Peer()
        upload(peer, data=data)
        assert bytes(peer.ftp.files[PATH]) == data


def test_replies_from_elsewhere_are_ignored() -> None:
    up = FtpUpload(b"abc", PATH)
    (create,) = up.start(0.0)
    assert isinstance(create, FileTransferProtocol)
    req = FtpPayload.decode(create.payload)
    ack = FtpPayload(req.seq + 1, 0, Op.ACK, req_opcode=Op.CREATE_FILE).encode()
    stranger = MessageEvent(FileTransferProtocol(0, 255, 190, ack), 7, 1, 0, False, 0.0)
    assert up.handle(stranger, 0.01) == [] and up.phase == "create"
    other_gcs = MessageEvent(FileTransferProtocol(0, 254, 190, ack), 1, 1, 0, False, 0.0)
    assert up.handle(other_gcs, 0.01) == [] and up.phase == "create"
    ours = MessageEvent(FileTransferProtocol(0, 255, 190, ack), 1, 1, 0, False, 0.0)
    out = up.handle(ours, 0.01)
    assert up.phase == "write" and len(out) == 1


# --- downloads ---------------------------------------------------------------------------


def download(peer: Peer, path: str = PATH, **kw: Any) -> tuple[Any, FtpDownload, SimLink]:
    sim_kw = {k: kw.pop(k) for k in ("drop_up", "drop_down", "faults_down") if k in kw}
    sim = SimLink(peer, **sim_kw)
    down = FtpDownload(path, baud=115200, **kw)
    return sim.run(down), down, sim


def test_clean_download_is_one_burst_near_the_line_rate() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA)
    progress: list[int] = []
    res, _, _ = download(peer, on_progress=lambda d, t: progress.append(d))
    assert res.data == DATA and res.crc32 == mavlink_crc32(DATA)
    assert res.bursts == 1 and res.packets == -(-len(DATA) // 239)
    assert res.retransmissions == 0 and res.timeouts == 0
    # 48156 bytes at 115200 baud: 4.18 s raw; 27 framing bytes per 239 and 3 round trips
    assert 4.18 / 0.898 < res.elapsed_s < 4.18 / 0.85
    assert progress == sorted(progress) and progress[-1] == len(DATA)
    assert peer.ftp.requests == [Op.OPEN_FILE_RO, Op.BURST_READ_FILE, Op.TERMINATE_SESSION,
                                 Op.CALC_FILE_CRC32]  # fmt: skip


def test_bursts_a_server_ends_early_are_continued_where_they_stopped() -> None:
    peer = Peer()
    peer.ftp.burst_packets = 50  # a server ending bursts early (PX4 every 35,000 bytes)
    peer.ftp.files[PATH] = bytearray(DATA)
    res, _, _ = download(peer)
    assert res.data == DATA and res.bursts == 5 and Op.READ_FILE not in peer.ftp.requests
    offsets = [
        FtpPayload.decode(bytes(m.payload)).offset
        for m in peer.received
        if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.payload[3] == Op.BURST_READ_FILE
    ]
    assert offsets == [239 * 50 * k for k in range(5)]


@pytest.mark.parametrize("size", [0, 1, 238, 239, 240, 239 * 7, 239 * 7 + 1])
def test_downloads_of_every_size_around_the_packet(size: int) -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA[:size])
    res, _, _ = download(peer)
    assert res.data == DATA[:size]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_lost_packets_both_ways_are_recovered(seed: int) -> None:
    rng = random.Random(seed)
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA)
    res, _, _ = download(
        peer, drop_up=lambda i, f: rng.random() < 0.15, drop_down=lambda i, f: rng.random() < 0.15
    )
    assert res.data == DATA and res.retransmissions > 0
    assert Op.READ_FILE in peer.ftp.requests  # holes were read


def test_a_stream_cut_short_is_completed_by_reads_of_the_rest() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA)
    # the downlink loses 80 frames in a row from the 20th on: 1.8 s without a packet
    res, _, _ = download(peer, drop_down=lambda i, f: 20 <= i < 100)
    assert res.data == DATA and res.bursts == 1
    reads = [
        FtpPayload.decode(bytes(m.payload))
        for m in peer.received
        if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.payload[3] == Op.READ_FILE
    ]
    # one read in flight until the downlink answers (it still carries the stream's tail),
    # then a window of reads of exactly the hole: the 80 packets lost
    assert reads[0].offset == 239 * 19
    assert sorted({r.offset for r in reads}) == [239 * k for k in range(19, 99)]
    # the stream's 203 frames (4.7 s, the fade included), then 80 reads (1.85 s)
    assert res.elapsed_s < 4.7 + 1.85 + 0.5


def test_a_server_without_bursts_is_read_by_readfile() -> None:
    peer = Peer()
    peer.ftp.burst = False
    peer.ftp.files[PATH] = bytearray(DATA[:5000])
    res, _, _ = download(peer)
    assert res.data == DATA[:5000] and res.packets == 0
    assert peer.ftp.requests.count(Op.READ_FILE) == -(-5000 // 239)


def test_download_refusals_name_the_cause() -> None:
    with pytest.raises(FtpRefused, match=r"OpenFileRO /ref/none.b2r: FILE_NOT_FOUND"):
        download(Peer(), "/ref/none.b2r")
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA[:1000])
    with pytest.raises(FtpRefused, match=r"1000 bytes on the flight computer, more than the 999"):
        download(peer, max_size=999)
    assert peer.ftp.session_path is None  # the session was closed

    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA[:1000])
    original = peer.ftp._do

    def changed(seq: int, session: int, op: int, *, size: int, offset: int, data: bytes) -> Any:
        if op == Op.CALC_FILE_CRC32:
            peer.ftp.files[PATH][0] ^= 1  # the file changed after it was read
        return original(seq, session, op, size=size, offset=offset, data=data)

    peer.ftp._do = changed  # type: ignore[method-assign]
    with pytest.raises(FtpRefused, match=r"changed during the download"):
        download(peer)


def test_a_server_that_ignores_bursts_is_read_after_one_stall() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA[:3000])
    inner = peer.default_respond

    def respond(msg: Any) -> list[Any]:
        if msg.get_type() == "FILE_TRANSFER_PROTOCOL" and msg.payload[3] == Op.BURST_READ_FILE:
            return []  # the burst never comes
        return inner(msg)

    peer.on_message = respond
    res, _, sim = download(peer)
    assert res.data == DATA[:3000] and res.packets == 0 and res.timeouts == 1
    assert sim.now < 0.25 + 1.0  # one stall timer, then reads at the line rate


def test_a_peer_silent_after_the_open_fails_after_six_retries() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA)
    inner = peer.default_respond

    def respond(msg: Any) -> list[Any]:
        if msg.get_type() == "FILE_TRANSFER_PROTOCOL" and msg.payload[3] != Op.OPEN_FILE_RO:
            return []
        return inner(msg)

    peer.on_message = respond
    with pytest.raises(LinkTimeout, match=r"no FTP ACK for ReadFile at offset 0 after 6 retries"):
        download(peer)


def test_a_listing_is_paged_until_eof() -> None:
    peer = Peer()
    for k in range(7):
        peer.ftp.files[f"/ref/f{k}.b2r"] = bytearray(k)
    sim = SimLink(peer)
    entries = sim.run(FtpList("/ref", baud=115200))
    assert entries == [ListEntry("F", f"f{k}.b2r", k) for k in range(7)]
    lists = [
        FtpPayload.decode(bytes(m.payload)).offset
        for m in peer.received
        if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.payload[3] == Op.LIST_DIRECTORY
    ]
    assert lists == [0, 2, 4, 6, 7]  # each page from the next index; EOF at the end


def test_a_file_that_shrinks_during_the_download_is_refused_with_that_cause() -> None:
    peer = Peer()
    peer.ftp.files[PATH] = bytearray(DATA[:5000])
    original = peer.ftp._do

    def shrinks(seq: int, session: int, op: int, *, size: int, offset: int, data: bytes) -> Any:
        out = original(seq, session, op, size=size, offset=offset, data=data)
        if op == Op.OPEN_FILE_RO:
            del peer.ftp.files[PATH][3000:]  # after the open announced 5000 bytes
        return out

    peer.ftp._do = shrinks  # type: ignore[method-assign]
    with pytest.raises(FtpRefused, match=r"ends at 3000 .* not at the 5000 bytes it announced"):
        download(peer)


def test_a_server_whose_reads_bring_nothing_is_given_up_on() -> None:
    peer = Peer()
    peer.ftp.burst = False
    peer.ftp.files[PATH] = bytearray(DATA[:1000])
    original = peer.ftp._do

    def empty(seq: int, session: int, op: int, *, size: int, offset: int, data: bytes) -> Any:
        if op == Op.READ_FILE:  # an ACK without data, inside the file
            return peer.ftp._reply(seq, session, op, offset=offset)
        return original(seq, session, op, size=size, offset=offset, data=data)

    peer.ftp._do = empty  # type: ignore[method-assign]
    with pytest.raises(FtpRefused, match=r"answers reads of /ref/staged.b2r without data"):
        download(peer)
