"""A scripted flight-computer peer built on pymavlink alone (an independent implementation
of the other end), and a virtual-time simulation of a serial link between it and a
ground-station service.

The peer parses with pymavlink's own ``parse_buffer`` and packs its replies with the
generated ``*_encode(...).pack(mav)``; nothing of ``groundstation.link`` is used on its side.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from groundstation.hil.line import DuplexLink, FaultConfig, VirtualClock
from groundstation.link.codec import MavCodec
from groundstation.link.events import MessageEvent
from groundstation.link.service import Service
from protocols import dialect

FTP_HDR = struct.Struct("<HBBBBBxI")


def _crc_table() -> list[int]:
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ (0xEDB88320 if c & 1 else 0)
        table.append(c)
    return table


_CRC_TABLE = _crc_table()


def mavlink_crc32(data: bytes) -> int:
    """CalcFileCRC32 as the spec defines it (mavlink.io/en/guide/crc.html): reflected
    0xEDB88320, initial value 0, no final XOR; table-driven, written out independently."""
    crc = 0
    for b in data:
        crc = _CRC_TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc


def pym() -> Any:
    return dialect.load()


@dataclass
class PeerFtp:
    """A minimal MAVLink FTP server (one session) over an in-memory file system, written
    from the spec: writes, reads, and bursts as ArduPilot streams them (``burst=False``: a
    server without BurstReadFile, which answers it UnknownCommand)."""

    files: dict[str, bytearray] = field(default_factory=dict)
    session_path: str | None = None
    session_id: int | None = None
    last_req_seq: int | None = None
    last_reply: list[bytes] | None = None
    nak_write_at: int | None = None  # offset whose WriteFile gets NAK FailErrno
    create_exists_nak: bool = False
    burst: bool = True
    burst_packets: int | None = None  # a burst ends after so many (as PX4 ends them)
    list_page: int = 2  # ListDirectory entries per reply
    requests: list[int] = field(default_factory=list)  # opcodes seen

    def handle(self, payload: bytes) -> list[bytes]:
        seq, session, op, size, _req, _burst, offset = FTP_HDR.unpack_from(payload)
        data = bytes(payload[12 : 12 + size])
        self.requests.append(op)
        if seq == self.last_req_seq and self.last_reply is not None and op != 15:
            return self.last_reply
        reply = self._do(seq, session, op, size=size, offset=offset, data=data)
        self.last_req_seq, self.last_reply = seq, reply
        return reply

    def _reply(
        self,
        seq: int,
        session: int,
        req: int,
        *,
        nak: int | None = None,
        data: bytes = b"",
        offset: int = 0,
        burst_complete: int = 0,
    ) -> list[bytes]:
        if nak is not None:
            data = bytes([nak])
        opcode = 129 if nak is not None else 128
        head = FTP_HDR.pack((seq + 1) & 0xFFFF, session, opcode, len(data), req, burst_complete,
                            offset)  # fmt: skip
        return [head + data]

    def _do(
        self, seq: int, session: int, op: int, *, size: int, offset: int, data: bytes
    ) -> list[bytes]:
        path = data.rstrip(b"\0").decode() if op in (3, 4, 6, 8, 14) else ""
        if op == 3:  # ListDirectory: the files under path, list_page per reply
            names = sorted(n for n in self.files if n.startswith(path.rstrip("/") + "/"))
            page = names[offset : offset + self.list_page]
            if not page:
                return self._reply(seq, session, op, nak=6)
            body = b"".join(
                f"F{n.rsplit('/', 1)[1]}\t{len(self.files[n])}\0".encode() for n in page
            )
            return self._reply(seq, session, op, data=body, offset=offset)
        if op == 6:  # CreateFile
            if path in self.files and self.create_exists_nak:
                return self._reply(seq, 0, op, nak=8)
            self.files[path] = bytearray()
            self.session_path, self.session_id = path, 3
            return self._reply(seq, 3, op)  # allocates session 3, as a PX4-like server would
        if op == 4:  # OpenFileRO: adopts the client's session id, as ArduPilot does
            if path not in self.files:
                return self._reply(seq, session, op, nak=10)
            self.session_path, self.session_id = path, session
            return self._reply(seq, session, op, data=struct.pack("<I", len(self.files[path])))
        if op == 8:  # RemoveFile
            if path not in self.files:
                return self._reply(seq, 0, op, nak=10)
            del self.files[path]
            return self._reply(seq, 0, op)
        if op in (5, 7, 15) and (self.session_path is None or session != self.session_id):
            return self._reply(seq, session, op, nak=4)
        f = self.files[self.session_path] if self.session_path is not None else bytearray()
        if op == 7:  # WriteFile
            if self.nak_write_at == offset:
                # NAK FailErrno, errno 28 (ENOSPC)
                return [FTP_HDR.pack((seq + 1) & 0xFFFF, session, 129, 2, op, 0, offset) + bytes(
                    [2, 28]
                )]  # fmt: skip
            if len(f) < offset + size:
                f.extend(b"\0" * (offset + size - len(f)))
            f[offset : offset + size] = data
            return self._reply(seq, session, op, offset=offset)
        if op == 5:  # ReadFile
            if offset >= len(f):
                return self._reply(seq, session, op, nak=6)
            return self._reply(seq, session, op, data=bytes(f[offset : offset + size]),
                               offset=offset)  # fmt: skip
        if op == 15 and self.burst:  # BurstReadFile: stream to the end
            n, out = size or 239, []
            while True:
                chunk = bytes(f[offset : offset + n])
                if not chunk:
                    out += self._reply(seq, session, op, nak=6, offset=offset)
                    return out
                last = len(chunk) < n or len(out) + 1 == self.burst_packets
                out += self._reply(seq, session, op, data=chunk, offset=offset,
                                   burst_complete=int(last))  # fmt: skip
                if last:
                    return out
                seq, offset = seq + 1, offset + n
        if op == 1:  # TerminateSession
            if self.session_path is None:
                return self._reply(seq, session, op, nak=4)
            self.session_path = self.session_id = None
            return self._reply(seq, session, op)
        if op == 14:  # CalcFileCRC32
            if path not in self.files:
                return self._reply(seq, 0, op, nak=10)
            crc = mavlink_crc32(bytes(self.files[path]))
            return self._reply(seq, 0, op, data=struct.pack("<I", crc))
        return self._reply(seq, session, op, nak=7)


class Peer:
    """The flight computer side: pymavlink parser and packer, FTP, params, commands."""

    def __init__(self) -> None:
        self.m = pym()
        self.mav = self.m.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.ftp = PeerFtp()
        self.received: list[Any] = []
        self.on_message: Callable[[Any], list[Any]] | None = None

    def pack(self, msg: Any) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def feed(self, data: bytes) -> list[bytes]:
        out: list[bytes] = []
        for msg in self.mav.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            self.received.append(msg)
            for reply in self.respond(msg):
                out.append(self.pack(reply))
        return out

    def respond(self, msg: Any) -> list[Any]:
        if self.on_message is not None:
            return self.on_message(msg)
        return self.default_respond(msg)

    def default_respond(self, msg: Any) -> list[Any]:
        if msg.get_type() == "FILE_TRANSFER_PROTOCOL":
            return [
                self.m.MAVLink_file_transfer_protocol_message(
                    0, 255, 190, list(r.ljust(251, b"\0"))
                )
                for r in self.ftp.handle(bytes(msg.payload))
            ]
        return []


class SimLink:
    """Virtual-time serial link (``groundstation.hil.line.DuplexLink``, byte-level faults) between a
    ground-station service (end ``a``) and the peer (end ``b``).

    ``drop_up(i, frame)`` / ``drop_down(i, frame)`` additionally lose whole frames by index
    (scripted faults).
    """

    def __init__(
        self,
        peer: Peer,
        *,
        baud: int = 115200,
        faults_up: FaultConfig | None = None,
        faults_down: FaultConfig | None = None,
        seed: int = 0,
        drop_up: Callable[[int, bytes], bool] | None = None,
        drop_down: Callable[[int, bytes], bool] | None = None,
    ) -> None:
        self.peer = peer
        self.clock = VirtualClock()
        self.link = DuplexLink(baud, self.clock, faults_up, faults_down, seed=seed)
        self.drop_up = drop_up or (lambda i, f: False)
        self.drop_down = drop_down or (lambda i, f: False)
        self.codec = MavCodec()
        self._count = {True: 0, False: 0}

    @property
    def now(self) -> float:
        return self.clock.now_us / 1e6

    def _send(self, data: bytes, to_peer: bool) -> None:
        i = self._count[to_peer]
        self._count[to_peer] += 1
        if (self.drop_up if to_peer else self.drop_down)(i, data):
            data = b"\0" * len(data)  # the frame's time on the line is used, its bytes are noise
        (self.link.a if to_peer else self.link.b).write(data)

    def run(self, service: Service[Any], *, limit_s: float = 120.0) -> Any:
        for m in service.start(self.now):
            self._send(self.codec.encode(m), True)
        while not service.done:
            nxt = self.link.next_arrival_us()
            dl = service.deadline
            cands = [t for t in (nxt, None if dl is None else math.ceil(dl * 1e6)) if t is not None]
            if not cands:
                raise AssertionError("simulation stalled: nothing in flight and no deadline")
            self.clock.advance_to(min(cands))
            if self.now > limit_s:
                raise AssertionError(f"simulation passed {limit_s} s")
            for reply in self.peer.feed(self.link.b.read()):
                self._send(reply, False)
            out: list[Any] = []
            for fr in self.codec.feed(self.link.a.read()):
                out.extend(service.handle(MessageEvent.from_frame(fr, self.now), self.now))
            if not service.done:
                out.extend(service.poll(self.now))
            for m in out:
                self._send(self.codec.encode(m), True)
        self.drain()
        return service.result()

    def drain(self) -> None:
        """Deliver what is still on the line (the peer's replies go nowhere)."""
        while (t := self.link.a_to_b.next_arrival_us()) is not None:
            self.clock.advance_to(t)
            self.peer.feed(self.link.b.read())
