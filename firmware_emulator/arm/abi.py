"""Byte layouts shared with ``firmware_emulator/c/b2core.h``: Python dataclasses <-> C structs.

Every format is little-endian with explicit padding, so ``struct.calcsize`` equals the C
``sizeof`` (pinned by ``_Static_assert`` in b2core.h and checked at load time against the
image's ``b2_abi_layout``). Integer widths where the Python's ints are unbounded are the C
core's: a value that does not fit (say a negative ``time_us``) raises :class:`AbiRangeError`
instead of being silently wrapped.
"""

from __future__ import annotations

import struct
from dataclasses import fields

from firmware_emulator.core.baro import MAX_WINDOW, BaroState
from firmware_emulator.core.core_types import CoreConfig, CoreState, TickInputs, TickOutputs
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.pd import PdConfig, PdState
from firmware_emulator.core.prearm import PrearmFailure
from firmware_emulator.core.trigger import TriggerState

CORE_CFG = struct.Struct("<33i")
REF = struct.Struct("<4I11I")
_BARO = "qq7i???x64i"
BARO_STATE = struct.Struct("<" + _BARO)
TRIGGER_STATE = struct.Struct("<Qi?3x")
CORE_STATE = struct.Struct("<QQQi?3x" + _BARO + "iIiiiiii?3x5i?3x4x")
TICK_INPUTS = struct.Struct("<Q8i5?3x")
TICK_OUTPUTS = struct.Struct("<QQ4iI6iI8iiIi14i???x")

#: (name, struct) in the order of the C b2_abi_block and its b2_abi_layout table.
ABI_BLOCK: tuple[tuple[str, int], ...] = (
    ("cfg", CORE_CFG.size),
    ("ref_present", 4),
    ("ref", REF.size),
    ("state", CORE_STATE.size),
    ("in", TICK_INPUTS.size),
    ("out", TICK_OUTPUTS.size),
)

_PREARM_BITS = tuple(int(f) for f in PrearmFailure)  # enum order = bit order (code - 1)
#: TickOutputs' lateral int32 fields, in the C struct's order (roll_meas .. ccr_fold_l)
_LATERAL_OUT = tuple(f.name for f in fields(TickOutputs))[27:41]


class AbiRangeError(ValueError):
    """A Python value does not fit the C core's integer type for that field."""


def _pack(s: struct.Struct, what: str, *values: object) -> bytes:
    try:
        return s.pack(*values)
    except struct.error as exc:
        raise AbiRangeError(f"{what} does not fit the C core's types: {exc}") from None


def pd_cfg_words(c: PdConfig) -> tuple[int, ...]:
    return (
        c.kp_pitch, c.kd_pitch, c.kp_alt, c.kd_alt, c.tail_sign, c.tail_min, c.tail_max,
        c.tail_rot_max, c.trim_left_us, c.trim_right_us, c.servo_dir_left, c.servo_dir_right,
        c.servo_min_us, c.servo_max_us, c.rate_hz,
    )  # fmt: skip


def lateral_cfg_words(c: LateralConfig) -> tuple[int, ...]:
    return (
        c.enable, c.kp_roll, c.kd_roll, c.kp_yaw, c.bank_corr_max, c.rot_gain, c.fold_gain,
        c.fold_min,
    )  # fmt: skip


def pack_cfg(c: CoreConfig) -> bytes:
    return _pack(
        CORE_CFG, "core config", *pd_cfg_words(c.pd), c.trigger.threshold, c.trigger.count,
        c.baro.window, c.baro.zero_samples, c.pitch_abort_limit, c.sensor_timeout_ticks,
        c.prearm_pitch_window, c.throttle_max_us, c.tick_us, *lateral_cfg_words(c.lateral),
        c.roll_abort_limit,
    )  # fmt: skip


def _baro_values(b: BaroState) -> tuple[object, ...]:
    if len(b.buf) > MAX_WINDOW:
        raise AbiRangeError(f"baro buffer of {len(b.buf)} readings; the C core holds {MAX_WINDOW}")
    buf = (*b.buf, *(0,) * (MAX_WINDOW - len(b.buf)))
    return (
        b.total, b.zero_sum, b.head, b.count, b.h_abs, b.h_filt, b.zero_n, b.h0, b.alt,
        b.in_range, b.zeroing, b.zeroed, *buf,
    )  # fmt: skip


def pack_state(s: CoreState) -> bytes:
    t, p = s.trigger, s.pd
    return _pack(
        CORE_STATE, "core state", s.ticks, s.trigger_time_us, t.fire_time_us, t.above, t.fired,
        *_baro_values(s.baro), s.fc_state, s.flight_ticks, s.stale_ticks, s.pitch,
        s.pitch_rate, s.acc_x, s.faults, p.alt_prev, p.primed, s.roll, s.roll_rate, s.yaw,
        s.yaw_rate, s.yaw_zero, s.have_sensors,
    )  # fmt: skip


def unpack_baro(v: tuple[object, ...], window: int) -> BaroState:
    """BaroState from the 76 unpacked values of a C b2_baro_state (first ``window`` slots)."""
    total, zsum, head, count, h_abs, h_filt, zero_n, h0, alt, in_r, zeroing, zeroed = v[:12]
    return BaroState(
        tuple(v[12 : 12 + window]), head, count, total, h_abs, h_filt, in_r,  # type: ignore[arg-type]
        zsum, zero_n, zeroing, zeroed, h0, alt,  # type: ignore[arg-type]
    )  # fmt: skip


def unpack_state(data: bytes, window: int) -> CoreState:
    v = CORE_STATE.unpack(data)
    ticks, trig_us, fire_us, above, fired = v[:5]
    baro = unpack_baro(v[5:81], window)
    fc, flight, stale, pitch, rate, acc, faults, alt_prev, primed = v[81:90]
    roll, roll_rate, yaw, yaw_rate, yaw_zero, have = v[90:]
    return CoreState(
        fc, ticks, flight, stale, have, pitch, rate, acc, baro,
        TriggerState(above, fired, fire_us), PdState(alt_prev, primed), faults, trig_us,
        roll, roll_rate, yaw, yaw_rate, yaw_zero,
    )  # fmt: skip


def pack_inputs(i: TickInputs) -> bytes:
    return _pack(
        TICK_INPUTS, "tick inputs", i.time_us, i.pitch, i.pitch_rate, i.acc_x, i.pressure,
        i.roll, i.roll_rate, i.yaw, i.yaw_rate,
        i.sensor_fresh, i.arm_request, i.disarm_request, i.clear_request, i.boot_done,
    )  # fmt: skip


def prearm_tuple(mask: int) -> tuple[int, ...]:
    return tuple(code for code in _PREARM_BITS if mask >> (code - 1) & 1)


def unpack_outputs(data: bytes) -> TickOutputs:
    v = TICK_OUTPUTS.unpack(data)
    (t_ref_ms, trig_us, state, prev, reason, faults, prearm, left, right, thr, ccr_l, ccr_r,
     ccr_t, index, pitch, pitch_ref, alt, alt_ref, e_p, e_a, tail, rot, sat, trig_ms,
     climb) = v[:25]  # fmt: skip
    armed, zeroed, active = v[39:]
    return TickOutputs(
        state, prev, reason, faults, prearm_tuple(prearm), armed, left, right, thr, ccr_l,
        ccr_r, ccr_t, t_ref_ms, index, pitch, pitch_ref, alt, alt_ref, e_p, e_a, tail, rot,
        sat, trig_us, trig_ms, climb, zeroed, **dict(zip(_LATERAL_OUT, v[25:39], strict=True)),
        lateral_active=active,
    )  # fmt: skip
