"""Dataclass messages to and from pymavlink objects: the conversion at the link boundary.

:func:`from_mavlink` turns a decoded pymavlink message into its dataclass
(:mod:`groundstation.link.messages`, :mod:`groundstation.link.b2_messages`; anything else
becomes :class:`~groundstation.link.messages.OtherMessage`); :func:`to_mavlink` is the way
back, used only by :mod:`groundstation.link.codec`. ``char[]`` fields become ``str``,
``uint8_t[]`` payloads (FTP, signing key) ``bytes``, other arrays tuples, and back.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from groundstation.link.b2_messages import B2Control, B2FcStatus, B2Lateral
from groundstation.link.messages import (
    Attitude,
    CommandAck,
    CommandLong,
    FileTransferProtocol,
    Heartbeat,
    HilActuatorControls,
    HilSensor,
    HilStateQuaternion,
    Message,
    OtherMessage,
    ParamError,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    ScaledPressure,
    ServoOutputRaw,
    SetupSigning,
    StatusText,
)

MESSAGE_TYPES: tuple[type[Message], ...] = (
    Heartbeat,
    StatusText,
    ParamValue,
    ParamError,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    CommandLong,
    CommandAck,
    FileTransferProtocol,
    SetupSigning,
    Attitude,
    ScaledPressure,
    ServoOutputRaw,
    HilSensor,
    HilStateQuaternion,
    HilActuatorControls,
    B2FcStatus,
    B2Control,
    B2Lateral,
)
BY_NAME: dict[str, type[Message]] = {t.NAME: t for t in MESSAGE_TYPES}
_BYTES_FIELDS = {"payload", "secret_key"}
_SERVO_FIELDS = tuple(f"servo{i}_raw" for i in range(1, 17))


def _wire_value(name: str, value: Any) -> Any:
    if isinstance(value, bytes | bytearray):
        if name in _BYTES_FIELDS:
            return bytes(value)
        return bytes(value).decode("utf-8", errors="replace")
    if isinstance(value, list):
        return bytes(value) if name in _BYTES_FIELDS else tuple(value)
    return value


def from_mavlink(msg: Any) -> Message:
    """A decoded pymavlink message as its dataclass (unknown types: :class:`OtherMessage`)."""
    name = msg.get_type()
    values = {f: _wire_value(f, getattr(msg, f)) for f in msg.get_fieldnames()}
    cls = BY_NAME.get(name)
    if cls is None:
        return OtherMessage(name=name, msgid=msg.get_msgId(), values=tuple(values.items()))
    if cls is ServoOutputRaw:
        servo = tuple(values.pop(f) for f in _SERVO_FIELDS)
        return ServoOutputRaw(time_usec=values["time_usec"], port=values["port"], servo=servo)
    return cls(**values)


def mavlink_fields(message: Message) -> dict[str, Any]:
    """The pymavlink constructor arguments of a dataclass message."""
    if isinstance(message, ServoOutputRaw):
        servo = tuple(message.servo) + (0,) * (16 - len(message.servo))
        out: dict[str, Any] = {"time_usec": message.time_usec, "port": message.port}
        out.update(zip(_SERVO_FIELDS, servo, strict=True))
        return out
    if isinstance(message, OtherMessage):
        return dict(message.values)
    out = {}
    for f in fields(message):
        value = getattr(message, f.name)
        if f.name in _BYTES_FIELDS:
            value = list(value)
        elif isinstance(value, str):
            value = value.encode("utf-8")
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def to_mavlink(module: Any, message: Message) -> Any:
    """Build the pymavlink message object of a dataclass with the dialect ``module``."""
    name = message.name if isinstance(message, OtherMessage) else message.NAME
    cls = getattr(module, f"MAVLink_{name.lower()}_message")
    kwargs = mavlink_fields(message)
    if isinstance(message, FileTransferProtocol):
        kwargs["payload"] = list(message.payload.ljust(251, b"\0"))
    elif isinstance(message, SetupSigning):
        kwargs["secret_key"] = list(message.secret_key.ljust(32, b"\0"))
    elif isinstance(message, HilActuatorControls):
        kwargs["controls"] = list(message.controls) + [0.0] * (16 - len(message.controls))
    return cls(**kwargs)
