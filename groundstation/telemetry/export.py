"""Export a ``.tlog`` to per-message tables in SI units: CSV, Parquet or MAT.

An on-board flight log (``.b2l``, recognized by its magic; :mod:`.flightlog`) exports the
same way, as the tables ``FLIGHT_LOG``, ``FLIGHT_LOG_HEADER`` and ``FLIGHT_LOG_PARAMS``.

Layout (documented in docs/link.md): one table per message type, rows in log order, with

* ``time_s``: log time of the record (seconds since the Unix epoch, or since the virtual
  clock's start for HIL logs), ``link`` (0 received, 3 sent), ``sysid``, ``compid``;
* the message's fields by their MAVLink names; ``time_boot_ms`` kept as is wherever the
  message has it; B2_CONTROL's Q16.16 fields converted to SI (rad, m), its ``t_ref_ms``
  to ``t_ref_s``; PARAM_VALUE's number in ``value`` (C-cast: b2fc sends REAL32); arrays
  spread over ``name_0 .. name_k``; FILE_TRANSFER_PROTOCOL's payload reduced to its FTP
  header fields (``ftp_*``); SETUP_SIGNING is never exported (it would hold the key).

Targets, each written atomically (:mod:`groundstation.fileio`: a temporary sibling, then a
rename, with the user's umask):

* ``csv``: a directory of ``<MESSAGE>.csv``, or a zip of them when OUT ends in ``.zip``;
* ``parquet``: a directory of ``<MESSAGE>.parquet`` (pyarrow), one file per message type:
  ``pq.read_table(OUT / "B2_CONTROL.parquet")`` is that message's table. OUT may not end in
  ``.parquet``: it is a directory, and ``pq.read_table`` of a directory would read the
  different tables as one dataset with the first file's schema (the rest null);
* ``mat``: one ``.mat`` file with a struct per message (scipy.io.savemat).

An existing OUT is refused unless ``force``; even then a directory is replaced only when it
holds nothing but ``<MESSAGE>.csv``/``<MESSAGE>.parquet`` files (an earlier export), and the
log itself is never an output. A log that is empty, or of which no frame decodes, is an
:class:`~groundstation.errors.InputError`; frames that do not decode are counted in the
:class:`~groundstation.telemetry.tlog.ReadReport`.
"""

from __future__ import annotations

import csv
import io
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import scipy.io

from groundstation.errors import InputError, OutputError
from groundstation.fileio import (
    atomic_directory,
    atomic_path,
    check_output,
    check_output_directory,
    read_input,
    shown,
)
from groundstation.link.b2_messages import B2Control
from groundstation.link.messages import (
    FileTransferProtocol,
    Message,
    OtherMessage,
    ParamValue,
    ServoOutputRaw,
    SetupSigning,
)
from groundstation.telemetry.flightlog import (
    decode_flight_log,
    flight_log_tables,
    is_flight_log,
)
from groundstation.telemetry.tlog import ReadReport, read_frames
from protocols.ftp import FtpPayload

FORMATS = ("csv", "parquet", "mat")


@dataclass
class Table:
    """Columns of one message type (lists of equal length)."""

    name: str
    columns: dict[str, list[Any]] = field(default_factory=dict)
    rows: int = 0

    def append(self, row: dict[str, Any]) -> None:
        for key in row:
            if key not in self.columns:
                self.columns[key] = [None] * self.rows
        for key, col in self.columns.items():
            col.append(row.get(key))
        self.rows += 1


def _flatten(name: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            out[f"{name}_{i}"] = v
    elif isinstance(value, bytes):
        out[name] = value.hex()
    else:
        out[name] = value


def message_row(msg: Message) -> dict[str, Any]:
    """One message as a flat dict of SI values (see the module docs)."""
    out: dict[str, Any] = {}
    if isinstance(msg, B2Control):
        si = msg.si
        out["time_boot_ms"] = msg.time_boot_ms
        for f in fields(si):
            if f.name != "time_boot_s":
                v = getattr(si, f.name)
                out[f.name] = int(v) if isinstance(v, bool) else v
        return out
    if isinstance(msg, FileTransferProtocol):
        p = FtpPayload.decode(msg.payload)
        out.update(target_system=msg.target_system, target_component=msg.target_component)
        for k in ("seq", "session", "opcode", "size", "req_opcode", "burst_complete", "offset"):
            out[f"ftp_{k}"] = getattr(p, k)
        return out
    if isinstance(msg, ServoOutputRaw):
        out.update(time_usec=msg.time_usec, port=msg.port)
        for i, v in enumerate(msg.servo, start=1):
            out[f"servo{i}_raw"] = v
        return out
    if isinstance(msg, OtherMessage):
        for k, v in msg.values:
            _flatten(k, v, out)
        return out
    for f in fields(msg):
        _flatten(f.name, getattr(msg, f.name), out)
    if isinstance(msg, ParamValue):
        out["value"] = msg.param_value
    return out


def message_name(msg: Message) -> str:
    return msg.name if isinstance(msg, OtherMessage) else msg.NAME


def load_tables(path: str | Path, report: ReadReport | None = None) -> dict[str, Table]:
    """Every message of a .tlog, grouped per type (a truncated last record is skipped)."""
    tables: dict[str, Table] = {}
    for rec, frame in read_frames(path, report):
        msg = frame.message
        if isinstance(msg, SetupSigning):
            continue
        name = message_name(msg)
        row = {"time_s": rec.time_s, "link": rec.link, "sysid": frame.sysid, "compid": frame.compid}
        row.update(message_row(msg))
        tables.setdefault(name, Table(name)).append(row)
    return dict(sorted(tables.items()))


def _array(values: list[Any]) -> np.ndarray:
    if None not in values and all(isinstance(v, bool | int | np.integer) for v in values):
        return np.asarray(values, dtype=np.int64)
    if all(isinstance(v, int | float | np.number) for v in values if v is not None):
        return np.asarray([np.nan if v is None else v for v in values], dtype=np.float64)
    return np.asarray(["" if v is None else str(v) for v in values], dtype=object)


def _csv_bytes(table: Table) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table.columns)
    w.writerows(zip(*table.columns.values(), strict=True))
    return buf.getvalue().encode()


def _write_csv_zip(tables: dict[str, Table], tmp: Path) -> None:
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, t in tables.items():
            z.writestr(f"{name}.csv", _csv_bytes(t))


def _write_csv(table: Table, path: Path) -> None:
    path.write_bytes(_csv_bytes(table))


def _write_parquet(table: Table, path: Path) -> None:
    arrays = {}
    for k, v in table.columns.items():
        a = _array(v)
        arrays[k] = pa.array(a.tolist() if a.dtype == object else a)
    pq.write_table(pa.table(arrays), path)


def _write_mat(tables: dict[str, Table], tmp: Path) -> None:
    data = {name: {k: _array(v) for k, v in t.columns.items()} for name, t in tables.items()}
    with tmp.open("wb") as f:
        scipy.io.savemat(f, data, long_field_names=True, do_compression=True)


#: Per directory format: the per-table writer and the file suffix.
_DIRECTORY_WRITERS: dict[str, tuple[Callable[[Table, Path], None], str]] = {
    "csv": (_write_csv, ".csv"),
    "parquet": (_write_parquet, ".parquet"),
}
_EXPORT_FILE = re.compile(r"^[A-Z0-9_]+\.(csv|parquet)$")


def _earlier_export(entry: Path) -> bool:
    """What an export directory holds: ``<MESSAGE>.csv`` or ``<MESSAGE>.parquet`` files."""
    return bool(_EXPORT_FILE.match(entry.name)) and entry.is_file() and not entry.is_symlink()


@dataclass(frozen=True)
class _Target:
    """Where an export goes, checked before the log is read (:func:`_plan_target`)."""

    fmt: str
    path: Path
    directory: bool


def _plan_target(log: str | Path, fmt: str, out: str | Path, *, force: bool = False) -> _Target:
    """Check ``out`` for ``fmt`` under the output policy (module docstring); OutputError if
    it cannot be written there."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    path = Path(out)
    suffix = path.suffix.lower()
    if fmt == "mat" or (fmt == "csv" and suffix == ".zip"):
        if fmt == "mat" and suffix != ".mat":
            raise OutputError(f"a MAT export is one file: name it FILE.mat, not {shown(path)}")
        return _Target(fmt, check_output(path, force=force, inputs=[log]), directory=False)
    if suffix in (".parquet", ".csv", ".mat", ".zip", ".tlog", ".b2l"):
        raise OutputError(
            f"a {fmt} export is a directory with one {_DIRECTORY_WRITERS[fmt][1]} file per "
            f"message type (docs/link.md); name a directory, not {shown(path)}"
        )
    checked = check_output_directory(path, force=force, ours=_earlier_export, inputs=[log])
    return _Target(fmt, checked, directory=True)


def _write_tables(tables: dict[str, Table], target: _Target) -> None:
    """Write ``tables`` at a checked ``target``, atomically."""
    if target.directory:
        writer, suffix = _DIRECTORY_WRITERS[target.fmt]
        with atomic_directory(target.path, replace=target.path.exists()) as tmp:
            for name, t in tables.items():
                writer(t, tmp / f"{name}{suffix}")
        return
    with atomic_path(target.path) as tmp:
        (_write_mat if target.fmt == "mat" else _write_csv_zip)(tables, tmp)


def export(
    log: str | Path, fmt: str, out: str | Path, *, force: bool = False
) -> tuple[dict[str, Table], ReadReport]:
    """Read ``log`` and write it as ``fmt`` at ``out``; returns the tables and read report.

    The output is checked before the log is read, and nothing is written when the log is
    empty or nothing in it decodes (InputError)."""
    target = _plan_target(log, fmt, out, force=force)
    report = ReadReport()
    head = read_input(log, what="log")
    if is_flight_log(head):  # an on-board log (.b2l) downloaded from the flight computer
        flight = decode_flight_log(head, f"flight log {shown(log)}")
        report.records, report.truncated_bytes = len(flight), flight.trailing_bytes
        report.undecodable = flight.bad_records
        tables = {}
        for name, columns in flight_log_tables(flight).items():
            tables[name] = Table(name, columns, len(next(iter(columns.values()))))
        if not len(flight):
            raise InputError(f"flight log {shown(log)}: no whole record; nothing exported")
        _write_tables(tables, target)
        return tables, report
    tables = load_tables(log, report)
    if not tables:
        raise InputError(f"log {shown(log)}: {_nothing_decoded(report)}; nothing exported")
    _write_tables(tables, target)
    return tables, report


def _nothing_decoded(report: ReadReport) -> str:
    if report.records == 0:
        return "no whole record" if report.truncated_bytes else "the file is empty"
    if report.undecodable == report.records:
        return (
            f"none of its {report.records} records decodes as MAVLink 2 of the B2 dialect "
            f"(bad CRC or unknown message)"
        )
    return "it holds only messages that are never exported (SETUP_SIGNING)"
