"""What the fuzz campaign expects the parameters to be: the table of docs/firmware.md written
out here (not read from the firmware) and an oracle that applies the deliberate sets."""

from __future__ import annotations

from dataclasses import dataclass, field

#: name: (min, max, default, allowed) from the table in docs/firmware.md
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
