"""The telemetry side of the backend: recorded flights, export and plots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from groundstation.telemetry import export as tlog_export
from groundstation.telemetry import plots
from groundstation.tui.model import LogEntry


def recordings(log_dir: Path) -> Sequence[LogEntry]:
    """The ``.tlog`` files in ``log_dir``, newest name first."""
    if not log_dir.is_dir():
        return ()
    logs = sorted(log_dir.glob("*.tlog"), key=lambda p: p.name, reverse=True)
    return tuple(LogEntry(p, p.stat().st_size) for p in logs)


def export_target(log: Path, fmt: str, out_dir: Path) -> Path:
    """Where an export goes: ``<stem>-csv/`` and ``<stem>-parquet/`` are directories of one
    table per message, ``<stem>.mat`` one file."""
    return out_dir / (f"{log.stem}.mat" if fmt == "mat" else f"{log.stem}-{fmt}")


def export(log: Path, fmt: str, out_dir: Path) -> Path:
    """Write ``log`` as ``fmt`` (csv, parquet, mat) beside it, replacing this log's earlier
    export (InputError for a log with nothing to export)."""
    target = export_target(log, fmt, out_dir)
    tlog_export.export(log, fmt, target, force=True)
    return target


def plot(log: Path, out_dir: Path) -> Path:
    """Pitch and altitude of the recorded flight against its reference, as a PNG (replacing
    this log's earlier plot)."""
    return plots.plot_flights([log], out_dir / f"{log.stem}.png", force=True)
