"""What every command that talks to a flight computer shares: the port arguments, the
signing key, and :func:`connect` (open, sign if asked, wait for the heartbeat)."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator

from groundstation.errors import LinkTimeout
from groundstation.fileio import shown
from groundstation.link.connection import Connection
from groundstation.link.signing import KeyFile, key_from_env, read_key_file
from groundstation.telemetry.tlog import TlogWriter
from protocols.hil import TELEMETRY_BAUD


def signing_key(args: argparse.Namespace) -> bytes | None:
    if getattr(args, "passphrase_env", None):
        return key_from_env(args.passphrase_env)
    if getattr(args, "key_file", None):
        return read_key_file(args.key_file)
    return None


@contextlib.contextmanager
def connect(args: argparse.Namespace, recorder: TlogWriter | None = None) -> Iterator[Connection]:
    """Open the port, sign if asked, and wait for the flight computer's heartbeat."""
    conn = Connection(args.port, args.baud, recorder=recorder)
    key = signing_key(args)
    conn.open()
    try:
        if key is not None:
            conn.enable_signing(key)
        try:
            conn.wait_heartbeat(args.timeout)
        except LinkTimeout as exc:
            raise LinkTimeout(f"{exc}{_key_hint(args) if key is not None else ''}") from None
        yield conn
    finally:
        conn.close()


def _key_hint(args: argparse.Namespace) -> str:
    pending = KeyFile(args.key_file).pending_path if getattr(args, "key_file", None) else None
    if pending is not None and pending.exists():
        return (
            f" (or the signing key: a key change was interrupted, {shown(pending)} is there; "
            f"'b2gs signing rotate --key-file {shown(args.key_file)}' finishes it)"
        )
    return " (or the signing key)"


def add_port_arguments(p: argparse.ArgumentParser, *, signing: bool = True) -> None:
    p.add_argument("--port", required=True, help="serial device, pty path or pyserial URL")
    p.add_argument("--baud", type=int, default=TELEMETRY_BAUD, help="default %(default)s")
    p.add_argument(
        "--timeout",
        type=float,
        default=5.0,
        help="seconds to wait for the flight computer's heartbeat (default %(default)s)",
    )
    if signing:
        g = p.add_mutually_exclusive_group()
        g.add_argument("--key-file", help="MAVLink 2 signing key file (from 'b2gs signing setup')")
        g.add_argument("--passphrase-env", metavar="VAR", help="signing passphrase in env VAR")


def transfer_progress(quiet: bool) -> Callable[[int, int], None]:
    """An FTP transfer's ``on_progress``: a line on stderr every 10 %, none when ``quiet``."""
    last = -1

    def progress(done: int, total: int) -> None:
        nonlocal last
        pct = 100 * done // max(total, 1)
        if pct // 10 != last // 10 and not quiet:
            print(f"  {pct:3d} % ({done}/{total} bytes)", file=sys.stderr)
        last = pct

    return progress
