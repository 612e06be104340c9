"""How ``b2gs tui`` was started (shared by the app and the backend adapter)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_BAUD = 115200


@dataclass(frozen=True)
class TuiConfig:
    """``port``: pyserial URL of the telemetry link (``None``: ask, unless ``hil``). ``hil``:
    start ``b2fc`` on pseudo-terminals and the plant simulator in real-time lockstep.
    ``plan_dir``: where plans are saved and ``.b2r`` files are browsed; ``log_dir``: where
    ``.tlog`` files are recorded and exports written. ``flash_dir``: the emulated flash of the
    ``b2fc`` started in HIL mode (a temporary directory when ``None``). ``autoconnect``:
    connect on start when a port is known (or in HIL mode). ``b2fc``: the command that starts
    the flight computer (default: the ``b2fc`` beside the interpreter, or ``$B2GS_B2FC``).
    ``recent_ports_file``: where the port picker keeps the ports connected to before (``None``:
    remember nothing; the CLI uses ``$XDG_STATE_HOME/b2gs/recent-ports``).
    """

    port: str | None = None
    baud: int = DEFAULT_BAUD
    hil: bool = False
    plan_dir: Path = field(default_factory=Path.cwd)
    log_dir: Path = field(default_factory=lambda: Path.cwd() / "flights")
    flash_dir: Path | None = None
    autoconnect: bool = True
    refresh_hz: float = 20.0  # the live screens redraw at >= 15 Hz with the timer's jitter
    record_on_connect: bool = False
    heartbeat_timeout_s: float = 10.0
    b2fc: tuple[str, ...] | None = None
    recent_ports_file: Path | None = None


def default_recent_ports_file() -> Path:
    """``$XDG_STATE_HOME/b2gs/recent-ports`` (``~/.local/state`` when unset)."""
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "b2gs" / "recent-ports"
