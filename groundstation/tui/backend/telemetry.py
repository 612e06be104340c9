"""The telemetry side of the backend: recorded flights, export and plots."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from groundstation.errors import B2Error
from groundstation.tui.model import LogEntry

EXPORT_MODULE = "groundstation.telemetry.export"
PLOT_MODULE = "groundstation.telemetry.plots"


def _module(name: str, what: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name != name:
            raise
        raise B2Error(f"{what} is not available in this build ({name} is missing)") from exc


def recordings(log_dir: Path) -> Sequence[LogEntry]:
    """The ``.tlog`` files in ``log_dir``, newest name first."""
    if not log_dir.is_dir():
        return ()
    logs = sorted(log_dir.glob("*.tlog"), key=lambda p: p.name, reverse=True)
    return tuple(LogEntry(p, p.stat().st_size) for p in logs)


def export(log: Path, fmt: str, out_dir: Path) -> Path:
    mod = _module(EXPORT_MODULE, "export")
    out = out_dir / f"{log.stem}.{fmt}"
    result = mod.export(log, out, fmt)
    return Path(result) if result is not None else out


def plot(log: Path, out_dir: Path) -> Path:
    mod = _module(PLOT_MODULE, "plotting")
    out = out_dir / f"{log.stem}.png"
    result = mod.plot_flight(log, out)
    return Path(result) if result is not None else out
