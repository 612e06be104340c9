"""The ``.tlog`` recorder and reader.

Format (the ground-station convention QGroundControl, Mission Planner and MAVProxy share):
per record an 8-byte big-endian timestamp in microseconds since the Unix epoch, then one
raw MAVLink frame. As MAVProxy does, the low two bits of the timestamp carry the link:
received frames are link 0, frames the ground station sent are link 3 (pymavlink's
``mavlogfile`` exposes them as ``msg._link``; ``mavlogdump.py --link 3`` shows our sends).

Crash safety: each record goes to the kernel with one ``os.write`` as soon as it is
recorded (no user-space buffer), so a ground station killed with SIGKILL leaves every
record it had written, and at worst a partial last one, which :func:`read_records` skips.
Timestamps come from the caller (the connection's injectable clock), so a run on
virtual time logs identical bytes for the same seed.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import struct
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from groundstation.errors import OutputError
from groundstation.fileio import read_input, shown
from groundstation.link.codec import MAGIC_V2, Frame, MavCodec, frame_length
from protocols.errors import ProtocolError

STAMP = struct.Struct(">Q")
LINK_RX = 0
LINK_TX = 3
DEFAULT_LOG_DIR = Path("logs")
MAGIC_V1 = 0xFE


class TlogFormatError(ProtocolError):
    """A .tlog is damaged somewhere other than its last record."""


class LogExistsError(OutputError):
    """A new log was asked for at a path that exists (logs are never overwritten)."""


class TlogWriter:
    """Append-only recorder; ``record`` is thread-safe and matches the connection's Recorder."""

    def __init__(self, path: str | Path, *, exclusive: bool = True) -> None:
        """A new log at ``path`` (``exclusive``: refused if it exists; else truncated)."""
        self.path = Path(path)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_CLOEXEC
        flags |= os.O_EXCL if exclusive else os.O_TRUNC
        try:
            self._fd: int | None = os.open(self.path, flags, 0o666)  # the umask applies
        except FileExistsError:
            raise LogExistsError(f"log {shown(self.path)} exists; choose another name") from None
        except OSError as exc:
            raise OutputError(f"cannot create log {shown(self.path)}: {exc.strerror}") from None
        self._lock = threading.Lock()
        self.records = 0
        self.bytes_written = 0

    def record(self, raw: bytes, link: int, time_us: int) -> None:
        """Append one frame received (link 0) or sent (link 3) at ``time_us``."""
        if not 0 <= link <= 3:
            raise ValueError(f"tlog link number must be 0..3, got {link}")
        rec = STAMP.pack((time_us & ~3) | link) + raw
        with self._lock:
            if self._fd is None:
                raise ValueError(f"recorder for {self.path} is closed")
            view = memoryview(rec)
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
            self.records += 1
            self.bytes_written += len(rec)

    def close(self) -> None:
        with self._lock:
            if self._fd is not None:
                fd, self._fd = self._fd, None
                os.fsync(fd)
                os.close(fd)

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def log_name(time_us: int, n: int) -> str:
    """``YYYYmmdd-HHMMSS-<n>.tlog`` for a Unix time in us (UTC, so virtual time is stable)."""
    stamp = dt.datetime.fromtimestamp(time_us / 1e6, tz=dt.UTC).strftime("%Y%m%d-%H%M%S")
    return f"{stamp}-{n}.tlog"


def open_flight_log(log_dir: str | Path = DEFAULT_LOG_DIR, *, time_us: int) -> TlogWriter:
    """A new recorder at ``log_dir/YYYYmmdd-HHMMSS-<n>.tlog`` (n: first free from 1)."""
    directory = Path(log_dir)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make log directory {shown(directory)}: {exc.strerror}") from None
    for n in range(1, 10_000):
        with contextlib.suppress(LogExistsError):  # taken: try the next number
            return TlogWriter(directory / log_name(time_us, n), exclusive=True)
    raise OutputError(f"no free log name in {shown(directory)} for this second")


@dataclass(frozen=True, slots=True)
class TlogRecord:
    time_us: int  # with the link bits cleared
    link: int
    raw: bytes
    offset: int

    @property
    def time_s(self) -> float:
        return self.time_us / 1e6


@dataclass
class ReadReport:
    records: int = 0
    truncated_bytes: int = 0  # a partial last record (a recorder killed mid-write)
    undecodable: int = 0


def _frame_len(data: bytes, pos: int, source: str) -> int | None:
    """Frame length at ``pos`` from its header, or None if too few bytes to tell."""
    if pos >= len(data):
        return None
    magic = data[pos]
    if magic == MAGIC_V2:
        return frame_length(data[pos : pos + 3]) if pos + 3 <= len(data) else None
    if magic == MAGIC_V1:
        return data[pos + 1] + 8 if pos + 2 <= len(data) else None
    raise TlogFormatError(
        f"{source}: byte {pos}: 0x{magic:02x} is not a MAVLink start marker "
        "(not a .tlog, or damaged there)"
    )


def read_records(path: str | Path, report: ReadReport | None = None) -> Iterator[TlogRecord]:
    """Every whole record of a .tlog; a truncated last record is counted, not an error.

    The file is read whole first (:func:`~groundstation.fileio.read_input`: a missing,
    unreadable or non-regular file is an InputError naming it)."""
    data = read_input(path, what="log")
    source = f"log {shown(path)}"
    rep = report if report is not None else ReadReport()
    pos = 0
    end = len(data)
    while pos < end:
        if end - pos < STAMP.size + 3:
            rep.truncated_bytes = end - pos
            return
        (stamp,) = STAMP.unpack_from(data, pos)
        length = _frame_len(data, pos + STAMP.size, source)
        if length is None or pos + STAMP.size + length > end:
            rep.truncated_bytes = end - pos
            return
        start = pos + STAMP.size
        yield TlogRecord(stamp & ~3, stamp & 3, data[start : start + length], pos)
        rep.records += 1
        pos = start + length


def read_frames(
    path: str | Path, report: ReadReport | None = None
) -> Iterator[tuple[TlogRecord, Frame]]:
    """Records decoded into frames (dataclass messages); undecodable frames are counted."""
    codec = MavCodec()
    rep = report if report is not None else ReadReport()
    for rec in read_records(path, rep):
        frame = codec.decode_frame(rec.raw)
        if frame is None:
            rep.undecodable += 1
            continue
        yield rec, frame
