"""Sans-I/O MAVLink 2 codec over pymavlink's generated ``MAVLink`` object.

``feed(bytes) -> list[Frame]`` and ``encode(message) -> bytes``; no ports, no threads.

Framing is done here rather than by pymavlink's ``parse_buffer``, because on a corrupted
frame pymavlink's robust parser throws away the whole announced length, which swallows
the frames that follow a dropped or flipped byte. Here a candidate frame is cut at each
``0xFD``, its CRC (with the message's CRC_EXTRA) checked, and only then handed to
``MAVLink.decode`` (which checks the signature when signing is on); on any failure the
parser skips one byte and looks for the next start marker, so a damaged frame costs only
itself.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from groundstation.link.messages import Message
from groundstation.link.translate import from_mavlink, to_mavlink
from protocols import dialect
from protocols.wire import FC_COMPID, FC_SYSID, GCS_COMPID, GCS_SYSID

__all__ = [
    "FC_COMPID",
    "FC_SYSID",
    "GCS_COMPID",
    "GCS_SYSID",
    "CodecStats",
    "Frame",
    "MavCodec",
    "frame_length",
    "signing_timestamp_now",
]

MAGIC_V2 = 0xFD
HEADER_LEN = 10
CRC_LEN = 2
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01
#: Signing timestamps count 10 us units since 2015-01-01 00:00 UTC (MAVLink 2 signing).
SIGNING_EPOCH_S = 1_420_070_400


def frame_length(header: bytes | bytearray) -> int:
    """Length of a MAVLink 2 frame from its first three bytes."""
    length = HEADER_LEN + header[1] + CRC_LEN
    if header[2] & IFLAG_SIGNED:
        length += SIGNATURE_LEN
    return length


@dataclass(frozen=True, slots=True)
class Frame:
    """One received frame: the decoded message, its header and the raw bytes (for the log)."""

    message: Message
    sysid: int
    compid: int
    seq: int
    msgid: int
    signed: bool
    raw: bytes


@dataclass(slots=True)
class CodecStats:
    frames: int = 0
    bad_crc: int = 0
    bad_signature: int = 0
    unknown_id: int = 0
    dropped_bytes: int = 0
    sent: int = 0
    rx_bytes: int = 0  # every byte fed, framed or not
    tx_bytes: int = 0  # every byte of every frame encoded


@dataclass
class MavCodec:
    """One end of a MAVLink 2 link (ids default to the ground station's)."""

    sysid: int = GCS_SYSID
    compid: int = GCS_COMPID
    signing_time_us: Callable[[], int] | None = None
    stats: CodecStats = field(default_factory=CodecStats)

    def __post_init__(self) -> None:
        self.module: Any = dialect.load()
        self.mav: Any = self.module.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self._buf = bytearray()
        self._map = self.module.mavlink_map
        self._x25 = self.module.x25crc

    # ---- receive -------------------------------------------------------------------

    def feed(self, data: bytes | bytearray) -> list[Frame]:
        """Append received bytes; return every complete, valid frame now available."""
        self.stats.rx_bytes += len(data)
        self._buf += data
        out: list[Frame] = []
        buf = self._buf
        i = 0
        n = len(buf)
        while i < n:
            if buf[i] != MAGIC_V2:
                j = buf.find(MAGIC_V2, i)
                j = n if j < 0 else j
                self.stats.dropped_bytes += j - i
                i = j
                continue
            if n - i < 3:
                break
            length = frame_length(buf[i : i + 3])
            if n - i < length:
                break
            candidate = bytearray(buf[i : i + length])
            frame = self._try_decode(candidate)
            if frame is None:
                self.stats.dropped_bytes += 1
                i += 1
                continue
            out.append(frame)
            i += length
        del buf[:i]
        return out

    def _crc_ok(self, frame: bytearray, msgid: int) -> bool:
        sig = SIGNATURE_LEN if frame[2] & IFLAG_SIGNED else 0
        end = len(frame) - sig - CRC_LEN
        crc = self._x25(frame[1:end])
        crc.accumulate(bytes([self._map[msgid].crc_extra]))
        return bool(crc.crc == frame[end] | (frame[end + 1] << 8))

    def _try_decode(self, candidate: bytearray) -> Frame | None:
        if candidate[2] & ~IFLAG_SIGNED:
            self.stats.bad_crc += 1  # unknown incompat flags: corruption on this link
            return None
        msgid = candidate[7] | (candidate[8] << 8) | (candidate[9] << 16)
        if msgid not in self._map:
            self.stats.unknown_id += 1
            return None
        if not self._crc_ok(candidate, msgid):
            self.stats.bad_crc += 1
            return None
        try:
            msg = self.mav.decode(candidate)
        except self.module.MAVError:
            # CRC was good, so this is the signature check refusing the frame
            self.stats.bad_signature += 1
            return None
        self.stats.frames += 1
        message = from_mavlink(msg)
        return Frame(
            message=message,
            sysid=candidate[5],
            compid=candidate[6],
            seq=candidate[4],
            msgid=msgid,
            signed=bool(msg.get_signed()),
            raw=bytes(candidate),
        )

    def decode_frame(self, raw: bytes) -> Frame | None:
        """Decode one whole frame (e.g. a .tlog record); None when it is not valid."""
        if len(raw) < HEADER_LEN + CRC_LEN or raw[0] != MAGIC_V2 or frame_length(raw) != len(raw):
            return None
        return self._try_decode(bytearray(raw))

    # ---- send ----------------------------------------------------------------------

    def encode(self, message: Message) -> bytes:
        """Pack a message with the next sequence number (signed when signing is on)."""
        mav = self.mav
        if mav.signing.sign_outgoing and self.signing_time_us is not None:
            now = signing_timestamp_now(self.signing_time_us())
            mav.signing.timestamp = max(mav.signing.timestamp, now)
        buf = bytes(to_mavlink(self.module, message).pack(mav))
        mav.seq = (mav.seq + 1) % 256
        self.stats.sent += 1
        self.stats.tx_bytes += len(buf)
        return buf

    def reserve_seq(self, n: int = 1) -> int:
        """Take the next ``n`` sequence numbers for frames packed elsewhere (the HIL fast
        path, :mod:`groundstation.hil.hilframes`); returns the first, the others follow it
        modulo 256. Counted as sent, like frames from :meth:`encode`."""
        if not 1 <= n <= 256:
            raise ValueError(f"reserve 1..256 sequence numbers, not {n}")
        mav = self.mav
        first = int(mav.seq)
        mav.seq = (first + n) % 256
        self.stats.sent += n
        return first

    # ---- signing -------------------------------------------------------------------

    def enable_signing(
        self,
        key: bytes,
        *,
        initial_timestamp: int | None = None,
        link_id: int = 0,
        allow_unsigned: Callable[[int], bool] | None = None,
    ) -> None:
        """Sign everything sent from now on and refuse unsigned or badly signed frames.

        ``allow_unsigned(msgid)`` may accept some unsigned messages (for example the
        flight computer's heartbeats while it is being set up); by default none.
        """
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key is 32 bytes")
        s = self.mav.signing
        s.secret_key = bytes(key)
        s.link_id = link_id
        s.sign_outgoing = True
        if initial_timestamp is not None:
            s.timestamp = initial_timestamp
        if allow_unsigned is None:
            s.allow_unsigned_callback = None
        else:
            s.allow_unsigned_callback = lambda _mav, msgid: allow_unsigned(msgid)

    def disable_signing(self) -> None:
        s = self.mav.signing
        s.secret_key = None
        s.sign_outgoing = False
        s.allow_unsigned_callback = None

    @property
    def signing_enabled(self) -> bool:
        return bool(self.mav.signing.sign_outgoing)

    @property
    def signing_key(self) -> bytes | None:
        """The key this end signs and verifies with (None: unsigned)."""
        return bytes(self.mav.signing.secret_key) if self.signing_enabled else None

    @property
    def signing_timestamp(self) -> int:
        return int(self.mav.signing.timestamp)


def signing_timestamp_now(time_us: int | None = None) -> int:
    """A MAVLink 2 signing timestamp (10 us units since 2015-01-01) for a Unix time in us."""
    if time_us is None:
        time_us = time.time_ns() // 1000
    return time_us // 10 - SIGNING_EPOCH_S * 100_000
