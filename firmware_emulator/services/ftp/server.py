"""The FTP server's state: the open session, the burst in progress, the senders' resend caches.

Sessions follow ArduPilot's ``GCS_FTP`` (the client picks the session id; the server adopts
the id of the open request and echoes it in every reply), bound to the sender
``(sysid, compid)`` that opened it. One file may be open at a time, by one sender:

* an open (OpenFileRO, CreateFile, OpenFileWO) while a session is open is
  ``NoSessionsAvailable``, whoever asks, unless the open session has been idle for
  :data:`SESSION_IDLE_US` (ArduPilot's ``FTP_SESSION_TIMEOUT``): then it is closed (counted in
  ``sessions_expired``) and the new one opened, so a client that died cannot lock the
  others out;
* ReadFile, BurstReadFile, WriteFile and TerminateSession act on the open session only when
  its owner sends them with its id; anything else is ``InvalidSession`` and changes nothing;
* ResetSessions closes the sender's own session only (always ACK);
* the other opcodes need no session and answer with the request's session id.

Retries: a request whose (session, seq, opcode) equal the sender's previous one is answered
with that reply again, byte for byte, without redoing it. Each sender has its own entry
(:data:`RESEND_SENDERS` of them, least recently used dropped first, the open session's
owner never), so another sender's request never reads or replaces it. Not cached: a
BurstReadFile (repeated, the stream restarts) and a ``NoSessionsAvailable`` answer (the retry
of a refused open is looked at again, as ArduPilot does).

BurstReadFile streams the open read session from ``offset`` in packets of ``size`` bytes
(239 when 0): ACKs with ``req_opcode`` BurstReadFile and sequence numbers counting up from the
request's plus one; a short packet has ``burst_complete`` set and ends the stream (EOF), and
after a full last packet a NAK EOF (offset = file size) does, as ArduPilot sends them. A
burst is at most :data:`BURST_MAX_PACKETS` packets: the last one has ``burst_complete`` set
and the client asks for the next (PX4 stops every 35,000 bytes): pymavlink's ``mavftp``
gives a transfer up after 3.7 s without sending anything, and a whole 64 KiB file is 5.7 s
of a 115200 baud line. The firmware pulls packets with :meth:`FtpServer.next_burst` when
its TX queue has room.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field

from firmware_emulator.board import REF_PARTITION_BYTES, REF_PARTITION_ENTRIES, REF_STORE_BYTES
from firmware_emulator.board.flash import FlashFile, FlashStore
from firmware_emulator.services.ftp.files import FtpCounters, FtpFiles, Nak, rename_paths
from protocols.ftp import MAX_DATA, FtpError, FtpPayload, ListEntry, file_crc32
from protocols.ftp import FtpOpcode as Op

PAYLOAD_LEN = 251
Sender = tuple[int, int]  # (sysid, compid)

#: A session idle this long (board time) may be closed for another open (ArduPilot: 3 s).
SESSION_IDLE_US = 3_000_000
#: Packets of one burst (1.5 s of a 115200 baud line at 239 bytes each).
BURST_MAX_PACKETS = 64
#: A read session whose last burst packet left this recently is still bursting (the client
#: asks for the next burst): the gap counts as part of the transfer.
BURST_GAP_US = 100_000
#: Senders whose last reply is kept for a resend.
RESEND_SENDERS = 4
#: Largest FILE_TRANSFER_PROTOCOL frame on the wire: 251 + 3 payload bytes, 12 of MAVLink 2
#: framing, 13 of signature.
FRAME_MAX_BYTES = 254 + 12 + 13
#: What the server keeps in RAM on the F429 (a test checks it fits ``board.FTP_RAM_BYTES``).
RAM_BYTES = {
    "request + reply buffers (2 x 251 B)": 2 * PAYLOAD_LEN,
    f"resend cache ({RESEND_SENDERS} senders x (251 B reply + 8 B key))": RESEND_SENDERS * 259,
    "open session (owner, id, mode, file handle, size, budget, idle time)": 24,
    "burst (target, session, seq, offset, packet size, count)": 13,
}

_OPENS = frozenset({Op.OPEN_FILE_RO, Op.CREATE_FILE, Op.OPEN_FILE_WO})
_IN_SESSION = frozenset({Op.READ_FILE, Op.BURST_READ_FILE, Op.WRITE_FILE, Op.TERMINATE_SESSION})


@dataclass
class _Session:
    owner: Sender
    id: int
    path: str
    last_us: int
    data: bytes | None = None  # read session: the file at open
    file: FlashFile | None = None  # write session
    others: int = 0  # write session: bytes of every other file under /ref/ at open


@dataclass
class _Burst:
    session: _Session
    seq: int  # of the next packet
    offset: int
    size: int  # bytes per packet
    sent: int = 0  # packets so far


@dataclass(frozen=True, slots=True)
class BurstPacket:
    """One packet of a burst, for ``to`` (sysid, compid)."""

    to: Sender
    payload: bytes


def _reply(req: FtpPayload, opcode: Op, *, data: bytes = b"", offset: int = 0) -> bytes:
    seq = (req.seq + 1) & 0xFFFF
    p = FtpPayload(seq, req.session, opcode, len(data), req.opcode, 0, offset, data)
    return p.encode().ljust(PAYLOAD_LEN, b"\0")


@dataclass
class FtpServer:
    """``handle(payload, sender, now_us) -> reply | None`` and the burst's packets.

    ``rom`` is a read-only mount: ``{absolute path outside /ref/: bytes}``, readable and
    listed like flash files, refused (FileProtected) to every write.
    """

    flash: FlashStore
    rom: Mapping[str, bytes] = field(default_factory=dict)
    budget: int = REF_STORE_BYTES
    partition_bytes: int = REF_PARTITION_BYTES
    partition_entries: int = REF_PARTITION_ENTRIES
    counters: FtpCounters = field(default_factory=FtpCounters)

    def __post_init__(self) -> None:
        self.files = FtpFiles(
            self.flash,
            self.counters,
            self.rom,
            budget=self.budget,
            partition_bytes=self.partition_bytes,
            partition_entries=self.partition_entries,
        )
        self._session: _Session | None = None
        self._burst: _Burst | None = None
        self._bursts_sent = False  # the open session has streamed
        self._cache: OrderedDict[Sender, tuple[tuple[int, int, int], bytes]] = OrderedDict()

    # --- requests ---------------------------------------------------------------------------
    def handle(self, payload: bytes, sender: Sender, now_us: int) -> bytes | None:
        """The reply to one request payload from ``sender`` (None: nothing to answer)."""
        req = FtpPayload.decode(bytes(payload))
        c = self.counters
        if req.opcode in (Op.ACK, Op.NAK):
            c.ignored += 1  # another server's reply, or an echo: never answered
            return None
        key = (req.session, req.seq, req.opcode)
        cached = self._cache.get(sender)
        if cached is not None and cached[0] == key and req.opcode != Op.BURST_READ_FILE:
            c.resends += 1
            self._cache.move_to_end(sender)
            return cached[1]
        c.requests += 1
        try:
            reply = self._dispatch(req, sender, now_us)
        except Nak as nak:
            c.naks += 1
            reply = _reply(req, Op.NAK, data=nak.body())
            if nak.code == FtpError.NO_SESSIONS_AVAILABLE:
                return reply
        else:
            if reply is None:
                return None  # a burst started: its packets are the answer
            c.acks += 1
        self._remember(sender, key, reply)
        return reply

    def _remember(self, sender: Sender, key: tuple[int, int, int], reply: bytes) -> None:
        self._cache[sender] = (key, reply)
        self._cache.move_to_end(sender)
        owner = self._session.owner if self._session is not None else None
        for s in list(self._cache):
            if len(self._cache) <= RESEND_SENDERS:
                break
            if s != owner:
                del self._cache[s]

    def _dispatch(self, req: FtpPayload, sender: Sender, now_us: int) -> bytes | None:
        op = req.opcode
        if req.size > MAX_DATA:
            raise Nak(FtpError.INVALID_DATA_SIZE)
        if op == Op.NONE:
            return _reply(req, Op.ACK)
        if op == Op.RESET_SESSIONS:
            s = self._session
            if s is not None and s.owner == sender:
                self._close()
            return _reply(req, Op.ACK)
        if op in _OPENS:
            return self._open(req, sender, now_us)
        if op in _IN_SESSION:
            return self._in_session(req, self._own_session(req, sender, now_us))
        return self._stateless(req)

    def _stateless(self, req: FtpPayload) -> bytes:
        files, op, raw = self.files, req.opcode, req.data[: req.size]
        if op == Op.LIST_DIRECTORY:
            return self._list(req, files.listing(files.resolve(raw)))
        if op == Op.CALC_FILE_CRC32:
            data = files.read(files.resolve(raw))
            return _reply(req, Op.ACK, data=file_crc32(data).to_bytes(4, "little"))
        if op == Op.REMOVE_FILE:
            files.remove(files.resolve(raw))
        elif op == Op.REMOVE_DIRECTORY:
            files.rmdir(files.resolve(raw))
        elif op == Op.CREATE_DIRECTORY:
            files.mkdir(files.resolve(raw))
        elif op == Op.TRUNCATE_FILE:
            files.truncate(files.resolve(raw), req.offset)
        elif op == Op.RENAME:
            old, new = rename_paths(raw)
            files.rename(files.resolve(old.encode()), files.resolve(new.encode()))
        else:
            raise Nak(FtpError.UNKNOWN_COMMAND)
        return _reply(req, Op.ACK)

    def _list(self, req: FtpPayload, entries: list[ListEntry]) -> bytes:
        if req.offset >= len(entries):
            raise Nak(FtpError.EOF)
        out = b""
        for e in entries[req.offset :]:
            enc = e.encode()
            if len(out) + len(enc) > MAX_DATA:
                break
            out += enc
        return _reply(req, Op.ACK, data=out, offset=req.offset)

    # --- sessions ---------------------------------------------------------------------------
    def _open(self, req: FtpPayload, sender: Sender, now_us: int) -> bytes:
        files = self.files
        path = files.resolve(req.data[: req.size])
        s = self._session
        if s is not None:
            if now_us - s.last_us < SESSION_IDLE_US:
                self.counters.sessions_refused += 1
                raise Nak(FtpError.NO_SESSIONS_AVAILABLE)
            self.counters.sessions_expired += 1
            self._close()
        if req.opcode == Op.OPEN_FILE_RO:
            data = files.read(path)
            self._session = _Session(sender, req.session, path, now_us, data=data)
            return _reply(req, Op.ACK, data=len(data).to_bytes(4, "little"))
        f, others = files.open_write(path, truncate=req.opcode == Op.CREATE_FILE)
        self._session = _Session(sender, req.session, path, now_us, file=f, others=others)
        return _reply(req, Op.ACK)

    def _own_session(self, req: FtpPayload, sender: Sender, now_us: int) -> _Session:
        s = self._session
        if s is None or s.owner != sender or s.id != req.session:
            self.counters.invalid_session += 1
            raise Nak(FtpError.INVALID_SESSION)
        s.last_us = now_us
        return s

    def _in_session(self, req: FtpPayload, s: _Session) -> bytes | None:
        op = req.opcode
        if op == Op.TERMINATE_SESSION:
            failed = self._close()
            if failed is not None:
                raise Nak.from_os(failed)
            return _reply(req, Op.ACK)
        if op == Op.WRITE_FILE:
            if s.file is None:
                raise Nak(FtpError.FAIL)
            self.files.write(s.file, s.others, req.offset, req.data[: req.size])
            return _reply(req, Op.ACK, offset=req.offset)
        if s.data is None:
            raise Nak(FtpError.FAIL)  # a read on a write session
        if req.offset >= len(s.data):
            raise Nak(FtpError.EOF)
        n = req.size or MAX_DATA
        if op == Op.BURST_READ_FILE:
            self._burst = _Burst(s, (req.seq + 1) & 0xFFFF, req.offset, n)
            self._bursts_sent = True
            return None
        return _reply(req, Op.ACK, data=s.data[req.offset : req.offset + n], offset=req.offset)

    def _close(self) -> OSError | None:
        """Close the open session; a failed sync of its file is returned (and counted):
        TerminateSession answers it, a reset or a takeover goes on (as ArduPilot's)."""
        s, self._session, self._burst = self._session, None, None
        self._bursts_sent = False
        if s is not None and s.file is not None:
            try:
                s.file.close()
            except OSError as exc:
                self.counters.flash_errors += 1
                return exc
        return None

    def close(self) -> None:
        """Close the open session (reboot, shutdown)."""
        self._close()

    # --- burst ------------------------------------------------------------------------------
    def streaming(self) -> bool:
        """A burst is in progress: :meth:`next_burst` has packets."""
        return self._burst is not None

    def transferring(self, now_us: int) -> bool:
        """A download by bursts is in progress: a burst, or the gap before the next one
        (the firmware lets it have the link outside flight)."""
        s = self._session
        recent = s is not None and s.data is not None and now_us - s.last_us < BURST_GAP_US
        return self._burst is not None or (recent and self._bursts_sent)

    def next_burst(self, now_us: int) -> BurstPacket | None:
        """The burst's next packet (None when there is no burst)."""
        b = self._burst
        if b is None:
            return None
        s = b.session
        assert s.data is not None
        s.last_us = now_us
        chunk = s.data[b.offset : b.offset + b.size]
        if not chunk:  # the last packet was full: EOF
            body = Nak(FtpError.EOF).body()
            p = FtpPayload(b.seq, s.id, Op.NAK, len(body), Op.BURST_READ_FILE, 0, b.offset, body)
            self._burst = None
        else:
            b.sent += 1
            end = len(chunk) < b.size or b.sent == BURST_MAX_PACKETS
            p = FtpPayload(
                b.seq, s.id, Op.ACK, len(chunk), Op.BURST_READ_FILE, int(end), b.offset, chunk
            )
            b.seq, b.offset = (b.seq + 1) & 0xFFFF, b.offset + len(chunk)
            if end:
                self._burst = None
        self.counters.burst_packets += 1
        return BurstPacket(s.owner, p.encode().ljust(PAYLOAD_LEN, b"\0"))
