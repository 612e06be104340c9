"""Wire messages as frozen dataclasses: the link boundary (MAVSDK's ``translate_from_rpc``).

Every MAVLink message the project uses has one dataclass here, with the pymavlink field
names. :func:`from_mavlink` turns a decoded pymavlink message into one of them (anything
else becomes :class:`OtherMessage`); :func:`to_mavlink` is the way back, used only by
:mod:`groundstation.link.codec`. Nothing outside ``groundstation/link`` and
``groundstation/telemetry`` sees a pymavlink object.

Conversions at this boundary: ``char[]`` fields become ``str``; ``uint8_t[]`` payloads
(FTP, signing key) become ``bytes``; other arrays become tuples. B2_CONTROL keeps the raw
Q16.16 integers the firmware sent and offers them in SI units through :attr:`B2Control.si`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

from protocols.scales import B2_CONTROL_Q, B2_LATERAL_Q, from_q


@dataclass(frozen=True, slots=True)
class Message:
    """Base of the wire dataclasses; ``NAME`` is the MAVLink message name."""

    NAME: ClassVar[str] = ""


@dataclass(frozen=True, slots=True)
class Heartbeat(Message):
    NAME: ClassVar[str] = "HEARTBEAT"
    type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    mavlink_version: int = 3


@dataclass(frozen=True, slots=True)
class StatusText(Message):
    NAME: ClassVar[str] = "STATUSTEXT"
    severity: int
    text: str
    id: int = 0
    chunk_seq: int = 0


@dataclass(frozen=True, slots=True)
class ParamValue(Message):
    """A parameter's value; ``param_value`` is the number itself for every ``param_type``
    (the C-cast encoding the flight computer declares; it sends REAL32 only)."""

    NAME: ClassVar[str] = "PARAM_VALUE"
    param_id: str
    param_value: float
    param_type: int
    param_count: int
    param_index: int


@dataclass(frozen=True, slots=True)
class ParamError(Message):
    """PARAM_ERROR (work in progress in common.xml): why a read or set was refused."""

    NAME: ClassVar[str] = "PARAM_ERROR"
    target_system: int
    target_component: int
    param_id: str
    param_index: int
    error: int


@dataclass(frozen=True, slots=True)
class ParamRequestList(Message):
    NAME: ClassVar[str] = "PARAM_REQUEST_LIST"
    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True)
class ParamRequestRead(Message):
    NAME: ClassVar[str] = "PARAM_REQUEST_READ"
    target_system: int
    target_component: int
    param_id: str
    param_index: int


@dataclass(frozen=True, slots=True)
class ParamSet(Message):
    NAME: ClassVar[str] = "PARAM_SET"
    target_system: int
    target_component: int
    param_id: str
    param_value: float
    param_type: int


@dataclass(frozen=True, slots=True)
class CommandLong(Message):
    NAME: ClassVar[str] = "COMMAND_LONG"
    target_system: int
    target_component: int
    command: int
    confirmation: int = 0
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    param5: float = 0.0
    param6: float = 0.0
    param7: float = 0.0


@dataclass(frozen=True, slots=True)
class CommandAck(Message):
    NAME: ClassVar[str] = "COMMAND_ACK"
    command: int
    result: int
    progress: int = 0
    result_param2: int = 0
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True)
class FileTransferProtocol(Message):
    NAME: ClassVar[str] = "FILE_TRANSFER_PROTOCOL"
    target_network: int
    target_system: int
    target_component: int
    payload: bytes  # up to 251 bytes; see groundstation.link.ftp for its layout


@dataclass(frozen=True, slots=True)
class SetupSigning(Message):
    NAME: ClassVar[str] = "SETUP_SIGNING"
    target_system: int
    target_component: int
    secret_key: bytes = b""
    initial_timestamp: int = 0

    def __repr__(self) -> str:  # never show the key
        return (
            f"SetupSigning(target_system={self.target_system}, "
            f"target_component={self.target_component}, secret_key=<hidden>, "
            f"initial_timestamp={self.initial_timestamp})"
        )


@dataclass(frozen=True, slots=True)
class Attitude(Message):
    NAME: ClassVar[str] = "ATTITUDE"
    time_boot_ms: int
    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float


@dataclass(frozen=True, slots=True)
class ScaledPressure(Message):
    NAME: ClassVar[str] = "SCALED_PRESSURE"
    time_boot_ms: int
    press_abs: float
    press_diff: float
    temperature: int
    temperature_press_diff: int = 0


@dataclass(frozen=True, slots=True)
class ServoOutputRaw(Message):
    NAME: ClassVar[str] = "SERVO_OUTPUT_RAW"
    time_usec: int
    port: int
    servo: tuple[int, ...]  # servo1_raw .. servo16_raw


@dataclass(frozen=True, slots=True)
class HilSensor(Message):
    NAME: ClassVar[str] = "HIL_SENSOR"
    time_usec: int
    xacc: float
    yacc: float
    zacc: float
    xgyro: float
    ygyro: float
    zgyro: float
    xmag: float
    ymag: float
    zmag: float
    abs_pressure: float
    diff_pressure: float
    pressure_alt: float
    temperature: float
    fields_updated: int
    id: int = 0


@dataclass(frozen=True, slots=True)
class HilStateQuaternion(Message):
    NAME: ClassVar[str] = "HIL_STATE_QUATERNION"
    time_usec: int
    attitude_quaternion: tuple[float, ...]
    rollspeed: float
    pitchspeed: float
    yawspeed: float
    lat: int = 0
    lon: int = 0
    alt: int = 0
    vx: int = 0
    vy: int = 0
    vz: int = 0
    ind_airspeed: int = 0
    true_airspeed: int = 0
    xacc: int = 0
    yacc: int = 0
    zacc: int = 0


@dataclass(frozen=True, slots=True)
class HilActuatorControls(Message):
    NAME: ClassVar[str] = "HIL_ACTUATOR_CONTROLS"
    time_usec: int
    controls: tuple[float, ...]
    mode: int
    flags: int


@dataclass(frozen=True, slots=True)
class B2FcStatus(Message):
    NAME: ClassVar[str] = "B2_FC_STATUS"
    time_boot_ms: int
    ref_id: int  # identity of the active table (protocols.b2r.identity), 0: none
    trigger_time_ms: int
    faults: int
    tx_dropped: int
    uart_overruns: int
    rx_bad_crc: int
    rx_bad_signature: int
    rx_dropped_bytes: int
    state: int
    signing: int


@dataclass(frozen=True, slots=True)
class B2ControlSI:
    """B2_CONTROL in SI units: seconds, rad, m; pulses stay in microseconds."""

    time_boot_s: float
    t_ref_s: float
    ref_index: int
    pitch_meas: float
    pitch_ref: float
    alt_meas: float
    alt_ref: float
    pitch_err: float
    alt_err: float
    tail_cmd: float
    tail_rot_cmd: float
    servo_left: int
    servo_right: int
    throttle: int
    state: int
    saturated: bool


@dataclass(frozen=True, slots=True)
class B2Control(Message):
    """B2_CONTROL as sent: Q16.16 raw integers (see ``protocols.scales.B2_CONTROL_Q``)."""

    NAME: ClassVar[str] = "B2_CONTROL"
    time_boot_ms: int
    t_ref_ms: int
    ref_index: int
    pitch_meas: int
    pitch_ref: int
    alt_meas: int
    alt_ref: int
    pitch_err: int
    alt_err: int
    tail_cmd: int
    tail_rot_cmd: int
    servo_left: int
    servo_right: int
    throttle: int
    state: int
    saturated: int

    @property
    def si(self) -> B2ControlSI:
        q = {name: from_q(getattr(self, name), fmt) for name, fmt in B2_CONTROL_Q.items()}
        return B2ControlSI(
            time_boot_s=self.time_boot_ms / 1000.0,
            t_ref_s=self.t_ref_ms / 1000.0,
            ref_index=self.ref_index,
            servo_left=self.servo_left,
            servo_right=self.servo_right,
            throttle=self.throttle,
            state=self.state,
            saturated=bool(self.saturated),
            **q,
        )


@dataclass(frozen=True, slots=True)
class B2LateralSI:
    """B2_LATERAL in SI units: seconds, rad, rad/s, m; pulses stay in microseconds."""

    time_boot_s: float
    roll_meas: float
    roll_ref: float
    yaw_meas: float
    yaw_rel: float
    yaw_ref: float
    roll_err: float
    yaw_err: float
    bank_cmd: float
    roll_rate: float
    fold_r_cmd: float
    fold_l_cmd: float
    servo_fold_r: int
    servo_fold_l: int
    state: int
    active: bool


@dataclass(frozen=True, slots=True)
class B2Lateral(Message):
    """B2_LATERAL as sent (the bank loop, 10 Hz): Q16.16 raw integers
    (``protocols.scales.B2_LATERAL_Q``)."""

    NAME: ClassVar[str] = "B2_LATERAL"
    time_boot_ms: int
    roll_meas: int
    roll_ref: int
    yaw_meas: int
    yaw_rel: int
    yaw_ref: int
    roll_err: int
    yaw_err: int
    bank_cmd: int
    roll_rate: int
    fold_r_cmd: int
    fold_l_cmd: int
    servo_fold_r: int
    servo_fold_l: int
    state: int
    active: int

    @property
    def si(self) -> B2LateralSI:
        q = {name: from_q(getattr(self, name), fmt) for name, fmt in B2_LATERAL_Q.items()}
        return B2LateralSI(
            time_boot_s=self.time_boot_ms / 1000.0,
            servo_fold_r=self.servo_fold_r,
            servo_fold_l=self.servo_fold_l,
            state=self.state,
            active=bool(self.active),
            **q,
        )


@dataclass(frozen=True, slots=True)
class OtherMessage(Message):
    """A message of the dialect that has no dataclass of its own (fields by name)."""

    name: str
    msgid: int
    values: tuple[tuple[str, Any], ...]

    def get(self, field: str) -> Any:
        return dict(self.values)[field]


MESSAGE_TYPES: tuple[type[Message], ...] = (
    Heartbeat,
    StatusText,
    ParamValue,
    ParamError,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    CommandLong,
    CommandAck,
    FileTransferProtocol,
    SetupSigning,
    Attitude,
    ScaledPressure,
    ServoOutputRaw,
    HilSensor,
    HilStateQuaternion,
    HilActuatorControls,
    B2FcStatus,
    B2Control,
    B2Lateral,
)
BY_NAME: dict[str, type[Message]] = {t.NAME: t for t in MESSAGE_TYPES}
_BYTES_FIELDS = {"payload", "secret_key"}
_SERVO_FIELDS = tuple(f"servo{i}_raw" for i in range(1, 17))


def _wire_value(name: str, value: Any) -> Any:
    if isinstance(value, bytes | bytearray):
        if name in _BYTES_FIELDS:
            return bytes(value)
        return bytes(value).decode("utf-8", errors="replace")
    if isinstance(value, list):
        return bytes(value) if name in _BYTES_FIELDS else tuple(value)
    return value


def from_mavlink(msg: Any) -> Message:
    """A decoded pymavlink message as its dataclass (unknown types: :class:`OtherMessage`)."""
    name = msg.get_type()
    values = {f: _wire_value(f, getattr(msg, f)) for f in msg.get_fieldnames()}
    cls = BY_NAME.get(name)
    if cls is None:
        return OtherMessage(name=name, msgid=msg.get_msgId(), values=tuple(values.items()))
    if cls is ServoOutputRaw:
        servo = tuple(values.pop(f) for f in _SERVO_FIELDS)
        return ServoOutputRaw(time_usec=values["time_usec"], port=values["port"], servo=servo)
    return cls(**values)


def mavlink_fields(message: Message) -> dict[str, Any]:
    """The pymavlink constructor arguments of a dataclass message."""
    if isinstance(message, ServoOutputRaw):
        servo = tuple(message.servo) + (0,) * (16 - len(message.servo))
        out: dict[str, Any] = {"time_usec": message.time_usec, "port": message.port}
        out.update(zip(_SERVO_FIELDS, servo, strict=True))
        return out
    if isinstance(message, OtherMessage):
        return dict(message.values)
    out = {}
    for f in fields(message):
        value = getattr(message, f.name)
        if f.name in _BYTES_FIELDS:
            value = list(value)
        elif isinstance(value, str):
            value = value.encode("utf-8")
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def to_mavlink(module: Any, message: Message) -> Any:
    """Build the pymavlink message object of a dataclass with the dialect ``module``."""
    name = message.name if isinstance(message, OtherMessage) else message.NAME
    cls = getattr(module, f"MAVLink_{name.lower()}_message")
    kwargs = mavlink_fields(message)
    if isinstance(message, FileTransferProtocol):
        kwargs["payload"] = list(message.payload.ljust(251, b"\0"))
    elif isinstance(message, SetupSigning):
        kwargs["secret_key"] = list(message.secret_key.ljust(32, b"\0"))
    elif isinstance(message, HilActuatorControls):
        kwargs["controls"] = list(message.controls) + [0.0] * (16 - len(message.controls))
    return cls(**kwargs)
