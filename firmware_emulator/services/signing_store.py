"""MAVLink 2 signing on the telemetry link: SETUP_SIGNING, and the key kept in flash.

SETUP_SIGNING (addressed to this system) installs ``secret_key`` and ``initial_timestamp``;
from then on every frame on the telemetry link must be signed (the parser counts refused
frames: ``bad_signature``, ``unsigned_refused``, ``replayed``) and every frame sent is
signed with link id 0. An all-zero key turns signing off, as the spec has it. The key and the
last timestamp are kept in ``/signing.bin`` (32-byte key, uint64 timestamp, CRC32), written
atomically on setup, at shutdown, before a commanded reboot and every
:data:`SAVE_PERIOD_US` of board time; the timestamp restarts from the stored one after a
reboot, advanced by board time (``SigningConfig.advance_from_board_clock``), so it never goes
back. The stream table is not kept: after a reboot a new stream may lag the local timestamp
by one minute (the spec's rule), so a frame captured in the last minute (plus one save
period after a power loss) before the reboot could be replayed once; older ones cannot.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from typing import Any

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mavlink import SigningConfig
from firmware_emulator.services import SEV_INFO, SEV_NOTICE, Out, statustext

SIGNING_PATH = "/signing.bin"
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
        self.config = SigningConfig(key, LINK_ID, ts, require_signed=True)
        return []

    def setup(self, fields: Mapping[str, Any], board_us: int) -> list[Out]:
        key = bytes(fields["secret_key"]).ljust(32, b"\0")
        if not any(key):
            self.config = None
            if self.flash.read(SIGNING_PATH) is not None:
                self.flash.remove(SIGNING_PATH)
            return [statustext(SEV_NOTICE, "signing disabled")]
        ts = int(fields["initial_timestamp"])
        if self.config is not None:
            ts = max(ts, self.config.timestamp)
        self.config = SigningConfig(key, LINK_ID, ts, require_signed=True)
        self.config.advance_from_board_clock(board_us)
        self.save()
        return [statustext(SEV_INFO, "signing enabled, unsigned frames refused")]

    def save_periodically(self, board_us: int) -> None:
        """Save every SAVE_PERIOD_US of board time (bounds the replay window after a power
        loss, when no shutdown saved it)."""
        if self._saved_us is None or board_us < self._saved_us:
            self._saved_us = board_us
        elif board_us - self._saved_us >= SAVE_PERIOD_US:
            self._saved_us = board_us
            self.save()

    def save(self) -> None:
        sc = self.config
        if sc is None:
            return
        body = _REC.pack(sc.secret_key, sc.timestamp)
        self.flash.write_atomic(SIGNING_PATH, body + struct.pack("<I", zlib.crc32(body)))
