"""Parameters: the MAVLink parameter protocol over the control core's ``CoreConfig``.

Every parameter is an ``int32`` (``MAV_PARAM_TYPE_INT32``) sent with the **byte-wise**
encoding (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): the int32's four bytes are the
four bytes of PARAM_VALUE's / PARAM_SET's float field, never a numeric cast. Language
bindings that pass the float through a double (pymavlink, this codec) keep every bit
pattern except float32 signalling NaNs, which are int32 values in -8388607..-4194305 and
2139095041..2143289343; every parameter's range avoids them (checked at import).

The table (names, units, ranges, defaults) is :data:`PARAMS`; ``docs/firmware.md`` lists it.
Values live in flash as ``/params.bin`` (magic ``B2PM``, version, count, (name, int32) pairs,
CRC32), written atomically on every accepted set, read at boot.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, replace

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.core import CoreConfig, FcState, core_init
from firmware_emulator.core.baro import MAX_WINDOW, BaroConfig
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.pd import PdConfig
from firmware_emulator.core.servo import FOLD_OPEN_Q16
from firmware_emulator.core.trigger import TriggerConfig
from firmware_emulator.mavlink import Frame
from firmware_emulator.services import SEV_ERROR, SEV_WARNING, Out, statustext, statustexts

MAV_PARAM_TYPE_INT32 = 6
PARAMS_PATH = "/params.bin"
_MAGIC = b"B2PM"
_VERSION = 1
_HEAD = struct.Struct("<4sHH")
_ENTRY = struct.Struct("<16si")
_Q16 = 1 << 16
_SNAN_RANGES = ((-8388607, -4194305), (2139095041, 2143289343))


@dataclass(frozen=True, slots=True)
class ParamDef:
    name: str
    default: int
    minimum: int
    maximum: int
    units: str
    description: str
    allowed: tuple[int, ...] = ()  # when set, only these values


def _p(name: str, default: int, rng: tuple[int, int], units: str, text: str) -> ParamDef:
    return ParamDef(name, default, rng[0], rng[1], units, text)


_D = CoreConfig()
#: The parameter table, in index order.
PARAMS: tuple[ParamDef, ...] = (
    _p("PD_KP_PITCH", _D.pd.kp_pitch, (0, 16 * _Q16), "Q16.16 rad/rad", "tail per pitch error"),
    _p("PD_KD_PITCH", _D.pd.kd_pitch, (0, 16 * _Q16), "Q16.16 rad/(rad/s)", "tail per pitch rate"),
    _p("PD_KP_ALT", _D.pd.kp_alt, (0, 16 * _Q16), "Q16.16 rad/m", "tail per altitude error"),
    _p("PD_KD_ALT", _D.pd.kd_alt, (0, 16 * _Q16), "Q16.16 rad/(m/s)", "tail per climb error"),
    replace(
        _p("TAIL_SIGN", _D.pd.tail_sign, (-1, 1), "-", "+1: positive tail pitches nose up"),
        allowed=(-1, 1),
    ),
    _p("TAIL_LIM", _D.pd.tail_max, (0, 102944), "Q16.16 rad", "tail pitch saturation +-"),
    _p("TAIL_ROT_LIM", _D.pd.tail_rot_max, (0, 102944), "Q16.16 rad", "tail rotation limit +-"),
    _p("SRV_TRIM_L", _D.pd.trim_left_us, (-200, 200), "us", "left servo trim"),
    _p("SRV_TRIM_R", _D.pd.trim_right_us, (-200, 200), "us", "right servo trim"),
    replace(_p("SRV_DIR_L", 1, (-1, 1), "-", "left servo direction"), allowed=(-1, 1)),
    replace(_p("SRV_DIR_R", 1, (-1, 1), "-", "right servo direction"), allowed=(-1, 1)),
    _p("SRV_MIN", _D.pd.servo_min_us, (1000, 1500), "us", "servo pulse lower limit"),
    _p("SRV_MAX", _D.pd.servo_max_us, (1500, 2000), "us", "servo pulse upper limit"),
    _p("THR_MAX", _D.throttle_max_us, (1000, 2000), "us", "ESC pulse at full throttle"),
    _p("TRIG_ACC", _D.trigger.threshold, (_Q16, 160 * _Q16), "Q16.16 m/s^2", "launch x-accel"),
    _p("TRIG_COUNT", _D.trigger.count, (1, 50), "samples", "consecutive samples above TRIG_ACC"),
    _p("BARO_WIN", _D.baro.window, (1, MAX_WINDOW), "samples", "altitude moving-average window"),
    _p("BARO_ZERO_N", _D.baro.zero_samples, (1, 200), "samples", "readings averaged for zero"),
    _p("PITCH_ABORT", _D.pitch_abort_limit, (1, 205887), "Q16.16 rad", "abort above |pitch|"),
    _p("SENS_TO", _D.sensor_timeout_ticks, (1, 100), "ticks (10 ms)", "sensor timeout"),
    _p("ARM_PITCH_WIN", _D.prearm_pitch_window, (0, 102944), "Q16.16 rad", "pre-arm window, 0 off"),
    replace(
        _p("LAT_ENABLE", _D.lateral.enable, (0, 1), "-", "bank loop on; 0: longitudinal only"),
        allowed=(0, 1),
    ),
    _p("LAT_KP_ROLL", _D.lateral.kp_roll, (0, 16 * _Q16), "Q16.16 1/rad", "bank per roll error"),
    _p("LAT_KD_ROLL", _D.lateral.kd_roll, (0, 16 * _Q16), "Q16.16 s/rad", "bank per roll rate"),
    _p("LAT_KP_YAW", _D.lateral.kp_yaw, (0, 16 * _Q16), "Q16.16 rad/rad", "extra bank per yaw err"),
    _p("LAT_BANK_LIM", _D.lateral.bank_corr_max, (0, 102944), "Q16.16 rad", "heading bank limit"),
    _p(
        "LAT_ROT_K", _D.lateral.rot_gain, (-16 * _Q16, 16 * _Q16), "Q16.16 rad", "tail rot per bank"
    ),
    _p("LAT_FOLD_K", _D.lateral.fold_gain, (0, _Q16), "Q16.16 m", "fold differential per bank"),
    _p("FOLD_MIN", _D.lateral.fold_min, (1, FOLD_OPEN_Q16), "Q16.16 m", "shortest wing commanded"),
    _p("ROLL_ABORT", _D.roll_abort_limit, (0, 205887), "Q16.16 rad", "abort above |roll|, 0 off"),
)
INDEX: dict[str, int] = {p.name: i for i, p in enumerate(PARAMS)}


def _check_table() -> None:
    for p in PARAMS:
        if len(p.name) > 16:
            raise ValueError(f"parameter name {p.name!r} longer than 16 characters")
        if not p.minimum <= p.default <= p.maximum:
            raise ValueError(f"{p.name}: default {p.default} outside {p.minimum}..{p.maximum}")
        for lo, hi in _SNAN_RANGES:
            if p.minimum <= hi and lo <= p.maximum:
                raise ValueError(f"{p.name}: range reaches float32 sNaN patterns {lo}..{hi}")


_check_table()


def encode_bytewise(value: int) -> float:
    """int32 -> the float whose four bytes are the int32's (PARAM_ENCODE_BYTEWISE)."""
    f: float = struct.unpack("<f", struct.pack("<i", value))[0]
    return f


def decode_bytewise(value: float) -> int:
    """PARAM_SET's float field -> the int32 in its four bytes."""
    i: int = struct.unpack("<i", struct.pack("<f", value))[0]
    return i


def config_from(values: Mapping[str, int]) -> CoreConfig:
    """The core configuration these parameter values describe (validated by the core)."""
    v = values
    pd = PdConfig(
        kp_pitch=v["PD_KP_PITCH"],
        kd_pitch=v["PD_KD_PITCH"],
        kp_alt=v["PD_KP_ALT"],
        kd_alt=v["PD_KD_ALT"],
        tail_sign=v["TAIL_SIGN"],
        tail_min=-v["TAIL_LIM"],
        tail_max=v["TAIL_LIM"],
        tail_rot_max=v["TAIL_ROT_LIM"],
        trim_left_us=v["SRV_TRIM_L"],
        trim_right_us=v["SRV_TRIM_R"],
        servo_dir_left=v["SRV_DIR_L"],
        servo_dir_right=v["SRV_DIR_R"],
        servo_min_us=v["SRV_MIN"],
        servo_max_us=v["SRV_MAX"],
    )
    return CoreConfig(
        pd=pd,
        trigger=TriggerConfig(threshold=v["TRIG_ACC"], count=v["TRIG_COUNT"]),
        baro=BaroConfig(window=v["BARO_WIN"], zero_samples=v["BARO_ZERO_N"]),
        pitch_abort_limit=v["PITCH_ABORT"],
        sensor_timeout_ticks=v["SENS_TO"],
        prearm_pitch_window=v["ARM_PITCH_WIN"],
        throttle_max_us=v["THR_MAX"],
        lateral=LateralConfig(
            enable=v["LAT_ENABLE"],
            kp_roll=v["LAT_KP_ROLL"],
            kd_roll=v["LAT_KD_ROLL"],
            kp_yaw=v["LAT_KP_YAW"],
            bank_corr_max=v["LAT_BANK_LIM"],
            rot_gain=v["LAT_ROT_K"],
            fold_gain=v["LAT_FOLD_K"],
            fold_min=v["FOLD_MIN"],
        ),
        roll_abort_limit=v["ROLL_ABORT"],
    )


def check_value(p: ParamDef, value: int) -> str | None:
    """Why ``value`` is refused for ``p`` (None: acceptable on its own)."""
    if p.allowed and value not in p.allowed:
        return f"{p.name}={value} refused: allowed {', '.join(map(str, p.allowed))}"
    if not p.minimum <= value <= p.maximum:
        return f"{p.name}={value} refused: range {p.minimum}..{p.maximum}"
    return None


class ParamTable:
    """RAM copy of the parameters, backed by ``/params.bin`` in flash."""

    def __init__(self, flash: FlashStore) -> None:
        self.flash = flash
        self.values: dict[str, int] = {p.name: p.default for p in PARAMS}
        self.version = 0  # bumps on every accepted change

    def load(self) -> list[str]:
        """Read flash; returns problems found (each also meant for a STATUSTEXT)."""
        data = self.flash.read(PARAMS_PATH)
        if data is None:
            return []
        problems: list[str] = []
        try:
            entries = _decode(data)
        except ValueError as exc:
            return [f"params.bin unreadable, defaults used: {exc}"]
        for name, value in entries:
            p = PARAMS[INDEX[name]] if name in INDEX else None
            if p is None:
                problems.append(f"params.bin: unknown {name} ignored")
                continue
            why = check_value(p, value)
            if why:
                problems.append(f"params.bin: {why}, default kept")
                continue
            self.values[name] = value
        try:
            core_init(config_from(self.values))
        except ValueError as exc:
            self.values = {p.name: p.default for p in PARAMS}
            problems.append(f"params.bin inconsistent ({exc}), defaults used")
        return problems

    def config(self) -> CoreConfig:
        return config_from(self.values)

    def set(self, name: str, value: int) -> str | None:
        """Apply and persist one value; returns why it was refused (None: accepted)."""
        p = PARAMS[INDEX[name]]
        why = check_value(p, value)
        if why:
            return why
        trial = dict(self.values)
        trial[name] = value
        try:
            core_init(config_from(trial))
        except ValueError as exc:
            return f"{name}={value} refused: {exc}"[:200]
        if trial != self.values:
            self.values = trial
            self.version += 1
            self.flash.write_atomic(PARAMS_PATH, _encode(self.values))
        return None


def _encode(values: Mapping[str, int]) -> bytes:
    body = _HEAD.pack(_MAGIC, _VERSION, len(values)) + b"".join(
        _ENTRY.pack(n.encode(), v) for n, v in values.items()
    )
    return body + struct.pack("<I", zlib.crc32(body))


def _decode(data: bytes) -> list[tuple[str, int]]:
    if len(data) < _HEAD.size + 4:
        raise ValueError(f"{len(data)} bytes is too short")
    magic, version, count = _HEAD.unpack_from(data)
    if magic != _MAGIC or version != _VERSION:
        raise ValueError(f"bad magic/version {magic!r}/{version}")
    size = _HEAD.size + count * _ENTRY.size
    if len(data) != size + 4:
        raise ValueError(f"{len(data)} bytes, header announces {size + 4}")
    if struct.unpack_from("<I", data, size)[0] != zlib.crc32(data[:size]):
        raise ValueError("CRC mismatch")
    out = []
    for k in range(count):
        raw, v = _ENTRY.unpack_from(data, _HEAD.size + k * _ENTRY.size)
        out.append((raw.rstrip(b"\0").decode("ascii", "replace"), v))
    return out


class ParamService:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE (+ STATUSTEXT)."""

    def __init__(self, table: ParamTable) -> None:
        self.table = table
        self.refused = 0

    def value_out(self, index: int) -> Out:
        p = PARAMS[index]
        return Out(
            "PARAM_VALUE",
            {
                "param_id": p.name.encode(),
                "param_value": encode_bytewise(self.table.values[p.name]),
                "param_type": MAV_PARAM_TYPE_INT32,
                "param_count": len(PARAMS),
                "param_index": index,
            },
        )

    def handle(self, frame: Frame, fc_state: int) -> list[Out]:
        f = frame.fields
        if frame.name == "PARAM_REQUEST_LIST":
            return [self.value_out(i) for i in range(len(PARAMS))]
        if frame.name == "PARAM_REQUEST_READ":
            idx = f["param_index"]
            if idx < 0:
                idx = INDEX.get(_name(f["param_id"]), -1)
            if not 0 <= idx < len(PARAMS):
                return [statustext(SEV_WARNING, f"no parameter {_name(f['param_id'])!r}")]
            return [self.value_out(idx)]
        if frame.name == "PARAM_SET":
            name = _name(f["param_id"])
            idx = INDEX.get(name)
            if idx is None:
                self.refused += 1
                return [statustext(SEV_WARNING, f"no parameter {name!r}")]
            if f["param_type"] != MAV_PARAM_TYPE_INT32:
                self.refused += 1
                why = f"{name}: param_type {f['param_type']} refused, INT32 (6) only"
                return [statustext(SEV_ERROR, why), self.value_out(idx)]
            if fc_state in (FcState.ARMED, FcState.FLYING):
                self.refused += 1
                why = f"{name} not set: refused while {FcState(fc_state).name}"
                return [statustext(SEV_ERROR, why), self.value_out(idx)]
            refusal = self.table.set(name, decode_bytewise(f["param_value"]))
            if refusal:
                self.refused += 1
                return [*statustexts(SEV_ERROR, refusal), self.value_out(idx)]
            return [self.value_out(idx)]
        return []


def _name(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("ascii", "replace")
