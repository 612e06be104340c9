"""The ``b2gs`` command.

Each sub-command lives beside the code it drives, in a module with
``register(subparsers) -> None`` that adds its parser and sets ``func`` (a callable
taking the parsed ``argparse.Namespace`` and returning an exit code). Errors of the
:class:`groundstation.errors.B2Error` tree (and the wire contracts' ``ProtocolError``)
become one line on stderr and exit code 1; usage errors exit 2 (argparse).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError

#: Modules contributing sub-commands, in the order ``b2gs --help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "groundstation.commands_dialect",
    "groundstation.commands_plan",
    "groundstation.commands_link",
    "groundstation.commands_telemetry",
    "groundstation.commands_hil",
    "groundstation.commands_tui",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="b2gs",
        description="B2 (Bat Bot) hardware-in-the-loop ground station.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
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
