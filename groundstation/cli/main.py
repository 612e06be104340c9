"""The ``b2gs`` command: the parser and the top-level error handler.

Each command group is a module of this package with ``register(subparsers) -> None`` that
adds its parsers and sets ``func`` (a callable taking the parsed ``argparse.Namespace``
and returning an exit code). Errors of the
:class:`groundstation.errors.B2Error` tree (and the wire contracts' ``ProtocolError``)
become one line on stderr and exit code 1; usage errors exit 2 (argparse).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from groundstation.cli import (
    dialect,
    flight,
    hil,
    params,
    plan,
    signing,
    sweep,
    telemetry,
    tui,
    upload,
)
from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError

#: Command groups, in the order ``b2gs --help`` lists them.
COMMAND_GROUPS = (dialect, plan, upload, params, flight, signing, telemetry, hil, sweep, tui)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="b2gs",
        description="B2 (Bat Bot) hardware-in-the-loop ground station.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except (B2Error, ProtocolError, DialectError, OSError) as exc:
        print(f"b2gs {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"b2gs {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
