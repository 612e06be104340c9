"""Shared helpers of the codec tests: pymavlink as the peer, hypothesis field strategies."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from firmware_emulator.mavlink import Dialect, MessageSpec
from firmware_emulator.mavlink.dialect import FieldSpec
from protocols import dialect as b2

DIALECT = Dialect.load()
MAV = b2.load()

#: The messages the project uses (DESIGN.md, docs/architecture.md).
PROJECT_MESSAGES = (
    "B2_FC_STATUS",
    "B2_CONTROL",
    "HEARTBEAT",
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "PARAM_SET",
    "PARAM_VALUE",
    "COMMAND_LONG",
    "COMMAND_ACK",
    "FILE_TRANSFER_PROTOCOL",
    "STATUSTEXT",
    "ATTITUDE",
    "SCALED_PRESSURE",
    "SERVO_OUTPUT_RAW",
    "HIL_SENSOR",
    "HIL_STATE_QUATERNION",
    "HIL_ACTUATOR_CONTROLS",
    "SETUP_SIGNING",
    "SYSTEM_TIME",
)


def _scalar(f: FieldSpec) -> st.SearchStrategy[Any]:
    if f.type == "float":
        return st.floats(width=32, allow_nan=False)
    if f.type == "double":
        return st.floats(allow_nan=False)
    assert f.minimum is not None and f.maximum is not None
    return st.integers(f.minimum, f.maximum)


def field_strategy(f: FieldSpec) -> st.SearchStrategy[Any]:
    """Values pymavlink's constructors take: full-length lists for arrays, bytes for char."""
    if f.type == "char":
        return st.binary(max_size=f.max_bytes)
    if f.array_length:
        return st.lists(_scalar(f), min_size=f.array_length, max_size=f.array_length)
    return _scalar(f)


def fields_strategy(spec: MessageSpec) -> st.SearchStrategy[dict[str, Any]]:
    return st.fixed_dictionaries({f.name: field_strategy(f) for f in spec.fields})


def expected(spec: MessageSpec, fields: dict[str, Any]) -> dict[str, Any]:
    """What a receiver should decode: our conventions (tuples, NUL-stripped bytes)."""
    out: dict[str, Any] = {}
    for f in spec.fields:
        v = fields.get(f.name, f.default)
        if f.type == "char":
            out[f.name] = bytes(v).rstrip(b"\x00")
        elif f.array_length:
            out[f.name] = tuple(v) + (f.default_item,) * (f.array_length - len(v))
        else:
            out[f.name] = v
    return out


def pymav_message(name: str, fields: dict[str, Any]) -> Any:
    """A pymavlink message; fields not given take our defaults (0, 0.0, b"", zeros)."""
    cls = getattr(MAV, f"MAVLink_{name.lower()}_message")
    full = {}
    for f in DIALECT.by_name[name].fields:
        if f.name in fields:
            full[f.name] = fields[f.name]
        elif f.type == "char":
            full[f.name] = b""
        elif f.array_length:
            full[f.name] = [f.default_item] * f.array_length
        else:
            full[f.name] = f.default
    return cls(**full)


def pymav_fields(spec: MessageSpec, msg: Any) -> dict[str, Any]:
    """A pymavlink message's fields in our conventions."""
    out: dict[str, Any] = {}
    for f in spec.fields:
        if f.type == "char":
            out[f.name] = bytes(getattr(msg, f"_{f.name}_raw")).rstrip(b"\x00")
        elif f.array_length:
            out[f.name] = tuple(getattr(msg, f.name))
        else:
            out[f.name] = getattr(msg, f.name)
    return out


def pymav_pack(mav: Any, name: str, fields: dict[str, Any]) -> bytes:
    """Pack one message with a pymavlink ``MAVLink`` and advance its seq (as ``send`` does)."""
    data = bytes(pymav_message(name, fields).pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def pymav_parse(mav: Any, data: bytes) -> list[Any]:
    return mav.parse_buffer(data) or []
