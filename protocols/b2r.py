"""The ``.b2r`` reference-table format: a planned trajectory sampled for the flight computer.

Binary layout, all integers little-endian (what the Cortex-M4 reads natively)::

    offset  size  field
    0       4     magic            b"B2RF"
    4       2     version          uint16, 2 (1 is read too: same layout)
    6       2     n_channels       uint16, 1..MAX_CHANNELS
    8       4     n_samples        uint32, >= 1
    12      4     sample_period_us uint32, > 0 (10_000 for the 100 Hz loop)
    16      16    reserved         zero (version 1 held a planner-chosen id at 16; ignored)
    32      20*C  channel table: per channel
                    16  name       ASCII, NUL-padded, unique, [a-z0-9_]+
                    1   frac_bits  uint8, the channel's Q format (raw int32 = value * 2**frac_bits)
                    3   reserved   zero
    32+20C  4*C*N samples: int32, sample-major (sample 0 channel 0, sample 0 channel 1, ...)
    end-4   4     crc32            uint32, CRC-32/ISO-HDLC (zlib.crc32) of every byte before it

**Identity.** A table's identity is the CRC-32 of its content without the trailer: the value
the trailer holds (:func:`identity`, :attr:`ReferenceTable.identity`). Two tables that differ
in any byte have different identities (up to CRC collisions); the same plan quantized the
same way always has the same one. It is what ``MAV_CMD_B2_ACTIVATE_REFERENCE`` names, what
``B2_FC_STATUS.ref_id`` reports and what the ground confirms after an activation. A CRC over
the *whole* file is no identity: with the trailer included, zlib's CRC-32 is the constant
residue 0x2144DF1C for every valid table. MAVLink FTP's CalcFileCRC32 checks a transfer, not
an identity (:mod:`protocols.ftp`).

Channel names the flight computer understands are listed in :data:`KNOWN_CHANNELS`; it
requires :data:`REQUIRED_CHANNELS`. Unknown channels are carried but ignored on board.
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

from protocols.errors import ReferenceFormatError, ReferenceValueError
from protocols.scales import INT32_MAX, INT32_MIN, Q16_16, QFormat

MAGIC = b"B2RF"
VERSION = 2
#: Versions :func:`decode` reads: 1 differs only in what the reserved word at 16 meant.
READ_VERSIONS = (1, 2)
HEADER = struct.Struct("<4sHHII16x")
TRAILER = struct.Struct("<I")
CHANNEL = struct.Struct("<16sB3x")
MAX_CHANNELS = 16
NAME_RE = re.compile(r"^[a-z0-9_]{1,16}$")

#: Channels the flight computer reads, with their units. All Q16.16.
KNOWN_CHANNELS: dict[str, str] = {
    "time": "s, time since the launch trigger",
    "pitch": "rad, body pitch q_y",
    "pitch_rate": "rad/s",
    "alt": "m, altitude above the launch point p_z",
    "climb": "m/s, vertical velocity",
    "tail": "rad, tail pitch q_DV (feed-forward)",
    "throttle": "0..1, flapping motor command",
    "roll": "rad, q_x (banked turn)",
    "yaw": "rad, q_z (banked turn)",
    "fold_r": "m, right wing span q_FO,r (banked turn)",
    "fold_l": "m, left wing span q_FO,l (banked turn)",
    "tail_rot": "rad, tail rotation q_RO (banked turn)",
    "px": "m, planned CoM position p_x (banked turn; for the figures, ignored on board)",
    "py": "m, planned CoM position p_y (banked turn; for the figures, ignored on board)",
}
REQUIRED_CHANNELS = ("pitch", "alt", "tail", "throttle")


@dataclass(frozen=True)
class Channel:
    name: str
    fmt: QFormat = Q16_16


@dataclass(frozen=True)
class ReferenceTable:
    """A decoded table: raw int32 samples per channel (what the flight computer sees)."""

    sample_period_us: int
    channels: tuple[Channel, ...]
    raw: tuple[tuple[int, ...], ...]  # raw[sample][channel]
    _index: dict[str, int] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._index.update({c.name: i for i, c in enumerate(self.channels)})

    @cached_property
    def identity(self) -> int:
        """The table's identity: the CRC-32 of its encoded content, trailer excluded."""
        return identity(encode(self))

    @property
    def n_samples(self) -> int:
        return len(self.raw)

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.sample_period_us / 1e6

    def channel_index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"reference has no channel {name!r}") from None

    def column(self, name: str) -> list[float]:
        """A channel converted to SI floats."""
        i = self.channel_index(name)
        scale = self.channels[i].fmt.scale
        return [row[i] / scale for row in self.raw]


def _check_name(name: str) -> None:
    if not NAME_RE.match(name):
        raise ReferenceValueError(f"channel name {name!r} must match {NAME_RE.pattern}")


def from_columns(
    columns: Mapping[str, Sequence[float]],
    sample_period_us: int,
    *,
    formats: Mapping[str, QFormat] | None = None,
) -> ReferenceTable:
    """Quantize SI columns into a table. Refuses NaN, inf and out-of-range values by name."""
    if not columns:
        raise ReferenceValueError("a reference needs at least one channel")
    if len(columns) > MAX_CHANNELS:
        raise ReferenceValueError(f"{len(columns)} channels exceed the limit of {MAX_CHANNELS}")
    if sample_period_us <= 0:
        raise ReferenceValueError(f"sample period must be positive, got {sample_period_us} us")
    lengths = {name: len(col) for name, col in columns.items()}
    n = next(iter(lengths.values()))
    if n == 0 or any(v != n for v in lengths.values()):
        raise ReferenceValueError(f"channels must have the same, non-zero length: {lengths}")
    channels = []
    for name in columns:
        _check_name(name)
        channels.append(Channel(name, (formats or {}).get(name, Q16_16)))
    cols_raw = []
    for ch in channels:
        col = columns[ch.name]
        raw_col = []
        for k, value in enumerate(col):
            v = float(value)
            if not math.isfinite(v):
                raise ReferenceValueError(f"channel {ch.name!r} sample {k}: {v!r} is not finite")
            r = round(v * ch.fmt.scale)
            if not INT32_MIN <= r <= INT32_MAX:
                raise ReferenceValueError(
                    f"channel {ch.name!r} sample {k}: {v!r} outside the {ch.fmt.name} range "
                    f"[{ch.fmt.min_value:g}, {ch.fmt.max_value:g}]"
                )
            raw_col.append(r)
        cols_raw.append(raw_col)
    raw = tuple(zip(*cols_raw, strict=True))
    return ReferenceTable(sample_period_us, tuple(channels), raw)


def encode(table: ReferenceTable) -> bytes:
    """Serialize a table to ``.b2r`` bytes."""
    if not 1 <= len(table.channels) <= MAX_CHANNELS:
        raise ReferenceValueError(f"{len(table.channels)} channels; allowed 1..{MAX_CHANNELS}")
    if table.n_samples < 1:
        raise ReferenceValueError("a reference needs at least one sample")
    if not 0 < table.sample_period_us <= 0xFFFFFFFF:
        raise ReferenceValueError(f"sample period {table.sample_period_us} us out of range")
    names = [c.name for c in table.channels]
    if len(set(names)) != len(names):
        raise ReferenceValueError(f"duplicate channel names in {names}")
    parts = [
        HEADER.pack(
            MAGIC,
            VERSION,
            len(table.channels),
            table.n_samples,
            table.sample_period_us,
        )
    ]
    for ch in table.channels:
        _check_name(ch.name)
        parts.append(CHANNEL.pack(ch.name.encode("ascii"), ch.fmt.frac_bits))
    row = struct.Struct(f"<{len(table.channels)}i")
    for k, r in enumerate(table.raw):
        if len(r) != len(table.channels):
            raise ReferenceValueError(f"sample {k} has {len(r)} values, expected {len(names)}")
        try:
            parts.append(row.pack(*r))
        except struct.error as exc:
            raise ReferenceValueError(f"sample {k}: {exc}") from None
    body = b"".join(parts)
    return body + TRAILER.pack(zlib.crc32(body))


def decode(data: bytes) -> ReferenceTable:
    """Parse ``.b2r`` bytes; refuses bad magic, unknown version, truncation and CRC mismatch."""
    if len(data) < HEADER.size + 4:
        raise ReferenceFormatError(
            f"truncated: {len(data)} bytes, a .b2r header alone needs {HEADER.size + 4}"
        )
    magic, version, n_ch, n_s, period = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise ReferenceFormatError(f"bad magic {magic!r}, expected {MAGIC!r}: not a .b2r file")
    if version not in READ_VERSIONS:
        raise ReferenceFormatError(
            f"unknown .b2r version {version}; this build reads {', '.join(map(str, READ_VERSIONS))}"
        )
    if not 1 <= n_ch <= MAX_CHANNELS:
        raise ReferenceFormatError(f"{n_ch} channels; allowed 1..{MAX_CHANNELS}")
    if n_s < 1:
        raise ReferenceFormatError("zero samples")
    if period == 0:
        raise ReferenceFormatError("sample period is zero")
    expected = HEADER.size + CHANNEL.size * n_ch + 4 * n_ch * n_s + 4
    if len(data) < expected:
        raise ReferenceFormatError(
            f"truncated: {len(data)} bytes, header announces {expected} "
            f"({n_ch} channels x {n_s} samples)"
        )
    if len(data) > expected:
        raise ReferenceFormatError(f"{len(data) - expected} trailing bytes after the CRC")
    identity(data)  # the trailer checks
    channels = []
    off = HEADER.size
    for i in range(n_ch):
        raw_name, frac = CHANNEL.unpack_from(data, off)
        off += CHANNEL.size
        try:
            name = raw_name.rstrip(b"\0").decode("ascii")
        except UnicodeDecodeError:
            raise ReferenceFormatError(f"channel {i} name {raw_name!r} is not ASCII") from None
        if not NAME_RE.match(name):
            raise ReferenceFormatError(f"channel {i} name {name!r} is not valid")
        if frac > 31:
            raise ReferenceFormatError(f"channel {name!r} has {frac} fractional bits (max 31)")
        channels.append(Channel(name, QFormat(frac)))
    names = [c.name for c in channels]
    if len(set(names)) != len(names):
        raise ReferenceFormatError(f"duplicate channel names in {names}")
    row = struct.Struct(f"<{n_ch}i")
    raw = tuple(row.iter_unpack(data[off : expected - 4]))
    return ReferenceTable(period, tuple(channels), raw)


def identity(data: bytes) -> int:
    """The identity of encoded ``.b2r`` bytes: the CRC-32 of everything before the trailer,
    which is the value the trailer holds. Raises ReferenceFormatError when it does not."""
    if len(data) < TRAILER.size:
        raise ReferenceFormatError(f"truncated: {len(data)} bytes, no CRC trailer")
    body = data[: -TRAILER.size]
    (stored,) = TRAILER.unpack_from(data, len(body))
    actual = zlib.crc32(body)
    if stored != actual:
        raise ReferenceFormatError(f"CRC mismatch: stored 0x{stored:08x}, computed 0x{actual:08x}")
    return actual


def validate_for_flight(table: ReferenceTable) -> None:
    """Checks the flight computer applies before activation (required channels present)."""
    missing = [c for c in REQUIRED_CHANNELS if c not in {ch.name for ch in table.channels}]
    if missing:
        raise ReferenceFormatError(f"reference lacks required channels {missing}")
