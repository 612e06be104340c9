"""Message layouts of the B2 dialect, taken from ``protocols/b2.xml`` through mavparse.

Nothing here is hand-typed: names, ids, CRC_EXTRA, wire order (fields sorted by type size,
extensions last) and array lengths all come from pymavlink's XML parser
(``protocols.dialect.parsed()``). What this module adds is what the codec needs per message,
computed once: a :class:`struct.Struct` of the whole (untruncated) payload, a decode plan
from the unpacked tuple to field values, an encode plan with defaults, and CRC_EXTRA already
bit-reversed for :func:`crc.crc16_reflected_input`.

Field value conventions (both directions):

* integers and floats as Python ``int`` / ``float``;
* ``char[N]`` as ``bytes`` with trailing NULs stripped (``pack`` also takes ``str``, UTF-8);
* ``uint8_t[N]`` and other arrays as tuples (``pack`` takes any sequence, or ``bytes`` for
  ``uint8_t[N]``; shorter sequences are zero-padded).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from firmware_emulator.mavlink.crc import REV8
from firmware_emulator.mavlink.errors import DialectLayoutError, UnknownMessageError
from protocols import dialect as b2_dialect

_FORMATS = {
    "uint8_t": "B",
    "int8_t": "b",
    "uint16_t": "H",
    "int16_t": "h",
    "uint32_t": "I",
    "int32_t": "i",
    "uint64_t": "Q",
    "int64_t": "q",
    "float": "f",
    "double": "d",
    "char": "s",
}

#: Decode/encode kinds of a field.
SCALAR, CHARS, BYTES, ARRAY = 0, 1, 2, 3


@dataclass(frozen=True, slots=True)
class FieldSpec:
    name: str
    type: str  # base C type, e.g. "float", "char", "uint8_t"
    array_length: int  # 0 for a scalar
    wire_offset: int
    wire_length: int  # bytes on the wire, whole array
    extension: bool
    kind: int  # SCALAR, CHARS, BYTES or ARRAY
    fmt: str  # struct format of this field
    default: Any  # value ``pack`` uses when the field is not given
    default_item: Any  # padding of a short array (0 or 0.0)
    max_bytes: int  # longest bytes value of a char / uint8_t array field
    minimum: int | None  # integer range (None for floats and chars)
    maximum: int | None


@dataclass(frozen=True, slots=True)
class MessageSpec:
    name: str
    id: int
    crc_extra: int
    fields: tuple[FieldSpec, ...]  # wire order
    field_names: frozenset[str]
    wire_length: int  # payload length with extensions, before truncation
    wire_min_length: int  # payload length without extensions
    struct: struct.Struct
    crc_extra_rev: bytes  # CRC_EXTRA as one bit-reversed byte
    zeros: bytes  # ``wire_length`` zero bytes, for zero-extension
    simple: bool  # no arrays: one unpacked value per field, in wire order
    names: tuple[str, ...]  # wire order
    decode_plan: tuple[tuple[str, int, int, int], ...]  # (name, kind, index, length)

    def decode(self, values: tuple[Any, ...]) -> dict[str, Any]:
        """Unpacked struct values (wire order) -> field name -> value."""
        if self.simple:
            return dict(zip(self.names, values, strict=True))
        out: dict[str, Any] = {}
        for name, kind, k, n in self.decode_plan:
            if kind == SCALAR:
                out[name] = values[k]
            elif kind == CHARS:
                out[name] = values[k].rstrip(b"\x00")
            elif kind == BYTES:
                out[name] = tuple(values[k])
            else:
                out[name] = values[k : k + n]
        return out


def _int_range(ctype: str) -> tuple[int | None, int | None]:
    if ctype in ("float", "double", "char"):
        return None, None
    bits = int(ctype.removeprefix("u").removeprefix("int").removesuffix("_t"))
    if ctype.startswith("u"):
        return 0, (1 << bits) - 1
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


def _field_spec(f: Any, extension: bool, message: str) -> FieldSpec:
    ctype = f.type
    if ctype not in _FORMATS:
        raise DialectLayoutError(f"{message}.{f.name}: unsupported wire type {ctype!r}")
    n = int(f.array_length or 0)
    code = _FORMATS[ctype]
    lo, hi = _int_range(ctype)
    default: Any
    if ctype == "char":
        kind, fmt, default = CHARS, f"{max(n, 1)}s", b""
    elif n and ctype == "uint8_t":
        kind, fmt, default = BYTES, f"{n}s", ()
    elif n:
        kind, fmt, default = ARRAY, f"{n}{code}", ()
    else:
        kind, fmt = SCALAR, code
        default = 0.0 if code in "fd" else 0
        if getattr(f, "const_value", None) is not None:  # HEARTBEAT.mavlink_version
            default = int(f.const_value)
    return FieldSpec(
        name=f.name,
        type=ctype,
        array_length=n,
        wire_offset=int(f.wire_offset),
        wire_length=int(f.wire_length),
        extension=extension,
        kind=kind,
        fmt=fmt,
        default=default,
        default_item=0.0 if code in "fd" else 0,
        max_bytes=max(n, 1),
        minimum=lo,
        maximum=hi,
    )


def message_spec(m: Any) -> MessageSpec:
    """Build the codec's view of one ``mavparse.MAVType`` message."""
    ordered = list(m.ordered_fields)
    ext_names = {f.name for f in m.fields[m.extensions_start :]} if m.extensions_start else set()
    fields = tuple(_field_spec(f, f.name in ext_names, m.name) for f in ordered)
    st = struct.Struct("<" + "".join(f.fmt for f in fields))
    if st.size != m.wire_length:
        raise DialectLayoutError(f"{m.name}: struct size {st.size} != wire length {m.wire_length}")
    plan = []
    k = 0
    for f in fields:
        if f.kind == ARRAY:
            plan.append((f.name, f.kind, k, f.array_length))
            k += f.array_length
        else:
            plan.append((f.name, f.kind, k, 1))
            k += 1
    simple = all(f.kind == SCALAR for f in fields)
    return MessageSpec(
        name=m.name,
        id=int(m.id),
        crc_extra=int(m.crc_extra),
        fields=fields,
        field_names=frozenset(f.name for f in fields),
        wire_length=int(m.wire_length),
        wire_min_length=int(m.wire_min_length),
        struct=st,
        crc_extra_rev=bytes((REV8[int(m.crc_extra)],)),
        zeros=bytes(int(m.wire_length)),
        simple=simple,
        names=tuple(f.name for f in fields),
        decode_plan=tuple(plan),
    )


class Dialect:
    """All messages of a dialect, by name and by id."""

    def __init__(self, specs: Iterable[MessageSpec]) -> None:
        by_name: dict[str, MessageSpec] = {}
        by_id: dict[int, MessageSpec] = {}
        for s in specs:
            other = by_id.get(s.id)
            if other is not None and other.name != s.name:
                raise DialectLayoutError(f"message id {s.id} defined twice: {other.name}, {s.name}")
            if s.name in by_name and by_name[s.name].id != s.id:
                raise DialectLayoutError(f"message {s.name} defined with two ids")
            by_name[s.name] = s
            by_id[s.id] = s
        self.by_name: Mapping[str, MessageSpec] = by_name
        self.by_id: Mapping[int, MessageSpec] = by_id

    @classmethod
    def from_mavxml(cls, xmls: Iterable[Any]) -> Dialect:
        """From ``mavparse.MAVXML`` objects (a file and everything it includes)."""
        return cls(message_spec(m) for x in xmls for m in x.message)

    @classmethod
    def load(cls) -> Dialect:
        """The B2 dialect (``protocols/b2.xml`` and its includes); built once per process."""
        return _load_b2()

    def spec(self, message: str | int) -> MessageSpec:
        """The spec of a message by name or id; :class:`UnknownMessageError` if none."""
        table: Mapping[Any, MessageSpec] = self.by_id if isinstance(message, int) else self.by_name
        try:
            return table[message]
        except KeyError:
            raise UnknownMessageError(
                f"message {message!r} is not in the dialect ({len(self.by_id)} messages)"
            ) from None

    def __len__(self) -> int:
        return len(self.by_id)

    def __repr__(self) -> str:
        return f"Dialect({len(self.by_id)} messages)"


@cache
def _load_b2() -> Dialect:
    return Dialect.from_mavxml(b2_dialect.parsed())
