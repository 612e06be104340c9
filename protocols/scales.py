"""Fixed-point formats both sides agree on.

The flight computer's control path is integer-only. Every signal that crosses the wire in
raw form has one named Q format, defined here once:

* ``Qm.n`` is a signed 32-bit integer holding ``value * 2**n`` (m + n = 32 including sign).
* Angles are Q16.16 radians, rates Q16.16 rad/s, altitudes Q16.16 metres, climb rates
  Q16.16 m/s, times Q16.16 seconds, throttle Q16.16 (0..1).

The ground side converts SI floats to Q with :func:`to_q` (round half away from zero, the
planner's choice) and back with :func:`from_q`. The flight computer converts sensor floats at
its driver edge with C truncation semantics (see ``firmware_emulator``); that conversion is
not here because it belongs to the firmware.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1


@dataclass(frozen=True, slots=True)
class QFormat:
    """A signed 32-bit fixed-point format with ``frac_bits`` fractional bits."""

    frac_bits: int

    def __post_init__(self) -> None:
        if not 0 <= self.frac_bits <= 31:
            raise ValueError(f"Q format needs 0..31 fractional bits, got {self.frac_bits}")

    @property
    def name(self) -> str:
        return f"Q{32 - self.frac_bits}.{self.frac_bits}"

    @property
    def scale(self) -> int:
        return 1 << self.frac_bits

    @property
    def min_value(self) -> float:
        return INT32_MIN / self.scale

    @property
    def max_value(self) -> float:
        return INT32_MAX / self.scale

    def representable(self, value: float) -> bool:
        return math.isfinite(value) and INT32_MIN <= round(value * self.scale) <= INT32_MAX


Q16_16 = QFormat(16)

#: Q formats of the raw fields in B2_CONTROL (everything not listed is an integer unit).
B2_CONTROL_Q: dict[str, QFormat] = {
    "pitch_meas": Q16_16,
    "pitch_ref": Q16_16,
    "alt_meas": Q16_16,
    "alt_ref": Q16_16,
    "pitch_err": Q16_16,
    "alt_err": Q16_16,
    "tail_cmd": Q16_16,
    "tail_rot_cmd": Q16_16,
}


#: Fixed-point fields of B2_LATERAL (b2.xml): angles and rates Q16.16 rad, rad/s; wing
#: lengths Q16.16 m; the bank demand Q16.16 (dimensionless).
B2_LATERAL_Q: dict[str, QFormat] = {
    name: Q16_16
    for name in (
        "roll_meas", "roll_ref", "yaw_meas", "yaw_rel", "yaw_ref", "roll_err", "yaw_err",
        "bank_cmd", "roll_rate", "fold_r_cmd", "fold_l_cmd",
    )
}  # fmt: skip


def to_q(value: float, fmt: QFormat = Q16_16) -> int:
    """SI float to raw Q, rounding half away from zero; raises ValueError when not representable."""
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not finite and has no {fmt.name} representation")
    scaled = value * fmt.scale
    raw = math.floor(abs(scaled) + 0.5) * (1 if scaled >= 0 else -1)
    if not INT32_MIN <= raw <= INT32_MAX:
        raise ValueError(
            f"{value!r} is outside the {fmt.name} range [{fmt.min_value}, {fmt.max_value}]"
        )
    return raw


def from_q(raw: int, fmt: QFormat = Q16_16) -> float:
    """Raw Q integer to SI float (exact: every int32 / 2**n is a float64)."""
    return raw / fmt.scale
