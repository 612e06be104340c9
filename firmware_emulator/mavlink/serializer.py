"""MAVLink 2 frame writer of the flight computer: ``pack(name, **fields) -> bytes``.

Byte-identical to pymavlink's and the C library's output for the same sysid, compid and
sequence number: fields in wire order (sorted by type size, extensions last), trailing zero
bytes of the payload truncated (keeping at least one byte), CRC-16/MCRF4XX with CRC_EXTRA,
and when ``signing`` is set, incompat flag 0x01 and the 13-byte signature block (the
config's timestamp is used, then advanced by one).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from operator import itemgetter
from typing import Any, NoReturn

from firmware_emulator.mavlink.crc import REV8, crc16_reflected_input
from firmware_emulator.mavlink.dialect import BYTES, CHARS, Dialect, FieldSpec, MessageSpec
from firmware_emulator.mavlink.errors import FieldValueError, UnknownFieldError
from firmware_emulator.mavlink.signing import SigningConfig

_HEADER = struct.Struct("<BBBBBBBHB")
_U16 = struct.Struct("<H")


def _check_value(spec: MessageSpec, f: FieldSpec, value: Any) -> None:
    """Raise FieldValueError saying why ``value`` cannot go in ``f`` (slow path only)."""
    where = f"{spec.name}.{f.name} ({f.type}{f'[{f.array_length}]' if f.array_length else ''})"
    if f.kind in (CHARS, BYTES) and isinstance(value, bytes | bytearray | str):
        raw = value.encode() if isinstance(value, str) else value
        if len(raw) > f.max_bytes:
            raise FieldValueError(f"{where}: {len(raw)} bytes given, at most {f.max_bytes}")
        return
    items = list(value) if f.array_length and f.kind != CHARS else [value]
    if f.array_length and len(items) > f.array_length:
        raise FieldValueError(f"{where}: {len(items)} items given, at most {f.array_length}")
    for v in items:
        if f.minimum is None:
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise FieldValueError(f"{where}: {v!r} is not a number")
            if f.type == "float" and math.isfinite(v) and abs(v) > 3.4028234663852886e38:
                raise FieldValueError(f"{where}: {v!r} does not fit a float32")
        else:
            assert f.maximum is not None
            if not isinstance(v, int):
                raise FieldValueError(f"{where}: {v!r} is not an integer")
            if not f.minimum <= v <= f.maximum:
                raise FieldValueError(f"{where}: {v} outside {f.minimum}..{f.maximum}")


class _Plan:
    """What packing one message needs, computed once: defaults in wire order, and for a
    scalar-only message a gather of the values in wire order."""

    __slots__ = ("count", "defaults", "spec", "values")

    def __init__(self, spec: MessageSpec) -> None:
        self.spec = spec
        self.defaults = {f.name: f.default for f in spec.fields}
        self.count = len(self.defaults)
        self.values: Callable[[dict[str, Any]], tuple[Any, ...]] | None = None
        if spec.simple:
            names = spec.names
            if len(names) == 1:
                only = names[0]
                self.values = lambda d: (d[only],)
            else:
                self.values = itemgetter(*names)


class Serializer:
    """Packs messages from one (sysid, compid); ``seq`` counts frames mod 256."""

    def __init__(
        self,
        dialect: Dialect,
        sysid: int = 1,
        compid: int = 1,
        signing: SigningConfig | None = None,
    ) -> None:
        if not (0 <= sysid <= 255 and 0 <= compid <= 255):
            raise FieldValueError(f"sysid and compid must be 0..255, got {sysid}, {compid}")
        self.dialect = dialect
        self.sysid = sysid
        self.compid = compid
        self.signing = signing
        self.seq = 0
        self.frames_packed = 0
        self._plans: dict[str, _Plan] = {}

    def _plan(self, name: str) -> _Plan:
        plan = self._plans.get(name)
        if plan is None:
            plan = self._plans[name] = _Plan(self.dialect.spec(name))
        return plan

    def payload(self, name: str, fields: dict[str, Any]) -> tuple[MessageSpec, bytes]:
        """The untruncated payload of ``name`` (fields not given are 0)."""
        plan = self._plans.get(name) or self._plan(name)
        spec = plan.spec
        merged = plan.defaults.copy()
        merged.update(fields)
        if len(merged) != plan.count:
            unknown = fields.keys() - spec.field_names
            raise UnknownFieldError(
                f"{spec.name} has no field {', '.join(sorted(unknown))}; "
                f"its fields are {', '.join(spec.names)}"
            )
        if plan.values is not None:  # scalars only: one C-level gather, one pack
            try:
                return spec, spec.struct.pack(*plan.values(merged))
            except (struct.error, OverflowError, TypeError, ValueError) as exc:
                self._explain(spec, fields, exc)
        values: list[Any] = []
        try:
            for f in spec.fields:
                v = merged[f.name]
                if f.kind == 0:
                    values.append(v)
                elif f.kind in (CHARS, BYTES):
                    if isinstance(v, str):
                        v = v.encode()
                    elif not isinstance(v, bytes):
                        v = bytes(v)
                    if len(v) > f.max_bytes:  # struct's "Ns" would truncate silently
                        _check_value(spec, f, v)
                    values.append(v)
                else:
                    items = tuple(v)
                    if len(items) < f.array_length:
                        items += (f.default_item,) * (f.array_length - len(items))
                    values.extend(items)
            return spec, spec.struct.pack(*values)
        except (struct.error, OverflowError, TypeError, ValueError) as exc:
            self._explain(spec, fields, exc)

    @staticmethod
    def _explain(spec: MessageSpec, fields: dict[str, Any], exc: Exception) -> NoReturn:
        """Raise FieldValueError naming the field that could not be packed."""
        for f in spec.fields:
            if f.name in fields:
                _check_value(spec, f, fields[f.name])
        raise FieldValueError(f"{spec.name}: cannot pack fields {fields!r}: {exc}") from exc

    def pack(self, name: str, **fields: Any) -> bytes:
        """One complete frame of message ``name``; advances ``seq`` (and signing timestamp)."""
        spec, payload = self.payload(name, fields)
        return self.frame(spec, payload)

    def frame(self, spec: MessageSpec, payload: bytes) -> bytes:
        """Frame an untruncated payload (truncation, header, CRC, signature)."""
        body = payload.rstrip(b"\x00") or payload[:1]
        sg = self.signing
        msgid = spec.id
        head = _HEADER.pack(
            0xFD,
            len(body),
            1 if sg is not None else 0,
            0,
            self.seq,
            self.sysid,
            self.compid,
            msgid & 0xFFFF,
            msgid >> 16,
        )
        self.seq = (self.seq + 1) & 0xFF
        self.frames_packed += 1
        frame = head + body
        rev = frame[1:].translate(REV8) + spec.crc_extra_rev
        frame += _U16.pack(crc16_reflected_input(rev))
        if sg is not None:
            frame += sg.sign_block(frame)
        return frame
