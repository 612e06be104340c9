"""The telemetry side of the backend: recorded logs, their flights, export and plots."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from groundstation.telemetry import export as tlog_export
from groundstation.telemetry import plots
from groundstation.telemetry.flights import split_flights
from groundstation.tui.model import FlightInfo, FlightTrace, LogEntry

DEG = 180.0 / math.pi


def recordings(log_dir: Path) -> Sequence[LogEntry]:
    """The ``.tlog`` recordings and the downloaded on-board logs (``.b2l``) in ``log_dir``,
    newest name first, with their size now."""
    if not log_dir.is_dir():
        return ()
    found = [p for p in log_dir.iterdir() if p.suffix in (".tlog", ".b2l") and p.is_file()]
    logs = sorted(found, key=lambda p: p.name, reverse=True)
    return tuple(LogEntry(p, p.stat().st_size) for p in logs)


def _t(a: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in a)


def flights(log: Path) -> Sequence[FlightTrace]:
    out = []
    for f in split_flights(log):
        p_rms, p_max = f.pitch_error()
        a_rms, a_max = f.alt_error()
        info = FlightInfo(
            index=f.index,
            outcome=f.outcome,
            start_s=f.start_board_s,
            duration_s=f.duration_s,
            samples=int(f.t.size),
            pitch_rms_deg=p_rms * DEG,
            pitch_max_deg=p_max * DEG,
            alt_rms_m=a_rms,
            alt_max_m=a_max,
            faults=f.faults,
        )
        out.append(
            FlightTrace(
                info,
                _t(f.t),
                _t(f.pitch),
                _t(f.pitch_ref),
                _t(f.alt),
                _t(f.alt_ref),
                _t(f.roll),
                _t(f.roll_ref),
                _t(f.yaw),
                _t(f.yaw_ref),
                _t(f.t_lat),
            )
        )
    return out


def export_target(log: Path, fmt: str, out_dir: Path) -> Path:
    """Where an export goes: ``<stem>-csv/`` and ``<stem>-parquet/`` are directories of one
    table per message, ``<stem>.mat`` one file."""
    return out_dir / (f"{log.stem}.mat" if fmt == "mat" else f"{log.stem}-{fmt}")


def export(log: Path, fmt: str, out_dir: Path, *, force: bool = False) -> Path:
    """Write ``log`` as ``fmt`` (csv, parquet, mat) beside it; an earlier export of this log
    is replaced only with ``force`` (OutputError otherwise; the UI asks first)."""
    target = export_target(log, fmt, out_dir)
    tlog_export.export(log, fmt, target, force=force)
    return target


def plot_target(log: Path, out_dir: Path) -> Path:
    return out_dir / f"{log.stem}.png"


def plot(log: Path, out_dir: Path, *, force: bool = False) -> Path:
    """Pitch and altitude of the log's flights against their reference, as a PNG (each
    flight on its own time since its trigger); an earlier plot is replaced only with
    ``force``."""
    return plots.plot_flights([log], plot_target(log, out_dir), force=force)
