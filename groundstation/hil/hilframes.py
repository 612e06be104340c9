"""The three HIL messages packed and unpacked directly, for the lockstep loop's hot path.

The lockstep driver sends HIL_SENSOR + HIL_STATE_QUATERNION and reads one
HIL_ACTUATOR_CONTROLS every tick. Going through the link codec (a pymavlink message object
per frame, its ``pack`` and ``decode``) costs ~60 us a tick; this costs a few. The layouts
are not written out here: they come from the generated pymavlink classes (``unpacker``, the
wire-order struct; ``ordered_fieldnames``; ``crc_extra``; ``id``), and the CRC is
pymavlink's own ``x25crc``. The tests check the bytes against the codec's.

:class:`FrameWriter` packs one message type from one (sysid, compid).
:meth:`ActuatorReader.split` cuts a received buffer into HIL_ACTUATOR_CONTROLS frames when it
is exactly that (unsigned, CRC good, nothing else); anything else is the codec's job, so its
framing, counters and resynchronisation rules still apply to everything unusual.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

MAGIC_V2 = 0xFD
HEADER = struct.Struct("<BBBBBBBHB")
HEADER_LEN = 10
CRC = struct.Struct("<H")

#: One HIL_ACTUATOR_CONTROLS: (time_usec, controls[16], mode, flags).
Answer = tuple[int, tuple[float, ...], int, int]


class FrameWriter:
    """MAVLink 2 frames of one generated message class (unsigned), values given in the
    class's constructor order (its ``fieldnames``), arrays as sequences."""

    def __init__(self, module: Any, cls: Any, sysid: int, compid: int) -> None:
        self.cls = cls
        self._x25 = module.x25crc
        self._struct: struct.Struct = cls.unpacker
        self._extra = bytes((cls.crc_extra,))
        self._msgid = cls.id
        self._sysid, self._compid = sysid, compid
        names = list(cls.fieldnames)  # constructor order; array_lengths is in wire order
        self._order = tuple(names.index(n) for n in cls.ordered_fieldnames)
        self._arrays = {
            names.index(n)
            for n, k in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)
            if k
        }
        self._identity = self._order == tuple(range(len(names))) and not self._arrays

    def payload(self, values: Sequence[Any]) -> bytes:
        """The untruncated payload (wire order, arrays flattened)."""
        if self._identity:
            return self._struct.pack(*values)
        flat: list[Any] = []
        for k in self._order:
            v = values[k]
            if k in self._arrays:
                flat.extend(v)
            else:
                flat.append(v)
        return self._struct.pack(*flat)

    def frame(self, seq: int, values: Sequence[Any]) -> bytes:
        """One frame with sequence number ``seq`` (trailing zero bytes cut, as MAVLink 2)."""
        payload = self.payload(values)
        body = payload.rstrip(b"\x00") or payload[:1]
        msgid = self._msgid
        head = HEADER.pack(
            MAGIC_V2, len(body), 0, 0, seq, self._sysid, self._compid, msgid & 0xFFFF, msgid >> 16
        )
        frame = head + body
        crc = self._x25(frame[1:] + self._extra).crc
        return frame + CRC.pack(crc)


class ActuatorReader:
    """Unpacks HIL_ACTUATOR_CONTROLS frames (all a flight computer sends on the HIL link)
    straight from a buffer; see :meth:`split`."""

    def __init__(self, module: Any) -> None:
        cls = module.MAVLink_hil_actuator_controls_message
        self._x25 = module.x25crc
        self._struct: struct.Struct = cls.unpacker
        self._size = cls.unpacker.size
        self._extra = bytes((cls.crc_extra,))
        self._msgid = cls.id
        # index of each field in the flat unpacked tuple (wire order, arrays expanded);
        # the generated classes list array_lengths in wire order
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        flat: dict[str, int] = {}
        k = 0
        for name in cls.ordered_fieldnames:
            flat[name] = k
            k += lengths[name] or 1
        self._time, self._mode, self._flags = flat["time_usec"], flat["mode"], flat["flags"]
        self._controls = slice(flat["controls"], flat["controls"] + lengths["controls"])

    def split(self, data: bytes) -> tuple[list[Answer], int] | None:
        """``(answers, used)``: each HIL_ACTUATOR_CONTROLS as ``(time_usec, controls, mode,
        flags)`` when ``data`` is a run of valid unsigned such frames, of which the last may
        be incomplete (``used`` then stops before it); None for anything else (the codec's
        job: other messages, signed or corrupted frames)."""
        out: list[Answer] = []
        i, n = 0, len(data)
        while i < n:
            if data[i] != MAGIC_V2 or (n - i > 2 and data[i + 2] != 0):
                return None
            if n - i < HEADER_LEN:
                break
            plen = data[i + 1]
            if plen > self._size or data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16) != (
                self._msgid
            ):
                return None
            end = i + HEADER_LEN + plen
            if end + 2 > n:
                break
            if self._x25(data[i + 1 : end] + self._extra).crc != CRC.unpack_from(data, end)[0]:
                return None
            payload = data[i + HEADER_LEN : end]
            if plen < self._size:
                payload += bytes(self._size - plen)
            v = self._struct.unpack(payload)
            out.append((v[self._time], v[self._controls], v[self._mode], v[self._flags]))
            i = end + 2
        return out, i
