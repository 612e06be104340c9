"""Export a ``.tlog`` to per-message tables in SI units: CSV, Parquet or MAT.

Layout (documented in docs/link.md): one table per message type, rows in log order, with

* ``time_s``: log time of the record (seconds since the Unix epoch, or since the virtual
  clock's start for HIL logs), ``link`` (0 received, 3 sent), ``sysid``, ``compid``;
* the message's fields by their MAVLink names; ``time_boot_ms`` kept as is wherever the
  message has it; B2_CONTROL's Q16.16 fields converted to SI (rad, m), its ``t_ref_ms``
  to ``t_ref_s``; PARAM_VALUE's number in ``value`` (C-cast: b2fc sends REAL32); arrays
  spread over ``name_0 .. name_k``; FILE_TRANSFER_PROTOCOL's payload reduced to its FTP
  header fields (``ftp_*``); SETUP_SIGNING is never exported (it would hold the key).

Targets, each written atomically (a temporary sibling, then a rename):

* ``csv``: a directory of ``<MESSAGE>.csv``, or a zip of them when OUT ends in ``.zip``;
* ``parquet``: a directory of ``<MESSAGE>.parquet`` (pyarrow);
* ``mat``: one ``.mat`` file with a struct per message (scipy.io.savemat).
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import scipy.io

from groundstation.link.messages import (
    B2Control,
    FileTransferProtocol,
    Message,
    OtherMessage,
    ParamValue,
    ServoOutputRaw,
    SetupSigning,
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


def _replace_dir(tmp: Path, out: Path) -> None:
    """Put directory ``tmp`` at ``out``, replacing an existing directory there."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a directory")
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old)


def _write_dir(out: Path, files: Iterable[tuple[str, Any]], writer: Any) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for name, payload in files:
            writer(tmp / name, payload)
        _replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _write_file(out: Path, writer: Any) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(fd)
    try:
        writer(Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def export_csv(tables: dict[str, Table], out: Path) -> None:
    if out.suffix == ".zip":

        def write_zip(tmp: Path) -> None:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
                for name, t in tables.items():
                    z.writestr(f"{name}.csv", _csv_bytes(t))

        _write_file(out, write_zip)
        return
    items = [(f"{name}.csv", t) for name, t in tables.items()]
    _write_dir(out, items, lambda p, t: p.write_bytes(_csv_bytes(t)))


def export_parquet(tables: dict[str, Table], out: Path) -> None:
    def write(p: Path, t: Table) -> None:
        arrays = {}
        for k, v in t.columns.items():
            a = _array(v)
            arrays[k] = pa.array(a.tolist() if a.dtype == object else a)
        pq.write_table(pa.table(arrays), p)

    _write_dir(out, [(f"{name}.parquet", t) for name, t in tables.items()], write)


def export_mat(tables: dict[str, Table], out: Path) -> None:
    data = {name: {k: _array(v) for k, v in t.columns.items()} for name, t in tables.items()}

    def write(p: Path) -> None:
        with p.open("wb") as f:
            scipy.io.savemat(f, data, long_field_names=True, do_compression=True)

    _write_file(out, write)


def export(log: str | Path, fmt: str, out: str | Path) -> tuple[dict[str, Table], ReadReport]:
    """Read ``log`` and write it as ``fmt`` at ``out``; returns the tables and read report."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    report = ReadReport()
    tables = load_tables(log, report)
    target = Path(out)
    {"csv": export_csv, "parquet": export_parquet, "mat": export_mat}[fmt](tables, target)
    return tables, report
