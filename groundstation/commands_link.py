"""``b2gs upload | params | arm | disarm | fly | signing``: the flight computer over MAVLink.

Exit codes: 0 done; 1 failure, with one line on stderr naming the cause and what to try
(no port, no heartbeat, refused, timed out, invalid .b2r, flight aborted); 2 usage
(argparse, or a value that cannot be a parameter value); 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from groundstation.errors import B2Error, LinkTimeout
from groundstation.link.client import FlightComputer, validate_reference
from groundstation.link.clock import SYSTEM_CLOCK
from groundstation.link.connection import Connection
from groundstation.link.events import Event, MessageEvent
from groundstation.link.messages import B2Control, B2FcStatus
from groundstation.link.signing import (
    key_from_env,
    read_key_file,
    write_key_file,
)
from groundstation.telemetry.tlog import DEFAULT_LOG_DIR, TlogWriter, open_flight_log
from protocols.hil import TELEMETRY_BAUD

STATE_NAMES = ("BOOT", "IDLE", "REFERENCE_LOADED", "ARMED", "FLYING", "DONE", "ABORT")
FAULT_NAMES = {
    1: "PITCH_LIMIT",
    2: "SENSOR_TIMEOUT",
    4: "UART_OVERRUN",
    8: "TX_DROP",
    16: "DISARMED_IN_FLIGHT",
    32: "FLASH",
}
FLYING, DONE, ABORT = 4, 5, 6


def state_name(state: int) -> str:
    return STATE_NAMES[state] if 0 <= state < len(STATE_NAMES) else f"state {state}"


def fault_names(faults: int) -> str:
    names = [n for bit, n in FAULT_NAMES.items() if faults & bit]
    return ", ".join(names) or "none"


def _key(args: argparse.Namespace) -> bytes | None:
    if getattr(args, "passphrase_env", None):
        return key_from_env(args.passphrase_env)
    if getattr(args, "key_file", None):
        return read_key_file(args.key_file)
    return None


@contextlib.contextmanager
def connect(args: argparse.Namespace, recorder: TlogWriter | None = None) -> Iterator[Connection]:
    """Open the port, sign if asked, and wait for the flight computer's heartbeat."""
    conn = Connection(args.port, args.baud, recorder=recorder)
    key = _key(args)
    conn.open()
    try:
        if key is not None:
            conn.enable_signing(key)
        try:
            conn.wait_heartbeat(args.timeout)
        except LinkTimeout as exc:
            hint = " (or the signing key)" if key is not None else ""
            raise LinkTimeout(f"{exc}{hint}") from None
        yield conn
    finally:
        conn.close()


def _upload(args: argparse.Namespace) -> int:
    path = Path(args.file)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FileNotFoundError(f"cannot read {path}: {exc.strerror}") from None
    table = validate_reference(data, str(path))  # before anything is sent
    last = [-1]

    def progress(done: int, total: int) -> None:
        pct = 100 * done // max(total, 1)
        if pct // 10 != last[0] // 10 and not args.quiet:
            print(f"  {pct:3d} % ({done}/{total} bytes)", file=sys.stderr)
        last[0] = pct

    with connect(args) as conn:
        result = FlightComputer(conn).upload_reference(data, on_progress=progress)
    up = result.upload
    print(
        f"uploaded {path.name}: {up.size} bytes, {table.n_samples} samples x "
        f"{len(table.channels)} channels, ref_id {table.ref_id}, CRC32 0x{up.crc32:08x}, "
        f"in {up.elapsed_s:.2f} s ({up.retransmissions} re-sent); activated"
    )
    return 0


def _parse_value(args: argparse.Namespace) -> int | float:
    text = args.value
    try:
        return int(text, 0)
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        args.parser.error(f"parameter value {text!r} is not a number")
    return v


def _params(args: argparse.Namespace) -> int:
    value = _parse_value(args) if args.action == "set" else None
    if args.action in ("get", "set") and not args.name:
        args.parser.error(f"params {args.action} needs NAME")
    with connect(args) as conn:
        fc = FlightComputer(conn)
        if args.action == "list":
            for p in fc.read_params().values():
                print(f"{p.name} = {p.value}")
        elif args.action == "get":
            p = fc.read_param(args.name)
            print(f"{p.name} = {p.value}")
        else:
            assert value is not None
            try:
                p = fc.set_param(args.name, value)
            except ValueError as exc:
                if isinstance(exc, B2Error):
                    raise
                args.parser.error(str(exc))
            print(f"{p.name} = {p.value}")
    return 0


def _arm(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        fc = FlightComputer(conn)
        if args.command == "arm":
            fc.arm()
            print("armed: waiting for the hand launch")
        else:
            fc.disarm()
            print("disarmed")
    return 0


def _status_in(states: tuple[int, ...]) -> Callable[[MessageEvent], bool]:
    def pred(ev: MessageEvent) -> bool:
        return isinstance(ev.message, B2FcStatus) and ev.message.state in states

    return pred


def _fly(args: argparse.Namespace) -> int:
    if args.log:
        recorder = TlogWriter(args.log)
    else:
        recorder = open_flight_log(args.log_dir, time_us=SYSTEM_CLOCK.time_us())
    samples: list[B2Control] = []

    def collect(ev: Event) -> None:
        msg = ev.message if isinstance(ev, MessageEvent) else None
        if isinstance(msg, B2Control) and msg.state >= FLYING:
            samples.append(msg)

    try:
        with connect(args, recorder) as conn:
            sub = conn.subscribe(collect, (B2Control,))
            fc = FlightComputer(conn)
            try:
                fc.arm()
                print(f"armed; recording to {recorder.path}; waiting for the launch", flush=True)
                fc.wait_for(B2FcStatus, args.wait, _status_in((FLYING, DONE, ABORT)))
                print("launch detected: flying", flush=True)
                ev = fc.wait_for(B2FcStatus, args.max_flight, _status_in((DONE, ABORT)))
            except BaseException:
                with contextlib.suppress(B2Error, OSError):
                    fc.disarm()  # leave the vehicle safe; the original error is raised
                raise
            finally:
                sub.close()
    finally:
        recorder.close()
    status = ev.message
    assert isinstance(status, B2FcStatus)
    _summary(samples, status, recorder)
    if status.state == ABORT:
        raise B2Error(
            f"flight aborted (faults: {fault_names(status.faults)}); log in {recorder.path}"
        )
    return 0


def _summary(samples: list[B2Control], status: B2FcStatus, rec: TlogWriter) -> None:
    si = [s.si for s in samples]
    print(f"flight {state_name(status.state)}: faults {fault_names(status.faults)}")
    if si:
        dur = si[-1].t_ref_s - si[0].t_ref_s
        rms_p = math.sqrt(sum(s.pitch_err**2 for s in si) / len(si))
        rms_z = math.sqrt(sum(s.alt_err**2 for s in si) / len(si))
        print(
            f"  {len(si)} control ticks over {dur:.2f} s; RMS pitch error "
            f"{math.degrees(rms_p):.2f} deg, RMS altitude error {rms_z:.3f} m; "
            f"max altitude {max(s.alt_meas for s in si):.2f} m"
        )
    print(f"  log {rec.path}: {rec.records} records, {rec.bytes_written} bytes")


def _signing(args: argparse.Namespace) -> int:
    key_path = Path(args.key_file)
    if args.passphrase_env:
        key = key_from_env(args.passphrase_env)
        write_key_file(key_path, key)
    elif key_path.exists():
        key = read_key_file(key_path)
    else:
        key = os.urandom(32)
        write_key_file(key_path, key)
    plain = argparse.Namespace(**{**vars(args), "key_file": None, "passphrase_env": None})
    with connect(plain) as conn:
        FlightComputer(conn).setup_signing(key)
    print(f"signing enabled on the flight computer; key in {key_path} (mode 600)")
    return 0


def _common(p: argparse.ArgumentParser, *, signing: bool = True) -> None:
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


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("upload", help="upload a .b2r reference by MAVLink FTP and activate it")
    p.add_argument("file", metavar="FILE.b2r")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    _common(p)
    p.set_defaults(func=_upload)

    p = sub.add_parser("params", help="list, get or set flight computer parameters")
    p.add_argument("action", choices=["list", "get", "set"])
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?")
    _common(p)
    p.set_defaults(func=_params, parser=p)

    for name, text in (("arm", "arm (waits for the hand launch)"), ("disarm", "disarm")):
        p = sub.add_parser(name, help=text)
        _common(p)
        p.set_defaults(func=_arm)

    p = sub.add_parser("fly", help="arm, record the flight until DONE or ABORT, summarise")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--log", metavar="FILE.tlog", help="record here (must not exist)")
    g.add_argument("--log-dir", default=str(DEFAULT_LOG_DIR), help="else a new file in here")
    p.add_argument("--wait", type=float, default=600.0, help="seconds to wait for the launch")
    p.add_argument("--max-flight", type=float, default=120.0, help="seconds of flight at most")
    _common(p)
    p.set_defaults(func=_fly)

    p = sub.add_parser("signing", help="MAVLink 2 signing")
    p.add_argument("action", choices=["setup"])
    p.add_argument("--key-file", required=True, help="key file (created with mode 600)")
    p.add_argument("--passphrase-env", metavar="VAR", help="derive the key from env VAR")
    _common(p, signing=False)
    p.set_defaults(func=_signing)
