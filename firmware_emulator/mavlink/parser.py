"""Byte-stream MAVLink 2 parser of the flight computer (sans-I/O: ``feed(bytes) -> frames``).

Semantics are those of a byte-at-a-time parser like the C library's ``mavlink_parse_char``
with one improvement: a candidate frame that fails (bad CRC, unknown message id, unknown
incompat flag, unverifiable MAVLink 1 frame) costs only its 0xFD byte, and parsing resumes
at the next byte, so a truncated frame or a corrupted length byte does not swallow the
frames after it (the C library would drop the whole bogus length). The state kept between
calls is at most one incomplete frame (< 280 bytes, the C library's buffer size), so the
frames and counters produced depend only on the bytes, never on how they were chunked.

Per candidate at a 0xFD byte:

1. with 3 bytes: an incompat flag other than 0x01 (signed) -> ``bad_incompat``;
2. with the 10-byte header: a message id the dialect lacks -> ``unknown_id``;
3. with the whole frame (12 + len [+ 13 signature] bytes): CRC-16/MCRF4XX over the header
   after 0xFD and the payload, then CRC_EXTRA; a mismatch -> ``bad_crc``;
4. signing (only when ``parser.signing`` is set): signature -> ``bad_signature``;
   replay / too-old timestamp -> ``replayed``; an unsigned frame when
   ``require_signed`` -> ``unsigned_refused``; ``allow_unsigned(msgid)`` admits either;
5. payload zero-extended to the message's full length (extensions included) and decoded.

Failures in 1-3 resync (the 0xFD byte is dropped); frames refused in 4 have valid framing
and are consumed whole. A 0xFE byte starts a MAVLink 1 candidate: when its CRC checks it is
counted as ``mavlink1`` and skipped whole, otherwise its 0xFE byte is dropped.

``dropped_bytes`` counts every byte fed that did not end up in a delivered frame: garbage,
resynced candidates, refused and MAVLink 1 frames. So at any time
``bytes fed == sum(len(frame.raw)) + dropped_bytes + pending``. Garbage between frames is
skipped with ``bytearray.find``, not a Python loop per byte.
"""

from __future__ import annotations

import hmac
import struct
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from firmware_emulator.mavlink.crc import REV8, crc16_reflected_input
from firmware_emulator.mavlink.dialect import Dialect
from firmware_emulator.mavlink.signing import SIGNATURE_BLOCK_LEN, SigningConfig, signature

STX_V2 = 0xFD
STX_V1 = 0xFE
HEADER_LEN = 10
HEADER_LEN_V1 = 6
IFLAG_SIGNED = 0x01
#: Largest MAVLink 2 frame: header + 255 payload + CRC + signature.
MAX_FRAME_LEN = HEADER_LEN + 255 + 2 + SIGNATURE_BLOCK_LEN

_U16 = struct.Struct("<H")
_HEADER = struct.Struct("<BBBBBBBHB")


@dataclass(frozen=True, slots=True)
class ParserCounters:
    frames_ok: int = 0
    bad_crc: int = 0
    bad_signature: int = 0
    unsigned_refused: int = 0
    replayed: int = 0
    unknown_id: int = 0
    dropped_bytes: int = 0
    mavlink1: int = 0
    bad_incompat: int = 0


@dataclass(frozen=True, slots=True)
class Frame:
    """One accepted MAVLink 2 frame.

    ``fields``: ints and floats; arrays as tuples; ``char[N]`` as bytes, trailing NULs
    stripped. ``signed`` is true when the frame carried a signature block (verified when the
    parser has signing on; false for a frame admitted by ``allow_unsigned`` despite a bad
    one). ``link_id`` and ``timestamp`` come from the signature block. ``raw`` is the whole
    frame as received.
    """

    msgid: int
    name: str
    sysid: int
    compid: int
    seq: int
    fields: Mapping[str, Any]
    signed: bool
    link_id: int | None
    timestamp: int | None
    raw: bytes


class Parser:
    """MAVLink 2 stream parser; ``signing`` may be replaced at any time."""

    def __init__(self, dialect: Dialect, signing: SigningConfig | None = None) -> None:
        self.dialect = dialect
        self.signing = signing
        self._by_id = dialect.by_id
        self._buf = bytearray()
        self._ready: deque[Frame] = deque()
        self._c = [0] * 9  # ParserCounters order

    @property
    def counters(self) -> ParserCounters:
        return ParserCounters(*self._c)

    @property
    def pending(self) -> int:
        """Bytes held as the start of an incomplete frame (always < ``MAX_FRAME_LEN``)."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget any incomplete frame (its bytes count as dropped) and undelivered frames."""
        self._c[6] += len(self._buf)
        self._buf.clear()
        self._ready.clear()

    def abandon_partial(self) -> list[Frame]:
        """The line went idle with an incomplete frame pending: give it up and rescan.

        A sender writes each frame back to back, so a candidate still incomplete once the
        line is idle has a corrupt length (a flipped LEN byte, or a 0xFD in noise); waiting
        for the bytes it claims would hold every frame behind it until that many more bytes
        arrive. Its start byte is dropped (counted in ``dropped_bytes``) and the rest is
        parsed again, repeatedly, until nothing is pending. Firmware calls this on the
        UART's idle-line condition, as STM32 code does with the USART IDLE flag.
        """
        frames: list[Frame] = []
        while self._buf:
            rest = bytes(self._buf[1:])
            self._c[6] += 1
            self._buf.clear()
            frames += self.feed(rest)
        return frames

    def parse_char(self, b: int) -> Frame | None:
        """Feed one byte; returns a frame completed by it, if any.

        A single byte can complete more than one frame (a bogus candidate failing its CRC
        may expose complete frames behind it): the others are returned by the next calls
        to ``parse_char`` or ``feed``, in order.
        """
        ready = self._ready
        ready.extend(self._process(bytes((b,))))
        return ready.popleft() if ready else None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Feed any number of bytes; returns the frames completed, in stream order."""
        frames = self._process(data)
        if self._ready:
            frames[:0] = self._ready
            self._ready.clear()
        return frames

    def _process(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        buf = self._buf
        buf += data
        n = len(buf)
        c = self._c
        by_id = self._by_id
        out: list[Frame] = []
        find = buf.find
        i = 0
        while i < n:
            b = buf[i]
            if b not in (STX_V2, STX_V1):
                j = find(b"\xfd", i)
                k = find(b"\xfe", i, n if j < 0 else j)
                if k >= 0:
                    j = k
                if j < 0:
                    c[6] += n - i
                    i = n
                    break
                c[6] += j - i
                i = j
                b = buf[i]
            avail = n - i
            if b == STX_V1:
                if avail < HEADER_LEN_V1:
                    break
                spec = by_id.get(buf[i + 5])
                if spec is None:
                    c[6] += 1
                    i += 1
                    continue
                end = i + HEADER_LEN_V1 + buf[i + 1]
                if n < end + 2:
                    break
                rev = buf[i + 1 : end].translate(REV8)
                rev += spec.crc_extra_rev
                if crc16_reflected_input(rev) == _U16.unpack_from(buf, end)[0]:
                    c[7] += 1
                    c[6] += end + 2 - i
                    i = end + 2
                else:
                    c[6] += 1
                    i += 1
                continue
            # MAVLink 2 candidate at i
            if avail < 3:
                break
            flags = buf[i + 2]
            if flags & ~IFLAG_SIGNED:
                c[8] += 1
                c[6] += 1
                i += 1
                continue
            if avail < HEADER_LEN:
                break
            _, plen, _, _, seq, sysid, compid, lo, hi = _HEADER.unpack_from(buf, i)
            msgid = lo | (hi << 16)
            spec = by_id.get(msgid)
            if spec is None:
                c[5] += 1
                c[6] += 1
                i += 1
                continue
            end = i + HEADER_LEN + plen  # CRC position
            total = end + 2 - i + (SIGNATURE_BLOCK_LEN if flags else 0)
            if avail < total:
                break
            rev = buf[i + 1 : end].translate(REV8)
            rev += spec.crc_extra_rev
            if crc16_reflected_input(rev) != _U16.unpack_from(buf, end)[0]:
                c[1] += 1
                c[6] += 1
                i += 1
                continue
            start = i
            i += total
            raw = bytes(buf[start:i])
            link_id: int | None = None
            timestamp: int | None = None
            signed = bool(flags)
            if signed:
                link_id = raw[-13]
                timestamp = int.from_bytes(raw[-12:-6], "little")
            sg = self.signing
            if sg is not None:
                if signed:
                    ok = hmac.compare_digest(signature(sg.secret_key, raw[:-6]), raw[-6:])
                    if ok:
                        assert link_id is not None and timestamp is not None
                        if not sg.check_stream(sysid, compid, link_id, timestamp):
                            if not sg.allow_unsigned(msgid):
                                c[4] += 1
                                c[6] += total
                                continue
                            signed = False
                    elif sg.allow_unsigned(msgid):
                        signed = False
                    else:
                        c[2] += 1
                        c[6] += total
                        continue
                elif sg.require_signed and not sg.allow_unsigned(msgid):
                    c[3] += 1
                    c[6] += total
                    continue
            size = spec.wire_length
            if plen >= size:
                values = spec.struct.unpack_from(raw, HEADER_LEN)
            else:
                values = spec.struct.unpack(raw[HEADER_LEN : end - start] + spec.zeros[plen:])
            c[0] += 1
            out.append(
                Frame(
                    msgid,
                    spec.name,
                    sysid,
                    compid,
                    seq,
                    MappingProxyType(spec.decode(values)),
                    signed,
                    link_id,
                    timestamp,
                    raw,
                )
            )
        if i:
            del buf[:i]
        return out
