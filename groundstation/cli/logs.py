"""``b2gs logs list | download``: the flight computer's on-board flight logs (``/log``).

The flight computer records every flight at the control rate into its flash
(``protocols.flightlog``, ``.b2l``); these commands fetch them by MAVLink FTP (BurstReadFile,
checked by CalcFileCRC32). A downloaded log is what ``b2gs export`` and ``b2gs fit-model``
read.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.errors import InputError, OutputError
from groundstation.fileio import check_output, shown, write_atomic
from groundstation.link.client import FlightComputer, FlightLogInfo
from groundstation.telemetry.flightlog import decode_flight_log
from groundstation.telemetry.flightlog import describe_flight_log as describe
from protocols import flightlog


def _flight_number(text: str) -> int:
    try:
        n = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a flight number: {text!r}") from None
    if not 0 <= n < 1_000_000:
        raise argparse.ArgumentTypeError(f"flight numbers are 0..999999, not {n}")
    return n


def _list(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        logs = FlightComputer(conn).list_flight_logs()
    for info in logs:
        print(f"{info.flight:7d}  {info.size:8d}  {info.path}")
    total = sum(i.size for i in logs)
    print(f"{len(logs)} flight log{'' if len(logs) == 1 else 's'}, {total} bytes")
    return 0


def _chosen(logs: list[FlightLogInfo], args: argparse.Namespace) -> list[FlightLogInfo]:
    by_number = {i.flight: i for i in logs}
    if args.all:
        return logs
    if args.flights:
        missing = [n for n in args.flights if n not in by_number]
        if missing:
            have = ", ".join(str(i.flight) for i in logs) or "none"
            raise InputError(f"no flight {missing[0]} on the flight computer (it has: {have})")
        return [by_number[n] for n in args.flights]
    if not logs:
        raise InputError("the flight computer has no flight log yet (fly first)")
    return [logs[-1]]


def _out_dir(path: Path) -> Path:
    """Where downloads go: an existing directory, or a new one in an existing directory."""
    if path.exists() and not path.is_dir():
        raise OutputError(f"--out {shown(path)} is a file; name a directory")
    if not path.exists() and not path.absolute().parent.is_dir():
        raise OutputError(f"--out {shown(path)}: {shown(path.absolute().parent)} does not exist")
    return path


def _download(args: argparse.Namespace) -> int:
    out_dir = _out_dir(Path(args.out))
    for n in args.flights:  # refused before the link is opened
        check_output(out_dir / flightlog.log_name(n), force=args.force)
    with connect(args) as conn:
        fc = FlightComputer(conn)
        chosen = _chosen(fc.list_flight_logs(), args)
        out_dir.mkdir(exist_ok=True)
        targets = [check_output(out_dir / flightlog.log_name(i.flight), force=args.force)
                   for i in chosen]  # fmt: skip
        for info, target in zip(chosen, targets, strict=True):
            res = fc.download_flight_log(info.flight)
            log = decode_flight_log(res.data, f"flight log {info.path}")
            write_atomic(target, res.data)
            print(f"{shown(target)}: {describe(log)}")
            if not args.quiet:
                print(
                    f"  {len(res.data)} bytes in {res.elapsed_s:.2f} s "
                    f"(CRC32 0x{res.crc32:08x}, {res.retransmissions} re-sent)",
                    file=sys.stderr,
                )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("logs", help="list or download the flight computer's flight logs")
    cmds = p.add_subparsers(dest="logs_command", metavar="ACTION", required=True)
    ls = cmds.add_parser("list", help="the flight logs in the flight computer's /log")
    add_port_arguments(ls)
    ls.set_defaults(func=_list)
    dl = cmds.add_parser(
        "download",
        help="download flight logs (default: the newest) as NNNNNN.b2l",
        description="Fetch flight logs by MAVLink FTP (BurstReadFile, CRC-checked) into "
        "--out; each is decoded before it is written. Read them with b2gs export or fit "
        "them with b2gs fit-model.",
    )
    dl.add_argument("flights", nargs="*", type=_flight_number, metavar="FLIGHT")
    dl.add_argument("--all", action="store_true", help="every flight log on board")
    dl.add_argument("--out", default=".", help="directory (made when missing; default: here)")
    dl.add_argument("--force", action="store_true", help="replace logs already there")
    dl.add_argument("--quiet", action="store_true", help="no transfer figures on stderr")
    add_port_arguments(dl)
    dl.set_defaults(func=_download)
