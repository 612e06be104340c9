"""``b2gs params list | get | set``: the flight computer's parameters."""

from __future__ import annotations

import argparse
import math

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.errors import B2Error
from groundstation.link.client import FlightComputer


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


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("params", help="list, get or set flight computer parameters")
    p.add_argument("action", choices=["list", "get", "set"])
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?")
    add_port_arguments(p)
    p.set_defaults(func=_params, parser=p)
