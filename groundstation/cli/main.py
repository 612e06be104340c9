"""The ``b2gs`` command: the parser and the top-level error handler.

Each command group is a module of this package with ``register(subparsers) -> None`` that
adds its parsers and sets ``func`` (a callable taking the parsed ``argparse.Namespace``
and returning an exit code). Errors of the
:class:`groundstation.errors.B2Error` tree (and the wire contracts' ``ProtocolError``)
become one line on stderr and exit code 1; usage errors exit 2 (argparse).

The packages' log records of level INFO and up go to stderr, one line each: among them the
first-run steps that take seconds (generating the dialect's bindings, deriving and compiling
the planner's functions, compiling the plant, building the ARM core), each said when it
starts.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator, Sequence

from groundstation.cli import dialect, flight, hil, params, plan, signing, telemetry, tui, upload
from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError

#: Command groups, in the order ``b2gs --help`` lists them.
COMMAND_GROUPS = (dialect, plan, upload, params, flight, signing, telemetry, hil, tui)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="b2gs",
        description="B2 (Bat Bot) hardware-in-the-loop ground station.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


class StderrHandler(logging.Handler):
    """One line per record on the current ``sys.stderr``, looked up at each record (so a
    Textual app that captures stderr while it runs also captures these, and a test's
    captured stderr gets them)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:  # logging's own policy: report on stderr, do not raise
            self.handleError(record)


@contextlib.contextmanager
def log_to_stderr(
    packages: Sequence[str] = ("groundstation", "protocols", "firmware_emulator"),
) -> Iterator[None]:
    """While a command runs, the packages' INFO and higher records go to stderr."""
    handler = StderrHandler()
    loggers = [logging.getLogger(name) for name in packages]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.addHandler(handler)
        lg.setLevel(logging.INFO)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.removeHandler(handler)
            lg.setLevel(level)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with log_to_stderr():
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
