"""MAVLink 2 signing on the telemetry link: SETUP_SIGNING, and the key kept in flash.

SETUP_SIGNING addressed to this system (a broadcast one is refused) installs ``secret_key``
and ``initial_timestamp``; from then on every frame on the telemetry link must be signed (the
parser counts refused frames: ``bad_signature``, ``unsigned_refused``, ``replayed``) and every
frame sent is signed with link id 0. An all-zero key turns signing off, as the spec has it.
Refused (:class:`~firmware_emulator.services.Refused`, answered by the dispatch guard with a
STATUSTEXT; SETUP_SIGNING has no ACK): while ARMED or FLYING (a key change mid-flight would cut
the ground off), an ``initial_timestamp`` beyond 2^48 - 1 (the field is 48 bits on the wire).
A new key takes effect only once it is in flash: when the write fails the old configuration
stays, in RAM and in flash.

The key and the last timestamp are kept in ``/signing.bin`` (32-byte key, uint64 timestamp,
CRC32), written atomically on setup, at shutdown, before a commanded reboot and every
:data:`SAVE_PERIOD_US` of board time; the timestamp restarts from the stored one after a
reboot, advanced by board time (``SigningConfig.advance_from_board_clock``), so it never goes
back. The stream table is not kept: after a reboot a new stream may lag the local timestamp
by one minute (the spec's rule), so a frame captured in the last minute (plus one save
period after a power loss) before the reboot could be replayed once; older ones cannot.
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from collections.abc import Mapping
from typing import Any

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mavlink import SigningConfig
from firmware_emulator.mavlink.signing import TIMESTAMP_MAX
from firmware_emulator.services import Out, Refused, statustext
from protocols.wire import SIGNING_PATH, FcState, MavSeverity

LINK_ID = 0
SAVE_PERIOD_US = 10_000_000
_REC = struct.Struct("<32sQ")


class SigningStore:
    def __init__(self, flash: FlashStore) -> None:
        self.flash = flash
        self.config: SigningConfig | None = None
        self._saved_us: int | None = None

    def load(self) -> list[str]:
        data = self.flash.read(SIGNING_PATH)
        if data is None:
            return []
        if len(data) != _REC.size + 4 or struct.unpack_from("<I", data, _REC.size)[0] != (
            zlib.crc32(data[: _REC.size])
        ):
            return ["signing.bin corrupt: signing off"]
        key, ts = _REC.unpack_from(data)
        if ts > TIMESTAMP_MAX:
            return [f"signing.bin timestamp {ts} beyond 2^48-1: signing off"]
        self.config = SigningConfig(key, LINK_ID, ts, require_signed=True)
        return []

    def setup(
        self, fields: Mapping[str, Any], board_us: int, fc_state: int, *, addressed: bool
    ) -> list[Out]:
        """SETUP_SIGNING (see module docstring); raises Refused with the cause."""
        if fc_state in (FcState.ARMED, FcState.FLYING):
            raise Refused(f"not while {FcState.name_of(fc_state)}")
        if not addressed:
            raise Refused("it must name this system, not broadcast")
        key = bytes(fields["secret_key"]).ljust(32, b"\0")
        if not any(key):
            with contextlib.suppress(FileNotFoundError):  # already off
                self.flash.remove(SIGNING_PATH)
            self.config = None
            return [statustext(MavSeverity.NOTICE, "signing disabled")]
        ts = int(fields["initial_timestamp"])
        if ts > TIMESTAMP_MAX:
            raise Refused(f"initial_timestamp {ts} beyond 2^48-1")
        if self.config is not None:
            ts = max(ts, self.config.timestamp)
        new = SigningConfig(key, LINK_ID, ts, require_signed=True)
        new.advance_from_board_clock(board_us)
        self._write(new)  # before it takes effect: a failed write keeps the old key
        self.config = new
        return [statustext(MavSeverity.INFO, "signing enabled, unsigned frames refused")]

    def save_due(self, board_us: int) -> bool:
        """Whether the periodic save is due (every SAVE_PERIOD_US of board time; bounds the
        replay window after a power loss, when no shutdown saved it). A due save that then
        fails is tried again one period later."""
        if self._saved_us is None or board_us < self._saved_us:
            self._saved_us = board_us
        elif board_us - self._saved_us >= SAVE_PERIOD_US:
            self._saved_us = board_us
            return self.config is not None
        return False

    def save(self) -> None:
        if self.config is not None:
            self._write(self.config)

    def _write(self, sc: SigningConfig) -> None:
        body = _REC.pack(sc.secret_key, sc.timestamp)
        self.flash.write_atomic(SIGNING_PATH, body + struct.pack("<I", zlib.crc32(body)))
