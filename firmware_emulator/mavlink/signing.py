"""MAVLink 2 message signing: keys, timestamps, signatures, replay protection.

As the MAVLink 2 signing spec (and the C library's ``mavlink_signature_check``) has it:

* a signed frame sets incompat flag 0x01 and carries 13 more bytes after the CRC:
  ``link_id`` (1), ``timestamp`` (6, little endian, units of 10 us since
  2015-01-01 00:00:00 UTC), ``signature`` (6);
* ``signature`` is the first 6 bytes of SHA-256 over
  ``secret_key (32) + header (10, from 0xFD) + payload + CRC (2) + link_id + timestamp``;
* replay protection is per stream ``(sysid, compid, link_id)``: a known stream's timestamp
  must strictly increase; a stream seen for the first time is refused when its timestamp is
  more than one minute (6,000,000 units) behind the local timestamp; at most
  :data:`MAX_STREAMS` streams are tracked (the C library's ``MAVLINK_MAX_SIGNING_STREAMS``),
  a new stream beyond that is refused;
* the local timestamp never goes backwards: it is raised to every accepted frame's timestamp,
  and each signed frame sent uses it and then adds one.

The signature is checked before the stream table is touched, so a forged frame cannot
advance a stream's timestamp. The owner of a :class:`SigningConfig` (the firmware) advances
``timestamp`` from its board clock with :meth:`SigningConfig.advance_from_board_clock`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from firmware_emulator.mavlink.errors import SigningConfigError

SIGNATURE_BLOCK_LEN = 13
KEY_LEN = 32
#: 2015-01-01T00:00:00Z as a Unix time in seconds.
EPOCH_2015_UNIX_S = 1_420_070_400
TIMESTAMP_MAX = (1 << 48) - 1
#: One minute in timestamp units (10 us).
NEW_STREAM_MAX_LAG = 6_000_000
MAX_STREAMS = 16
MSG_ID_RADIO_STATUS = 109
#: What the spec lets a receiver accept unsigned; not the default (see ``allow_unsigned_ids``).
SPEC_ALLOWED_UNSIGNED = frozenset({MSG_ID_RADIO_STATUS})


def timestamp_from_unix_us(unix_us: int) -> int:
    """A signing timestamp (10 us units since 2015-01-01) from Unix time in microseconds."""
    return max(0, (unix_us - EPOCH_2015_UNIX_S * 1_000_000) // 10)


def signature(secret_key: bytes, signed_part: bytes | bytearray) -> bytes:
    """6-byte signature of ``header + payload + crc + link_id + timestamp``."""
    return hashlib.sha256(secret_key + signed_part).digest()[:6]


@dataclass
class SigningConfig:
    """Signing state of one link (shared by its parser and its serializer).

    ``timestamp`` is owned by whoever holds the config: the parser raises it to accepted
    frames' timestamps, the serializer adds one per signed frame sent.
    """

    secret_key: bytes
    link_id: int
    timestamp: int
    require_signed: bool = True
    #: Message ids accepted without a (valid) signature; empty by default (strict).
    #: ``SPEC_ALLOWED_UNSIGNED`` is what the spec permits (RADIO_STATUS).
    allow_unsigned_ids: frozenset[int] = frozenset()
    #: Last accepted timestamp per (sysid, compid, link_id) stream.
    stream_timestamps: dict[tuple[int, int, int], int] = field(
        default_factory=dict, repr=False, compare=False
    )
    _anchor: tuple[int, int] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        key = bytes(self.secret_key)
        if len(key) != KEY_LEN:
            raise SigningConfigError(f"secret_key must be {KEY_LEN} bytes, got {len(key)}")
        self.secret_key = key
        if not 0 <= self.link_id <= 255:
            raise SigningConfigError(f"link_id must be 0..255, got {self.link_id}")
        if not 0 <= self.timestamp <= TIMESTAMP_MAX:
            raise SigningConfigError(f"timestamp must be 0..2**48-1, got {self.timestamp}")

    @classmethod
    def from_setup_signing(
        cls, fields: Mapping[str, Any], link_id: int = 0, require_signed: bool = True
    ) -> SigningConfig:
        """From the fields of a SETUP_SIGNING message (``secret_key``, ``initial_timestamp``)."""
        return cls(
            secret_key=bytes(fields["secret_key"]),
            link_id=link_id,
            timestamp=int(fields["initial_timestamp"]),
            require_signed=require_signed,
        )

    def allow_unsigned(self, msgid: int) -> bool:
        """Whether a frame of ``msgid`` without a valid signature is accepted anyway."""
        return msgid in self.allow_unsigned_ids

    def advance_to(self, timestamp: int) -> int:
        """Raise the local timestamp to ``timestamp`` (never lowers it); returns it."""
        if timestamp > self.timestamp:
            self.timestamp = min(timestamp, TIMESTAMP_MAX)
        return self.timestamp

    def advance_from_board_clock(self, board_us: int) -> int:
        """Advance the timestamp by the board time elapsed since the first call.

        The first call anchors ``(board_us, timestamp)``; later calls set the timestamp to
        ``anchor_timestamp + (board_us - anchor_us) // 10`` unless it is already higher
        (frames sent and received also advance it). Returns the timestamp.
        """
        if self._anchor is None or board_us < self._anchor[0]:
            self._anchor = (board_us, self.timestamp)
            return self.timestamp
        us0, ts0 = self._anchor
        return self.advance_to(ts0 + (board_us - us0) // 10)

    def check_stream(self, sysid: int, compid: int, link_id: int, timestamp: int) -> bool:
        """Replay check of a frame whose signature is valid; records it when accepted."""
        key = (sysid, compid, link_id)
        streams = self.stream_timestamps
        last = streams.get(key)
        if last is None:
            if len(streams) >= MAX_STREAMS:
                return False
            if timestamp + NEW_STREAM_MAX_LAG < self.timestamp:
                return False
        elif timestamp <= last:
            return False
        streams[key] = timestamp
        self.timestamp = max(self.timestamp, timestamp)
        return True

    def sign_block(self, frame_without_signature: bytes | bytearray) -> bytes:
        """The 13-byte signature block for a frame (0xFD .. CRC); advances the timestamp."""
        head = bytes((self.link_id,)) + self.timestamp.to_bytes(6, "little")
        self.timestamp = min(self.timestamp + 1, TIMESTAMP_MAX)
        return head + signature(self.secret_key, bytes(frame_without_signature) + head)
