"""``b2gs params list | get | set``: the flight computer's parameters, in engineering units.

Values are what the flight computer sends and takes (REAL32: radians, m/s^2, seconds,
microseconds, counts); ``set`` prints the value it stored (a Q16.16 parameter keeps the
nearest 2^-16). ``list`` shows each parameter's unit, range and description from the
parameter metadata: read from the flight computer by MAVLink FTP (its component-metadata
files), or from ``--metadata FILE``; ``--no-metadata`` lists the values only.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from groundstation.cli.connect import add_port_arguments, connect
from groundstation.errors import B2Error
from groundstation.link import param_metadata
from groundstation.link.client import FlightComputer
from groundstation.link.param_metadata import ParamMeta, load_path
from groundstation.link.params import Param, check_name


def _parse_value(parser: argparse.ArgumentParser, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        parser.error(f"parameter value {text!r} is not a number")
    return v


def _line(p: Param, meta: ParamMeta | None) -> str:
    if meta is None:
        return f"{p.name} = {p.value:g}"
    value = meta.format(p.value) if meta.decimal_places is not None else f"{p.value:g}"
    unit = f" {meta.units}" if meta.units else ""
    return f"{p.name} = {value}{unit}"


def _list_line(p: Param, meta: ParamMeta | None) -> str:
    head = _line(p, meta)
    if meta is None:
        return head
    rng = meta.range_text()
    return f"{head:<34} {rng:<24} {meta.short_desc}".rstrip()


def _check_args(args: argparse.Namespace) -> float | None:
    parser: argparse.ArgumentParser = args.parser
    if args.action in ("get", "set") and not args.name:
        parser.error(f"params {args.action} needs NAME")
    if args.action == "list" and args.name:
        parser.error("params list takes no NAME")
    if args.action == "set" and args.value is None:
        parser.error(f"params set needs a VALUE after {args.name}")
    if args.action != "set" and args.value is not None:
        parser.error(f"params {args.action} takes no VALUE")
    if args.name:
        try:
            check_name(args.name)
        except B2Error as exc:
            parser.error(str(exc))
    return _parse_value(parser, args.value) if args.action == "set" else None


def _params(args: argparse.Namespace) -> int:
    value = _check_args(args)
    metadata = load_path(args.metadata) if args.metadata is not None else {}
    with connect(args) as conn:
        fc = FlightComputer(conn)
        if args.action == "list":
            if args.metadata is None and not args.no_metadata:
                metadata = param_metadata.fetch(lambda path: fc.download(path).data)
            for p in fc.read_params().values():
                print(_list_line(p, metadata.get(p.name)))
        elif args.action == "get":
            p = fc.read_param(args.name)
            print(_line(p, metadata.get(p.name)))
        else:
            assert value is not None
            p = fc.set_param(args.name, value)
            print(_line(p, metadata.get(p.name)))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "params",
        help="list, get or set flight computer parameters (engineering units)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("action", choices=["list", "get", "set"])
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?", help="for set: the new value, in the parameter's unit")
    meta = p.add_mutually_exclusive_group()
    meta.add_argument(
        "--metadata",
        type=Path,
        metavar="FILE",
        help="parameter metadata file (component metadata JSON, .xz or plain) instead of the "
        "flight computer's",
    )
    meta.add_argument(
        "--no-metadata", action="store_true", help="list: values only, no metadata download"
    )
    add_port_arguments(p)
    p.set_defaults(func=_params, parser=p)
