"""The ``b2gs`` command: one module per command group (``plan``, ``link``, ``telemetry``,
``hil``, ``tui``, ``dialect``), each with ``register(subparsers)``; :mod:`.main` builds the
parser and turns the project's errors into one line."""

from groundstation.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
