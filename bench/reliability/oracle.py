"""What the fuzz campaign expects the parameters to be: the table of docs/firmware.md written
out here (not read from the firmware) and an oracle that applies the deliberate sets.

Values here are the integers the flight computer stores (and ``/params.bin`` holds); on the
wire a parameter is a REAL32 in engineering units, ``stored / DOC_SCALE[name]`` (Q16.16
parameters 65536, ``SENS_TO`` in seconds of 10 ms ticks 100, the rest 1).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

#: name: (min, max, default, allowed), stored integers, from the table in docs/firmware.md
DOC_PARAMS: dict[str, tuple[int, int, int, tuple[int, ...]]] = {
    "PD_KP_PITCH": (0, 1048576, 65536, ()),
    "PD_KD_PITCH": (0, 1048576, 3277, ()),
    "PD_KP_ALT": (0, 1048576, 13107, ()),
    "PD_KD_ALT": (0, 1048576, 6554, ()),
    "TAIL_SIGN": (-1, 1, 1, (-1, 1)),
    "TAIL_LIM": (0, 102944, 34315, ()),
    "TAIL_ROT_LIM": (0, 102944, 17157, ()),
    "SRV_TRIM_L": (-200, 200, 0, ()),
    "SRV_TRIM_R": (-200, 200, 0, ()),
    "SRV_DIR_L": (-1, 1, 1, (-1, 1)),
    "SRV_DIR_R": (-1, 1, 1, (-1, 1)),
    "SRV_MIN": (1000, 1500, 1000, ()),
    "SRV_MAX": (1500, 2000, 2000, ()),
    "THR_MAX": (1000, 2000, 2000, ()),
    "TRIG_ACC": (65536, 10485760, 983040, ()),
    "TRIG_COUNT": (1, 50, 3, ()),
    "BARO_WIN": (1, 64, 8, ()),
    "BARO_ZERO_N": (1, 200, 10, ()),
    "PITCH_ABORT": (1, 205887, 68629, ()),
    "SENS_TO": (1, 100, 10, ()),
    "ARM_PITCH_WIN": (0, 102944, 0, ()),
    "LAT_ENABLE": (0, 1, 1, (0, 1)),
    "LAT_KP_ROLL": (0, 1048576, 65536, ()),
    "LAT_KD_ROLL": (0, 1048576, 3277, ()),
    "LAT_KP_YAW": (0, 1048576, 32768, ()),
    "LAT_BANK_LIM": (0, 102944, 22877, ()),
    "LAT_ROT_K": (-1048576, 1048576, 0, ()),
    "LAT_FOLD_K": (0, 65536, 6554, ()),
    "FOLD_MIN": (1, 14418, 8651, ()),
    "ROLL_ABORT": (0, 205887, 68629, ()),
}
_Q16 = ("PD_KP_PITCH", "PD_KD_PITCH", "PD_KP_ALT", "PD_KD_ALT", "TAIL_LIM", "TAIL_ROT_LIM",
        "TRIG_ACC", "PITCH_ABORT", "ARM_PITCH_WIN", "LAT_KP_ROLL", "LAT_KD_ROLL", "LAT_KP_YAW",
        "LAT_BANK_LIM", "LAT_ROT_K", "LAT_FOLD_K", "FOLD_MIN", "ROLL_ABORT")  # fmt: skip
#: stored integer = wire value * scale
DOC_SCALE: dict[str, int] = {k: 65536 if k in _Q16 else 100 if k == "SENS_TO" else 1
                             for k in DOC_PARAMS}  # fmt: skip


def to_wire(name: str, stored: int) -> float:
    """The REAL32 (as a Python float) the flight computer sends for a stored value."""
    f: float = struct.unpack("<f", struct.pack("<f", stored / DOC_SCALE[name]))[0]
    return f


def wire_bits(name: str, stored: int) -> int:
    """The four bytes of PARAM_SET's float field that set ``stored``."""
    return int.from_bytes(struct.pack("<f", stored / DOC_SCALE[name]), "little")


def from_wire(name: str, value: float) -> int:
    """The stored integer a PARAM_VALUE's REAL32 stands for."""
    return round(value * DOC_SCALE[name])


#: Parameters whose acceptance depends on their own range only (no cross-parameter check).
SIMPLE = ("TRIG_COUNT", "SRV_TRIM_L", "SRV_TRIM_R", "BARO_WIN", "BARO_ZERO_N", "SENS_TO",
          "PD_KP_PITCH", "PD_KD_ALT")  # fmt: skip


@dataclass
class ParamOracle:
    """Expected parameter values: defaults, then every accepted effect in order."""

    values: dict[str, int] = field(default_factory=lambda: {k: v[2] for k, v in DOC_PARAMS.items()})

    def apply(self, effects: list[tuple[str, int]], *, failed_write: int | None = None) -> int:
        """Apply the deliberate sets in order, but the value-changing one numbered
        ``failed_write`` (from 0), whose flash write failed: refused, the old value kept.
        Returns how many sets changed a value (each one a flash write)."""
        writes = 0
        for name, value in effects:
            if self.values[name] == value:
                continue  # nothing to change: nothing written
            if writes != failed_write:
                self.values[name] = value
            writes += 1
        return writes
