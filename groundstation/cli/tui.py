"""``b2gs tui``: the terminal ground station (Textual)."""

from __future__ import annotations

import argparse
import signal
from pathlib import Path
from types import FrameType

from groundstation.errors import InputError
from groundstation.fileio import shown
from groundstation.tui.config import DEFAULT_BAUD, TuiConfig, default_recent_ports_file


def _directory(path: str, what: str, *, must_exist: bool) -> Path:
    """``path`` resolved; InputError before the app starts if it cannot be that directory."""
    p = Path(path).expanduser().resolve()
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {shown(path)} is a file, not a directory")
    if must_exist and not p.exists():
        raise InputError(f"{what} {shown(path)} does not exist")
    return p


def config_from_args(args: argparse.Namespace) -> TuiConfig:
    return TuiConfig(
        port=args.port,
        baud=args.baud,
        hil=args.hil,
        plan_dir=_directory(args.plans, "plans directory", must_exist=True),
        log_dir=_directory(args.logs, "logs directory", must_exist=False),
        flash_dir=None
        if args.flash is None
        else _directory(args.flash, "flash directory", must_exist=False),
        record_on_connect=args.record,
        recent_ports_file=default_recent_ports_file(),
    )


def _run(args: argparse.Namespace) -> int:
    from groundstation.tui.app import make_app  # noqa: PLC0415 (Textual only for this command)

    app = make_app(config_from_args(args))

    def hang_up(signum: int, _frame: FrameType | None) -> None:
        # a closed terminal or a kill: leave through the app, so the backend stops the
        # b2fc it started (in its own session, it would not get the signal itself)
        app.exit(return_code=128 + signum)

    previous = {sig: signal.signal(sig, hang_up) for sig in (signal.SIGHUP, signal.SIGTERM)}
    try:
        code = app.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return int(code or 0)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("tui", help="terminal ground station: plan, upload, params, fly, logs")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--port", metavar="URL", help="telemetry link (pyserial URL or device)")
    where.add_argument(
        "--hil", action="store_true", help="start b2fc on ptys and fly the simulated plant"
    )
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="telemetry baud rate")
    p.add_argument("--flash", metavar="DIR", help="emulated flash of the HIL b2fc (default: temp)")
    p.add_argument("--plans", default=".", metavar="DIR", help="where .b2r plans are kept")
    p.add_argument("--logs", default="flights", metavar="DIR", help="where .tlog files go")
    p.add_argument("--record", action="store_true", help="record a .tlog from connect")
    p.set_defaults(func=_run)
