"""The on-board flight log (``.b2l``): what the flight computer recorded, tick by tick.

The flight computer writes one file per flight into its flash (``/log/NNNNNN.b2l``, flight
number ``NNNNNN``); the ground downloads it by MAVLink FTP. Both sides use this module: the
firmware encodes (:func:`encode_header`, :data:`RECORD`), the ground decodes (:func:`decode`).

Layout, all integers little-endian::

    header (HEADER_FIXED + n_params * PARAM.size + 4 bytes)
    record 0, record 1, ...                      (record_size bytes each, to the end)

**Header** (:data:`HEADER_FIXED`, then the parameters, then a CRC-32 of everything before it):

    offset  size  field
    0       4     magic             b"B2LG"
    4       2     version           uint16, 1
    6       2     header_size       uint16, bytes up to the first record
    8       2     record_size       uint16, bytes per record (>= RECORD.size: a later version
                                    may append fields; a reader reads the ones it knows)
    10      2     tick_us           uint16, the control period (10 000)
    12      4     flight            uint32, the flight's number on this flash
    16      4     flights_dropped   uint32, flights deleted to make room before this one (total)
    20      8     start_us          uint64, board time of the first record
    28      16    vehicle           ASCII, NUL-padded: the airframe (``VEHICLE``)
    44      16    firmware          ASCII, NUL-padded: the flight software's name and version
    60      4     sw_version        uint32, AUTOPILOT_VERSION.flight_sw_version
    64      1     sysid             uint8, the vehicle's MAVLink system id
    65      1     compid            uint8
    66      2     n_params          uint16
    68      4     ref_identity      uint32, the active ``.b2r`` table's identity (0: none)
    72      4     ref_samples       uint32
    76      4     ref_period_us     uint32
    80      24*n  parameters: name (16, ASCII NUL-padded), type (uint8, MAV_PARAM_TYPE:
                    6 INT32 as stored, 9 REAL32 in engineering units), 3 reserved, value (4)
    end     4     crc32             CRC-32/ISO-HDLC (zlib.crc32) of the header before it

**Records** (:data:`RECORD`, 100 bytes, one per control tick, each with its own CRC-32, so a
file cut anywhere, a flight computer killed mid-write, leaves every whole record readable):

    offset  field         type    unit / format
    0       t_us          uint32  us      board time of the tick, low 32 bits
    4       state         uint8   B2_FC_STATE after the tick
    5       reason        uint8   the tick's state transition (the core's Reason; 0: none)
    6       flags         uint8   FLAG_* bits
    7       faults        uint8   latched core B2_FAULT bits
    8       pitch         int32   Q16.16 rad     the VN-100 sample the tick used (held when stale)
    12      pitch_rate    int32   Q16.16 rad/s   gyro y
    16      roll          int32   Q16.16 rad
    20      roll_rate     int32   Q16.16 rad/s   gyro x
    24      yaw           int32   Q16.16 rad
    28      yaw_rate      int32   Q16.16 rad/s   gyro z
    32      acc_x         int32   Q16.16 m/s^2   body FRD specific force
    36      acc_y         int32   Q16.16 m/s^2
    40      acc_z         int32   Q16.16 m/s^2
    44      pressure      int32   Q12.20 hPa
    48      alt           int32   Q16.16 m       the barometer filter's altitude (zeroed at arming)
    52      climb         int32   Q16.16 m/s     its climb rate (the PD's D term on altitude)
    56      ref_index     uint16  the reference sample the tick used
    58      reserved      uint16
    60      pitch_ref     int32   Q16.16 rad
    64      alt_ref       int32   Q16.16 m
    68      pitch_err     int32   Q16.16 rad     the PD's P terms (reference - measurement)
    72      alt_err       int32   Q16.16 m
    76      tail_cmd      int32   Q16.16 rad     the PD's tail pitch command (before the mix)
    80      tail_rot_cmd  int32   Q16.16 rad
    84      servo_left    uint16  us             the pulse widths written (TIM3 CH1..3, TIM4)
    86      servo_right   uint16  us
    88      throttle      uint16  us
    90      fold_right    uint16  us
    92      fold_left     uint16  us
    94      reserved      uint16
    96      crc32         uint32  CRC-32/ISO-HDLC of bytes 0..95

The sensor fields are the samples as converted at the driver edge (C truncation of
``x * 2^frac`` in float32); ``acc_y``, ``acc_z`` are logged for analysis (the control core
uses ``acc_x`` only). :func:`decode` gives every field in SI as well (:meth:`FlightLog.si`).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocols.errors import ProtocolError

#: What a log holds: the ARMED ticks of this long before the launch trigger, then every tick
#: to this long after the flight computer reached DONE or ABORT, when the file is complete.
PRETRIGGER_S = 0.5
POST_S = 1.0
MAGIC = b"B2LG"
VERSION = 1
SUFFIX = ".b2l"
#: The airframe name every B2 log carries (a log naming another vehicle is not B2's).
VEHICLE = "B2"
HEADER_FIXED = struct.Struct("<4sHHHHIIQ16s16sIBBHIII")
PARAM = struct.Struct("<16sB3x4s")
CRC = struct.Struct("<I")
PARAM_INT32 = 6  # MAV_PARAM_TYPE_INT32
PARAM_REAL32 = 9  # MAV_PARAM_TYPE_REAL32

#: Record fields in order: (name, struct code, frac bits of the Q format or None).
FIELDS: tuple[tuple[str, str, int | None], ...] = (
    ("t_us", "I", None),
    ("state", "B", None),
    ("reason", "B", None),
    ("flags", "B", None),
    ("faults", "B", None),
    ("pitch", "i", 16),
    ("pitch_rate", "i", 16),
    ("roll", "i", 16),
    ("roll_rate", "i", 16),
    ("yaw", "i", 16),
    ("yaw_rate", "i", 16),
    ("acc_x", "i", 16),
    ("acc_y", "i", 16),
    ("acc_z", "i", 16),
    ("pressure", "i", 20),
    ("alt", "i", 16),
    ("climb", "i", 16),
    ("ref_index", "H", None),
    ("reserved0", "H", None),
    ("pitch_ref", "i", 16),
    ("alt_ref", "i", 16),
    ("pitch_err", "i", 16),
    ("alt_err", "i", 16),
    ("tail_cmd", "i", 16),
    ("tail_rot_cmd", "i", 16),
    ("servo_left", "H", None),
    ("servo_right", "H", None),
    ("throttle", "H", None),
    ("fold_right", "H", None),
    ("fold_left", "H", None),
    ("reserved1", "H", None),
)
#: A record without its CRC (what the firmware packs), then the record with it.
RECORD_BODY = struct.Struct("<" + "".join(code for _, code, _ in FIELDS))
RECORD = struct.Struct(RECORD_BODY.format + "I")
#: Units of the SI view (:meth:`FlightLog.si`), for exports and plots.
UNITS: dict[str, str] = {
    "t_us": "us", "pitch": "rad", "pitch_rate": "rad/s", "roll": "rad", "roll_rate": "rad/s",
    "yaw": "rad", "yaw_rate": "rad/s", "acc_x": "m/s^2", "acc_y": "m/s^2", "acc_z": "m/s^2",
    "pressure": "hPa", "alt": "m", "climb": "m/s", "pitch_ref": "rad", "alt_ref": "m",
    "pitch_err": "rad", "alt_err": "m", "tail_cmd": "rad", "tail_rot_cmd": "rad",
    "servo_left": "us", "servo_right": "us", "throttle": "us", "fold_right": "us",
    "fold_left": "us",
}  # fmt: skip

FLAG_FRESH = 1  # a new sensor sample arrived for this tick
FLAG_SATURATED = 2  # the tail command hit its limit
FLAG_BARO_ZEROED = 4  # the altitude zero has been taken
FLAG_LATERAL = 8  # the bank loop ran this tick

_NUMPY = {"I": "<u4", "i": "<i4", "H": "<u2", "B": "u1"}
_DTYPE = np.dtype([(name, _NUMPY[code]) for name, code, _ in FIELDS] + [("crc32", "<u4")])
assert _DTYPE.itemsize == RECORD.size == 100


class FlightLogError(ProtocolError):
    """Bytes that are not a readable flight log (magic, version, header CRC, sizes)."""


@dataclass(frozen=True)
class Param:
    name: str
    type: int  # PARAM_INT32 or PARAM_REAL32
    value: float  # the stored int32, or the REAL32 in engineering units


@dataclass(frozen=True)
class Header:
    version: int
    header_size: int
    record_size: int
    tick_us: int
    flight: int
    flights_dropped: int
    start_us: int
    vehicle: str
    firmware: str
    sw_version: int
    sysid: int
    compid: int
    ref_identity: int
    ref_samples: int
    ref_period_us: int
    params: tuple[Param, ...]

    def param(self, name: str) -> Param | None:
        for p in self.params:
            if p.name == name:
                return p
        return None


def _ascii(raw: bytes, what: str) -> str:
    text = raw.rstrip(b"\0")
    try:
        return text.decode("ascii")
    except UnicodeDecodeError:
        raise FlightLogError(f"flight log header: {what} is not ASCII") from None


def _name(text: str, what: str) -> bytes:
    raw = text.encode("ascii")
    if len(raw) > 16 or b"\0" in raw:
        raise ValueError(f"{what} {text!r}: at most 16 ASCII characters")
    return raw


def encode_header(
    *,
    flight: int,
    flights_dropped: int,
    start_us: int,
    firmware: str,
    sw_version: int,
    sysid: int,
    compid: int,
    ref_identity: int,
    ref_samples: int,
    ref_period_us: int,
    params: Sequence[Param],
    tick_us: int = 10_000,
    vehicle: str = VEHICLE,
) -> bytes:
    """The header bytes of a new log (see the module doc)."""
    size = HEADER_FIXED.size + PARAM.size * len(params) + CRC.size
    fixed = HEADER_FIXED.pack(
        MAGIC, VERSION, size, RECORD.size, tick_us, flight, flights_dropped, start_us,
        _name(vehicle, "vehicle"), _name(firmware, "firmware"), sw_version, sysid, compid,
        len(params), ref_identity, ref_samples, ref_period_us,
    )  # fmt: skip
    parts = [fixed]
    for p in params:
        if p.type == PARAM_INT32:
            value = struct.pack("<i", int(p.value))
        elif p.type == PARAM_REAL32:
            value = struct.pack("<f", p.value)
        else:
            raise ValueError(f"parameter {p.name}: type {p.type} is neither INT32 nor REAL32")
        parts.append(PARAM.pack(_name(p.name, "parameter name"), p.type, value))
    body = b"".join(parts)
    return body + CRC.pack(zlib.crc32(body))


def encode_record(values: Iterable[int]) -> bytes:
    """One record from its field values in :data:`FIELDS` order (CRC appended)."""
    body = RECORD_BODY.pack(*values)
    return body + CRC.pack(zlib.crc32(body))


def decode_header(data: bytes) -> Header:
    """The header of a log (raises :class:`FlightLogError` naming what is wrong)."""
    if data[: len(MAGIC)] != MAGIC:
        raise FlightLogError(f"not a B2 flight log (magic {bytes(data[:4])!r}, expected {MAGIC!r})")
    if len(data) < HEADER_FIXED.size + CRC.size:
        raise FlightLogError(f"flight log truncated: {len(data)} bytes, no whole header")
    (_magic, version, size, record_size, tick_us, flight, dropped, start_us, vehicle,
     firmware, sw_version, sysid, compid, n_params, ref_id, ref_n,
     ref_period) = HEADER_FIXED.unpack_from(data)  # fmt: skip
    if version != VERSION:
        raise FlightLogError(f"flight log version {version} (this reader knows {VERSION})")
    if size != HEADER_FIXED.size + PARAM.size * n_params + CRC.size:
        raise FlightLogError(f"flight log header size {size} does not match its {n_params} params")
    if len(data) < size:
        raise FlightLogError(f"flight log truncated: {len(data)} bytes, header needs {size}")
    (crc,) = CRC.unpack_from(data, size - CRC.size)
    if zlib.crc32(data[: size - CRC.size]) != crc:
        raise FlightLogError("flight log header CRC mismatch (corrupt header)")
    if record_size < RECORD.size:
        raise FlightLogError(f"flight log record size {record_size} < {RECORD.size}")
    if tick_us <= 0:
        raise FlightLogError("flight log header: tick_us is 0")
    params = []
    for i in range(n_params):
        raw_name, ptype, raw = PARAM.unpack_from(data, HEADER_FIXED.size + i * PARAM.size)
        if ptype == PARAM_INT32:
            value: float = struct.unpack("<i", raw)[0]
        elif ptype == PARAM_REAL32:
            value = struct.unpack("<f", raw)[0]
        else:
            raise FlightLogError(f"flight log header: parameter type {ptype} unknown")
        params.append(Param(_ascii(raw_name, "a parameter name"), ptype, value))
    return Header(
        version, size, record_size, tick_us, flight, dropped, start_us,
        _ascii(vehicle, "vehicle"), _ascii(firmware, "firmware"), sw_version, sysid, compid,
        ref_id, ref_n, ref_period, tuple(params),
    )  # fmt: skip


@dataclass(frozen=True)
class FlightLog:
    """A decoded log: the header, its whole valid records (a numpy structured array with the
    fields of :data:`FIELDS`), and what was not readable."""

    header: Header
    records: np.ndarray
    bad_records: int  # whole records whose CRC did not match (skipped)
    trailing_bytes: int  # a partial record at the end (a write cut short)

    def __len__(self) -> int:
        return int(self.records.size)

    @property
    def truncated(self) -> bool:
        return self.trailing_bytes > 0

    def si(self, name: str) -> np.ndarray:
        """A field in SI (Q formats divided out; ``t_us`` as seconds since the first record,
        the header's ``start_us``: see :data:`UNITS` for the others)."""
        raw = self.records[name]
        if name == "t_us":
            start = self.header.start_us & 0xFFFFFFFF
            return ((raw.astype(np.int64) - start) % (1 << 32)).astype(float) / 1e6
        frac = _FRAC[name]
        return raw.astype(float) / (1 << frac) if frac is not None else raw.astype(float)


_FRAC: dict[str, int | None] = {name: frac for name, _, frac in FIELDS}


def decode(data: bytes) -> FlightLog:
    """Decode a log; whole records with a bad CRC are skipped and counted, a partial record at
    the end is counted (``trailing_bytes``). Raises :class:`FlightLogError` for the header."""
    header = decode_header(data)
    body = memoryview(data)[header.header_size :]
    n = len(body) // header.record_size
    trailing = len(body) - n * header.record_size
    if header.record_size == RECORD.size:
        raw = np.frombuffer(body[: n * RECORD.size], dtype=_DTYPE)
    else:  # a later version's longer records: the fields this reader knows
        names = list(_DTYPE.names or ())
        spec: dict[str, Any] = {
            "names": names,
            "formats": [_DTYPE.fields[k][0] for k in names],  # type: ignore[index]
            "offsets": [_DTYPE.fields[k][1] for k in names],  # type: ignore[index]
            "itemsize": header.record_size,
        }
        dt = np.dtype(spec)  # type: ignore[call-overload]
        raw = np.frombuffer(body[: n * header.record_size], dtype=dt)
    ok = np.fromiter(
        (
            zlib.crc32(body[i * header.record_size : i * header.record_size + RECORD_BODY.size])
            == int(raw["crc32"][i])
            for i in range(n)
        ),
        dtype=bool,
        count=n,
    )
    records = np.array(raw[ok], dtype=_DTYPE) if n else np.zeros(0, dtype=_DTYPE)
    return FlightLog(header, records, int(n - ok.sum()), trailing)


def log_name(flight: int) -> str:
    """The file name of flight ``flight`` (``000042.b2l``)."""
    return f"{flight:06d}{SUFFIX}"


def flight_of(name: str) -> int | None:
    """The flight number of a log file name, or None when it is not one."""
    stem, dot, ext = name.partition(".")
    if dot and "." + ext == SUFFIX and len(stem) == 6 and stem.isdigit():
        return int(stem)
    return None
