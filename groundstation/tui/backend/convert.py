"""What the flight computer sends, as the TUI's records: B2_CONTROL and B2_LATERAL as
telemetry samples in SI units, a parameter (with what its component metadata says) as a
:class:`ParamRow`. Pure.
"""

from __future__ import annotations

from groundstation.link.b2_messages import B2Control, B2Lateral
from groundstation.link.param_metadata import ParamMeta
from groundstation.tui.model import FC_STATES, LateralSample, ParamRow, TelemetrySample


def sample_from(msg: B2Control) -> TelemetrySample:
    si = msg.si
    return TelemetrySample(
        t=si.time_boot_s,
        pitch=si.pitch_meas,
        pitch_ref=si.pitch_ref,
        alt=si.alt_meas,
        alt_ref=si.alt_ref,
        tail=si.tail_cmd,
        tail_rot=si.tail_rot_cmd,
        servo_left=si.servo_left,
        servo_right=si.servo_right,
        throttle=si.throttle,
        state=FC_STATES.get(si.state, str(si.state)),
        t_ref=si.t_ref_s,
    )


def lateral_from(msg: B2Lateral) -> LateralSample:
    si = msg.si
    return LateralSample(si.time_boot_s, si.roll_meas, si.roll_ref, si.yaw_meas, si.yaw_ref,
                         si.active)  # fmt: skip


def row_from(name: str, value: float, meta: ParamMeta | None = None) -> ParamRow:
    """A parameter as the flight computer sent it (REAL32, engineering units), with what its
    component metadata says about it."""
    if meta is None:
        return ParamRow(name, float(value))
    return ParamRow(
        name,
        float(value),
        is_int=meta.is_integer,
        minimum=meta.minimum,
        maximum=meta.maximum,
        description=meta.short_desc or meta.long_desc,
        units=meta.units,
        default=meta.default,
        decimals=meta.decimal_places,
        read_only=meta.read_only,
        reboot_required=meta.reboot_required,
    )
