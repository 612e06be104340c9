"""The ``b2gs`` command: the parser and the one top-level error handler.

Each command group is a module of this package with ``register(subparsers) -> None`` that
adds its parsers and sets ``func`` (a callable taking the parsed ``argparse.Namespace``
and returning an exit code).

Bad input ends every command with one line on stderr naming the cause and a non-zero exit:

* the project's own errors (the :class:`groundstation.errors.B2Error` tree, raised where
  the input is understood: ``InputError``/``OutputError`` name the file; the wire
  contracts' ``ProtocolError`` and ``DialectError``) become ``b2gs CMD: error: ...``, exit 1;
* usage errors become ``b2gs CMD: error: ... (see 'b2gs CMD --help')``, exit 2;
* Ctrl-C is ``interrupted``, exit 130.

Nothing else is caught: any other exception is a bug and shows its traceback.

The packages' log records of level INFO and up go to stderr while a command runs, one line
each: among them the first-run steps that take seconds (generating the dialect's bindings,
deriving and compiling the planner's functions, compiling the plant), each said when it
starts.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator, Sequence
from typing import NoReturn

from groundstation.cli import (
    dialect,
    fit,
    flight,
    hil,
    logs,
    params,
    plan,
    ref,
    signing,
    sweep,
    telemetry,
    tui,
    upload,
)
from groundstation.errors import B2Error
from protocols.errors import DialectError, ProtocolError

#: Command groups, in the order ``b2gs --help`` lists them.
COMMAND_GROUPS = (
    dialect, plan, upload, ref, params, flight, signing, telemetry, logs, fit, hil, sweep, tui,
)  # fmt: skip

#: What the top-level handler turns into one line: the project's errors, nothing broader.
EXPECTED_ERRORS = (B2Error, ProtocolError, DialectError)


class Parser(argparse.ArgumentParser):
    """argparse with usage errors on one line (sub-parsers inherit the class)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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


def one_line(exc: BaseException) -> str:
    """The error's message on one line: its lines joined by ``; ``, or by a space after a
    line that ends in a colon (a heading and its first item: ``violated: final yaw ...``)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    out = lines[0]
    for line in lines[1:]:
        out += (" " if out.endswith(":") else "; ") + line
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with log_to_stderr():
            code = args.func(args)
    except EXPECTED_ERRORS as exc:
        print(f"b2gs {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"b2gs {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
