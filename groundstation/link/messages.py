"""Wire messages as frozen dataclasses: the link boundary (MAVSDK's ``translate_from_rpc``).

Every MAVLink message of common.xml the project uses has one dataclass here, with the
pymavlink field names; the project's own B2 messages are in
:mod:`groundstation.link.b2_messages`, and anything else decoded becomes
:class:`OtherMessage`. :mod:`groundstation.link.translate` converts between these and
pymavlink objects; nothing outside ``groundstation/link`` and ``groundstation/telemetry`` sees
a pymavlink object.

Conversions at this boundary: ``char[]`` fields become ``str``; ``uint8_t[]`` payloads
(FTP, signing key) become ``bytes``; other arrays become tuples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar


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
class OtherMessage(Message):
    """A message of the dialect that has no dataclass of its own (fields by name)."""

    name: str
    msgid: int
    values: tuple[tuple[str, Any], ...]

    def get(self, field: str) -> Any:
        return dict(self.values)[field]
