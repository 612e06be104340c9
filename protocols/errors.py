"""Exceptions of the wire contracts. Each subclasses a builtin so callers can catch broadly."""

from __future__ import annotations


class ProtocolError(ValueError):
    """Base class: bytes or values that do not follow a wire contract."""


class DialectError(RuntimeError):
    """The MAVLink dialect could not be parsed or its bindings generated."""


class ReferenceFormatError(ProtocolError):
    """A ``.b2r`` reference table is malformed (bad magic, version, truncation, CRC)."""


class ReferenceValueError(ProtocolError):
    """A value cannot be encoded in a ``.b2r`` channel (NaN, inf, outside the Q range)."""
