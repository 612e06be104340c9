"""The parameter table: every parameter's name, engineering unit, range, default and text, once.

This one table is what the parameter service enforces (``services/params.py``), what the
component-metadata parameter file says (``services/param_metadata.py``, served by FTP) and
what ``docs/firmware.md`` lists. Defaults come from the core's ``CoreConfig()``, so the core
and the table cannot disagree.

**Units.** On the wire every parameter is a REAL32 in engineering units (radians, m/s^2,
seconds, microseconds, plain counts); the core keeps integers. Each parameter has an
:class:`Encoding` between the two, applied here, at the parameter driver edge, as the
sensor conversions are in ``core/driver.py``, with the C semantics written down:

==========  ==========================================================  ==================
encoding    float -> stored int32 (C, float32 arithmetic)               int32 -> float
==========  ==========================================================  ==================
Q16.16      ``(int32_t)lroundf(x * 65536.0f)``: nearest, halves away    ``n / 65536.0f``
            from zero (within 2^-17 = 7.6e-6 of ``x``)                  (exact)
integer     ``(int32_t)x``, only when ``x == truncf(x)``                ``(float)n``
ticks       ``(int32_t)lroundf(x * 100.0f)``, only when                 ``n / 100.0f``
            ``n / 100.0f == x`` (a whole number of 10 ms control ticks)
==========  ==========================================================  ==================

A value that is not finite, does not fit its encoding (a fraction for an integer, 0.105 s
for ticks, beyond int32 for Q16.16) or lands outside the range is refused with the reason.
Q16.16 rounds to the nearest step instead of refusing: no decimal a person types (0.05) is
a multiple of 2^-16, and a stock ground station accepts the echo within 1e-5 of what it
sent (MAVProxy's tolerance), which nearest rounding always meets and truncation would not.
Every stored value is below 2^24 in magnitude, so its REAL32 is exact and setting the
value a ground station read back stores the same integer again (checked at import).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from firmware_emulator.core import CoreConfig
from firmware_emulator.core.baro import MAX_WINDOW
from firmware_emulator.core.servo import FOLD_OPEN_Q16

#: REAL32 holds every integer up to this magnitude exactly.
REAL32_EXACT = 1 << 24
#: The component-metadata schema's name pattern (parameter.schema.json, ``name``).
NAME_PATTERN = re.compile(r"^[.\-a-zA-Z0-9_{}]{1,16}$")


class ValueRefused(ValueError):
    """A value that has no stored form, or is outside its parameter's range."""


def _lroundf(y: np.float32) -> int:
    """C99 ``lroundf`` of a finite float32: nearest integer, halves away from zero (exact:
    a float32 has 24 significant bits, a double 53)."""
    v = float(y)
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


@dataclass(frozen=True, slots=True)
class Encoding:
    """How a wire float maps to the int32 the core keeps: ``n = x * scale``; ``exact``
    refuses a value that is not on the grid instead of rounding it."""

    name: str
    scale: int
    exact: bool

    def to_raw(self, value: float) -> int:
        """The stored int32 of a wire value (C semantics in the module doc)."""
        x = np.float32(value)
        if not np.isfinite(x):
            raise ValueRefused(f"{value} is not a finite number")
        with np.errstate(over="ignore"):
            y = x * np.float32(self.scale)
        if not abs(float(y)) < 2**31 - 1:
            raise ValueRefused(f"{value:g} does not fit {self.name}")
        n = _lroundf(y)
        if self.exact and self.to_si(n) != float(x):
            raise ValueRefused(f"{value:g} is not a whole number of {self.unit_step()}")
        return n

    def to_si(self, raw: int) -> float:
        """The wire value (a float32, returned as a Python float) of a stored int32."""
        return float(np.float32(raw) / np.float32(self.scale))

    def unit_step(self) -> str:
        return "units" if self.scale == 1 else f"1/{self.scale}"


Q16 = Encoding("Q16.16", 1 << 16, exact=False)
INTEGER = Encoding("an integer", 1, exact=True)
_D = CoreConfig()
TICKS = Encoding("10 ms control ticks", 1_000_000 // _D.tick_us, exact=True)


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One parameter; ``default``, ``minimum``, ``maximum`` are stored int32 values."""

    name: str
    encoding: Encoding
    default: int
    minimum: int
    maximum: int
    units: str
    short: str  # shortDesc: what a ground station shows instead of the name
    long: str  # longDesc
    group: str
    decimals: int
    increment: float
    values: tuple[tuple[int, str], ...] = field(default=())  # when set, only these

    def si(self, raw: int) -> float:
        return self.encoding.to_si(raw)

    def check(self, raw: int) -> None:
        """Raise :class:`ValueRefused` when ``raw`` is not acceptable on its own."""
        if self.values and raw not in {v for v, _ in self.values}:
            allowed = ", ".join(f"{self.si(v):g}" for v, _ in self.values)
            raise ValueRefused(f"allowed {allowed}")
        if not self.minimum <= raw <= self.maximum:
            raise ValueRefused(f"range {self.si(self.minimum):g}..{self.si(self.maximum):g}")


def _q16(name: str, default: int, lo: float, hi: float, units: str, short: str, long: str,  # noqa: PLR0917
         group: str, increment: float) -> ParamDef:  # fmt: skip
    return ParamDef(name, Q16, default, Q16.to_raw(lo), Q16.to_raw(hi), units, short, long,
                    group, 5, increment)  # fmt: skip


def _int(name: str, default: int, lo: int, hi: int, units: str, short: str, long: str,  # noqa: PLR0917
         group: str, values: tuple[tuple[int, str], ...] = ()) -> ParamDef:  # fmt: skip
    return ParamDef(name, INTEGER, default, lo, hi, units, short, long, group, 0, 1.0, values)


_SIGN = ((-1, "reversed"), (1, "normal"))
_pd, _lat = _D.pd, _D.lateral
_PD, _TAIL, _SRV, _TRIG, _BARO, _SAFE, _LAT = (
    "PD controller", "Tail", "Servos and motor", "Launch trigger", "Barometer", "Safety",
    "Bank loop",
)  # fmt: skip
_HALF_PI = math.pi / 2

#: The parameter table, in index order (PARAM_VALUE.param_index).
PARAMS: tuple[ParamDef, ...] = (
    _q16("PD_KP_PITCH", _pd.kp_pitch, 0.0, 16.0, "rad/rad", "Pitch P gain",
         "Tail pitch command per radian of pitch error.", _PD, 0.01),
    _q16("PD_KD_PITCH", _pd.kd_pitch, 0.0, 16.0, "rad/(rad/s)", "Pitch D gain",
         "Tail pitch command per rad/s of pitch rate (on the measurement).", _PD, 0.001),
    _q16("PD_KP_ALT", _pd.kp_alt, 0.0, 16.0, "rad/m", "Altitude P gain",
         "Tail pitch command per metre of altitude error.", _PD, 0.01),
    _q16("PD_KD_ALT", _pd.kd_alt, 0.0, 16.0, "rad/(m/s)", "Altitude D gain",
         "Tail pitch command per m/s of climb-rate error.", _PD, 0.01),
    _int("TAIL_SIGN", _pd.tail_sign, -1, 1, "", "Tail direction",
         "1: a positive tail pitch command pitches the nose up; -1: down.", _TAIL, _SIGN),
    _q16("TAIL_LIM", _pd.tail_max, 0.0, _HALF_PI, "rad", "Tail pitch limit",
         "The tail pitch command saturates at +- this angle.", _TAIL, 0.01),
    _q16("TAIL_ROT_LIM", _pd.tail_rot_max, 0.0, _HALF_PI, "rad", "Tail rotation limit",
         "The tail rotation (hindlimb differential) saturates at +- this angle.", _TAIL, 0.01),
    _int("SRV_TRIM_L", _pd.trim_left_us, -200, 200, "us", "Left servo trim",
         "Added to the left hindlimb servo pulse.", _SRV),
    _int("SRV_TRIM_R", _pd.trim_right_us, -200, 200, "us", "Right servo trim",
         "Added to the right hindlimb servo pulse.", _SRV),
    _int("SRV_DIR_L", _pd.servo_dir_left, -1, 1, "", "Left servo direction",
         "-1 for a mirrored left hindlimb servo.", _SRV, _SIGN),
    _int("SRV_DIR_R", _pd.servo_dir_right, -1, 1, "", "Right servo direction",
         "-1 for a mirrored right hindlimb servo.", _SRV, _SIGN),
    _int("SRV_MIN", _pd.servo_min_us, 1000, 1500, "us", "Servo pulse minimum",
         "Lower limit of both hindlimb servo pulses; at most SRV_MAX.", _SRV),
    _int("SRV_MAX", _pd.servo_max_us, 1500, 2000, "us", "Servo pulse maximum",
         "Upper limit of both hindlimb servo pulses; at least SRV_MIN.", _SRV),
    _int("THR_MAX", _D.throttle_max_us, 1000, 2000, "us", "Full-throttle pulse",
         "Flapping-motor ESC pulse at full throttle.", _SRV),
    _q16("TRIG_ACC", _D.trigger.threshold, 1.0, 160.0, "m/s^2", "Launch acceleration",
         "Body x specific force above which a sample counts toward the launch trigger.",
         _TRIG, 0.5),
    _int("TRIG_COUNT", _D.trigger.count, 1, 50, "", "Launch samples",
         "Consecutive samples above TRIG_ACC that trigger the launch.", _TRIG),
    _int("BARO_WIN", _D.baro.window, 1, MAX_WINDOW, "", "Altitude filter window",
         "Samples in the altitude moving average.", _BARO),
    _int("BARO_ZERO_N", _D.baro.zero_samples, 1, 200, "", "Altitude zero samples",
         "Pressure readings averaged into the altitude zero after arming.", _BARO),
    _q16("PITCH_ABORT", _D.pitch_abort_limit, 2**-16, math.pi, "rad", "Pitch abort limit",
         "In flight, a pitch beyond +- this angle aborts.", _SAFE, 0.01),
    ParamDef("SENS_TO", TICKS, _D.sensor_timeout_ticks, 1, 100, "s", "Sensor timeout",
             "Time without a fresh sensor sample before the sensor-timeout fault.",
             _SAFE, 2, TICKS.to_si(1)),
    _q16("ARM_PITCH_WIN", _D.prearm_pitch_window, 0.0, _HALF_PI, "rad", "Pre-arm pitch window",
         "Arming needs the pitch within this of the reference's launch pitch; 0 turns the "
         "check off.", _SAFE, 0.01),
    _int("LAT_ENABLE", _lat.enable, 0, 1, "", "Bank loop",
         "1: the bank loop runs; 0: longitudinal only, and a turn reference is refused at "
         "arming.", _LAT, ((0, "off"), (1, "on"))),
    _q16("LAT_KP_ROLL", _lat.kp_roll, 0.0, 16.0, "1/rad", "Roll P gain",
         "Bank demand per radian of roll error.", _LAT, 0.01),
    _q16("LAT_KD_ROLL", _lat.kd_roll, 0.0, 16.0, "s/rad", "Roll D gain",
         "Bank demand per rad/s of body roll rate.", _LAT, 0.001),
    _q16("LAT_KP_YAW", _lat.kp_yaw, 0.0, 16.0, "rad/rad", "Heading gain",
         "Extra bank per radian of heading error.", _LAT, 0.01),
    _q16("LAT_BANK_LIM", _lat.bank_corr_max, 0.0, _HALF_PI, "rad", "Heading bank limit",
         "The heading correction's extra bank at most.", _LAT, 0.01),
    _q16("LAT_ROT_K", _lat.rot_gain, -16.0, 16.0, "rad", "Tail rotation per bank",
         "Tail rotation per unit bank demand (0: the folds alone bank).", _LAT, 0.01),
    _q16("LAT_FOLD_K", _lat.fold_gain, 0.0, 1.0, "m", "Fold differential per bank",
         "Wing fold differential per unit bank demand.", _LAT, 0.001),
    _q16("FOLD_MIN", _lat.fold_min, 2**-16, Q16.to_si(FOLD_OPEN_Q16), "m", "Shortest wing",
         "The shortest wing the folds command (the open wing is the maximum).", _LAT, 0.001),
    _q16("ROLL_ABORT", _D.roll_abort_limit, 0.0, math.pi, "rad", "Roll abort limit",
         "In flight, a roll beyond +- this angle aborts; 0 turns it off, and a turn reference "
         "is then refused at arming.", _SAFE, 0.01),
)  # fmt: skip
INDEX: dict[str, int] = {p.name: i for i, p in enumerate(PARAMS)}


def _check_table() -> None:
    for p in PARAMS:
        if not NAME_PATTERN.match(p.name):
            raise ValueError(f"parameter name {p.name!r} is not 1..16 of [.-a-zA-Z0-9_{{}}]")
        for raw in (p.minimum, p.maximum, p.default):
            if abs(raw) >= REAL32_EXACT:
                raise ValueError(f"{p.name}: {raw} is not exact as a REAL32")
            if p.encoding.to_raw(p.si(raw)) != raw:
                raise ValueError(f"{p.name}: {raw} does not survive the round trip")
        p.check(p.default)


_check_table()
