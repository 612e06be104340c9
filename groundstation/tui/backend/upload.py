"""The upload side of the backend: a ``.b2r`` reference read and checked here (nothing sent),
then sent to the flight computer by MAVLink FTP, staged or activated, with the flight
computer's CRC32 compared against the file's."""

from __future__ import annotations

from pathlib import Path

from groundstation.errors import CommandRefused
from groundstation.fileio import read_input
from groundstation.link.client import FlightComputer, validate_reference
from groundstation.tui.interface import BytesProgressFn
from groundstation.tui.model import ReferenceInfo, UploadOutcome
from protocols import b2r
from protocols.ftp import file_crc32
from protocols.wire import REF_STORE_BYTES


def read_reference(path: Path) -> tuple[bytes, b2r.ReferenceTable]:
    """The file and its table, checked as the flight computer would check it."""
    data = read_input(path, what="reference", max_bytes=REF_STORE_BYTES,
                      limit="the flight computer's reference store")  # fmt: skip
    return data, validate_reference(data, str(path))


def reference_info(path: Path) -> ReferenceInfo:
    data, table = read_reference(path)
    return ReferenceInfo(
        path,
        len(data),
        table.identity,
        tuple(c.name for c in table.channels),
        table.duration_s,
    )


def send(
    fc: FlightComputer, path: Path, data: bytes, progress: BytesProgressFn, activate: bool
) -> UploadOutcome:
    """Upload ``data`` (the checked contents of ``path``) by FTP, then with ``activate`` make it
    the active reference; refused unless the flight computer's CRC32 is the file's."""
    local_crc = file_crc32(data)
    if activate:
        crc = fc.upload_reference(data, on_progress=progress).upload.crc32
    else:
        crc = fc.stage_reference(data, on_progress=progress).crc32
    if crc != local_crc:  # the FTP service checks this too; never show a wrong "verified"
        raise CommandRefused(f"CRC32 mismatch: file 0x{local_crc:08x}, FC 0x{crc:08x}")
    return UploadOutcome(path, len(data), crc, b2r.identity(data), activate)
