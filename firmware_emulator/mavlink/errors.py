"""Exceptions of the flight computer's MAVLink codec.

Each subclasses the builtin a caller would expect (``KeyError`` for an unknown name,
``TypeError`` for a bad keyword, ``ValueError`` for a value the wire cannot carry). The
parser never raises on received bytes: it counts instead (see ``ParserCounters``).
"""

from __future__ import annotations

from protocols.errors import DialectError, ProtocolError


class UnknownMessageError(KeyError):
    """A message name or id that the dialect does not define."""

    def __str__(self) -> str:  # KeyError would print the repr of its argument
        return str(self.args[0]) if self.args else ""


class UnknownFieldError(TypeError):
    """A keyword given to ``Serializer.pack`` that the message does not have."""


class FieldValueError(ProtocolError):
    """A field value the wire type cannot carry (out of range, wrong type, too long)."""


class SigningConfigError(ProtocolError):
    """A signing configuration the MAVLink 2 signing spec does not allow."""


class DialectLayoutError(DialectError):
    """The parsed dialect has a message layout the codec cannot represent."""
