"""Parameters: the MAVLink parameter protocol over the control core's ``CoreConfig``.

Every parameter travels as ``MAV_PARAM_TYPE_REAL32`` in engineering units; the conversion to
the integers the core keeps is the table's (``services/param_table.py``), so every stock
ground station reads and sets the same numbers: REAL32 values are the same under the
C-cast and the byte-wise encodings, and AUTOPILOT_VERSION declares C-cast.

PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by index, or by name when the index is negative)
and PARAM_SET are answered with PARAM_VALUE. A PARAM_SET that is refused is answered as
ArduPilot answers a refused write: a STATUSTEXT naming the cause, a PARAM_ERROR to the
sender where ``MAV_PARAM_ERROR`` has a code for the cause, and the PARAM_VALUE of the value
kept (an unknown name gets a STATUSTEXT and PARAM_ERROR ``DOES_NOT_EXIST``, as PX4 sends).

Flash keeps the stored integers, not floats: ``/params.bin`` (magic ``B2PM``, version, count,
(name, int32) pairs, CRC32), written atomically before a new value takes effect, read at
boot; a reboot therefore never re-rounds a value. A write that fails (full flash, I/O error)
refuses the set: RAM and flash keep the old value.
"""

from __future__ import annotations

import errno
import struct
import zlib
from collections.abc import Mapping
from dataclasses import dataclass

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.core import BaroConfig, CoreConfig, FcState, PdConfig, core_init
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.trigger import TriggerConfig
from firmware_emulator.mavlink import Frame
from firmware_emulator.services import Out, statustexts
from firmware_emulator.services.param_table import INDEX, PARAMS, ParamDef, ValueRefused
from protocols.wire import MavParamError, MavParamType, MavSeverity

PARAMS_PATH = "/params.bin"
_MAGIC = b"B2PM"
_VERSION = 1
_HEAD = struct.Struct("<4sHH")
_ENTRY = struct.Struct("<16si")


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a value was not taken; ``error`` is the PARAM_ERROR code, if the XML has one."""

    text: str
    error: MavParamError | None = None


def config_from(values: Mapping[str, int]) -> CoreConfig:
    """The core configuration these stored values describe (validated by the core)."""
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


class ParamTable:
    """RAM copy of the stored values (int32, the core's units), backed by ``/params.bin``."""

    def __init__(self, flash: FlashStore) -> None:
        self.flash = flash
        self.values: dict[str, int] = {p.name: p.default for p in PARAMS}
        self.version = 0  # bumps on every accepted change
        self.flash_failures = 0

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
            try:
                p.check(value)
            except ValueRefused as exc:
                problems.append(f"params.bin: {name} stored {value}: {exc}, default kept")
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

    def si(self, name: str) -> float:
        """The wire value of ``name`` (engineering units)."""
        return PARAMS[INDEX[name]].si(self.values[name])

    def set(self, name: str, value: float) -> Refusal | None:
        """Convert, check, persist, then apply one wire value; the refusal, or None."""
        p = PARAMS[INDEX[name]]
        try:
            raw = p.encoding.to_raw(value)
            p.check(raw)
        except ValueRefused as exc:
            return Refusal(f"{name}={value:g} refused: {exc}", MavParamError.VALUE_OUT_OF_RANGE)
        if raw == self.values[name]:
            return None
        trial = dict(self.values)
        trial[name] = raw
        try:
            core_init(config_from(trial))
        except ValueError as exc:
            return Refusal(f"{name}={p.si(raw):g} refused: {exc}", MavParamError.VALUE_OUT_OF_RANGE)
        try:
            self.flash.write_atomic(PARAMS_PATH, _encode(trial))
        except OSError as exc:
            self.flash_failures += 1
            code = errno.errorcode.get(exc.errno or 0, str(exc))  # short: one STATUSTEXT
            return Refusal(f"{name} not set: flash write {code}")
        self.values = trial
        self.version += 1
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
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE (+ refusals)."""

    def __init__(self, table: ParamTable) -> None:
        self.table = table
        self.refused = 0  # PARAM_SETs not taken, whatever the cause

    def value_out(self, index: int) -> Out:
        p: ParamDef = PARAMS[index]
        return Out(
            "PARAM_VALUE",
            {
                "param_id": p.name.encode(),
                "param_value": self.table.si(p.name),
                "param_type": MavParamType.REAL32,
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
                return self._unknown(frame, f["param_index"])
            return [self.value_out(idx)]
        if frame.name == "PARAM_SET":
            return self._set(frame, fc_state)
        return []

    def _set(self, frame: Frame, fc_state: int) -> list[Out]:
        f = frame.fields
        name = _name(f["param_id"])
        idx = INDEX.get(name)
        if idx is None:
            self.refused += 1
            return self._unknown(frame, -1)
        refusal: Refusal | None
        if f["param_type"] != MavParamType.REAL32:
            refusal = Refusal(f"{name}: type {_type_name(f['param_type'])} refused, REAL32 only")
        elif fc_state in (FcState.ARMED, FcState.FLYING):
            refusal = Refusal(
                f"{name} not set: refused while {FcState(fc_state).name}",
                MavParamError.PERMISSION_DENIED,
            )
        else:
            refusal = self.table.set(name, f["param_value"])
        if refusal is None:
            return [self.value_out(idx)]
        self.refused += 1
        outs = statustexts(MavSeverity.ERROR, refusal.text)
        if refusal.error is not None:
            outs.append(_param_error(frame, name, -1, refusal.error))
        return [*outs, self.value_out(idx)]

    def _unknown(self, frame: Frame, index: int) -> list[Out]:
        name = _name(frame.fields["param_id"])
        what = f"{name!r}" if index < 0 else f"index {index}"
        return [
            *statustexts(MavSeverity.WARNING, f"no parameter {what}"),
            _param_error(frame, name, index, MavParamError.DOES_NOT_EXIST),
        ]


def _param_error(frame: Frame, name: str, index: int, error: MavParamError) -> Out:
    fields = {
        "target_system": frame.sysid,
        "target_component": frame.compid,
        "param_id": name.encode("utf-8", "replace")[:16],
        "param_index": index,
        "error": error,
    }
    return Out("PARAM_ERROR", fields)


def _type_name(value: int) -> str:
    try:
        return MavParamType(value).name
    except ValueError:
        return str(value)


def _name(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("ascii", "replace")
