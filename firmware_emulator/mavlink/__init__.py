"""The flight computer's own MAVLink 2 codec (pymavlink is only its peer in tests).

``Dialect`` holds the message layouts (from ``protocols/b2.xml`` via mavparse), ``Parser``
turns a byte stream into :class:`Frame` objects and counts what it refuses,
``Serializer`` packs frames, ``SigningConfig`` is one link's signing state. See
``docs/codec.md``.
"""

from firmware_emulator.mavlink.dialect import Dialect, FieldSpec, MessageSpec
from firmware_emulator.mavlink.errors import (
    FieldValueError,
    SigningConfigError,
    UnknownFieldError,
    UnknownMessageError,
)
from firmware_emulator.mavlink.parser import MAX_FRAME_LEN, Frame, Parser, ParserCounters
from firmware_emulator.mavlink.serializer import Serializer
from firmware_emulator.mavlink.signing import (
    SPEC_ALLOWED_UNSIGNED,
    SigningConfig,
    timestamp_from_unix_us,
)

__all__ = [
    "MAX_FRAME_LEN",
    "SPEC_ALLOWED_UNSIGNED",
    "Dialect",
    "FieldSpec",
    "FieldValueError",
    "Frame",
    "MessageSpec",
    "Parser",
    "ParserCounters",
    "Serializer",
    "SigningConfig",
    "SigningConfigError",
    "UnknownFieldError",
    "UnknownMessageError",
    "timestamp_from_unix_us",
]
