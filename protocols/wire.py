"""Every wire fact of the B2 system, once: states, faults, commands, results, ids, paths.

Values come from the XML they are defined in and are checked against it by
``tests/protocols/test_wire.py`` (the dialect's own enums against ``b2.xml``, the standard
ones against pymavlink's ``common.xml``/``standard.xml``). Nothing else in the packages
writes these numbers: import the enum. The FTP wire format (opcodes, NAK codes, payload)
is in :mod:`protocols.ftp`.
"""

from __future__ import annotations

import enum


class FcState(enum.IntEnum):
    """``B2_FC_STATE`` (b2.xml): the flight computer's state machine."""

    BOOT = 0
    IDLE = 1
    REFERENCE_LOADED = 2
    ARMED = 3
    FLYING = 4
    DONE = 5
    ABORT = 6

    @property
    def armed(self) -> bool:
        """ARMED or FLYING: the motor may run."""
        return self in (FcState.ARMED, FcState.FLYING)

    @classmethod
    def name_of(cls, value: int) -> str:
        """The state's name, or ``state N`` for a value this build does not know."""
        try:
            return cls(value).name
        except ValueError:
            return f"state {value}"


class Fault(enum.IntFlag):
    """``B2_FAULT`` (b2.xml): latched fault flags of ``B2_FC_STATUS.faults``."""

    PITCH_LIMIT = 1
    SENSOR_TIMEOUT = 2
    UART_OVERRUN = 4
    TX_DROP = 8
    DISARMED_IN_FLIGHT = 16
    FLASH = 32
    ROLL_LIMIT = 64

    @classmethod
    def describe(cls, bits: int) -> str:
        """``"PITCH_LIMIT|TX_DROP"`` (unknown bits as hex), ``"none"`` for 0."""
        if bits == 0:
            return "none"
        names = [f.name for f in cls if bits & f.value and f.name]
        unknown = bits & ~sum(f.value for f in cls)
        if unknown:
            names.append(f"0x{unknown:x}")
        return "|".join(names)


class B2Command(enum.IntEnum):
    """The dialect's ``MAV_CMD`` entries (b2.xml)."""

    ACTIVATE_REFERENCE = 45300
    CLEAR_FAULTS = 45301


class MavCmd(enum.IntEnum):
    """The standard ``MAV_CMD`` entries the flight computer implements (common.xml)."""

    PREFLIGHT_REBOOT_SHUTDOWN = 246
    COMPONENT_ARM_DISARM = 400
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512
    REQUEST_AUTOPILOT_CAPABILITIES = 520


class MavResult(enum.IntEnum):
    """``MAV_RESULT`` (common.xml)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    COMMAND_LONG_ONLY = 7
    COMMAND_INT_ONLY = 8


class MavSeverity(enum.IntEnum):
    """``MAV_SEVERITY`` (common.xml), for STATUSTEXT."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class MavParamType(enum.IntEnum):
    """``MAV_PARAM_TYPE`` (common.xml): the ``param_type`` of PARAM_VALUE / PARAM_SET."""

    UINT8 = 1
    INT8 = 2
    UINT16 = 3
    INT16 = 4
    UINT32 = 5
    INT32 = 6
    UINT64 = 7
    INT64 = 8
    REAL32 = 9
    REAL64 = 10


class MavParamError(enum.IntEnum):
    """``MAV_PARAM_ERROR`` (common.xml, work in progress there): PARAM_ERROR's ``error``."""

    DOES_NOT_EXIST = 1
    VALUE_OUT_OF_RANGE = 2
    PERMISSION_DENIED = 3
    COMPONENT_NOT_FOUND = 4
    READ_ONLY = 5


class MavProtocolCapability(enum.IntFlag):
    """The ``MAV_PROTOCOL_CAPABILITY`` bits (standard.xml) the flight computer declares in
    AUTOPILOT_VERSION, and the ones it must not (checked by its tests)."""

    COMMAND_INT = 8
    PARAM_ENCODE_BYTEWISE = 16
    FTP = 32
    MAVLINK2 = 8192
    PARAM_ENCODE_C_CAST = 131072


class MavType(enum.IntEnum):
    """``MAV_TYPE`` (minimal.xml): what the vehicle is."""

    FLAPPING_WING = 16


class MavAutopilot(enum.IntEnum):
    """``MAV_AUTOPILOT`` (minimal.xml): which flight stack's conventions apply."""

    GENERIC = 0


class MavModeFlag(enum.IntFlag):
    """``MAV_MODE_FLAG`` (minimal.xml): HEARTBEAT's ``base_mode`` bits."""

    CUSTOM_MODE_ENABLED = 1
    HIL_ENABLED = 32
    SAFETY_ARMED = 128


class MavState(enum.IntEnum):
    """``MAV_STATE`` (minimal.xml): HEARTBEAT's ``system_status``."""

    BOOT = 1
    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5


class FirmwareVersionType(enum.IntEnum):
    """``FIRMWARE_VERSION_TYPE`` (standard.xml): the low byte of ``flight_sw_version``."""

    DEV = 0
    ALPHA = 64
    BETA = 128
    RC = 192
    OFFICIAL = 255


# --- ids (docs/architecture.md) -------------------------------------------------------------
#: The flight computer: system 1, ``MAV_COMP_ID_AUTOPILOT1``.
FC_SYSID = 1
FC_COMPID = 1
#: The ground station: system 255, ``MAV_COMP_ID_MISSIONPLANNER``.
GCS_SYSID = 255
GCS_COMPID = 190
#: The HIL plant simulator on the point-to-point HIL link (fixed, arbitrary).
PLANT_COMPID = 26

# --- the flight computer's file system (MAVLink FTP paths) -----------------------------------
#: The only writable directory.
REF_DIR = "/ref"
#: Where an upload is written before activation.
STAGED_PATH = "/ref/staged.b2r"
#: The active reference table; changed only by activation, never by FTP.
ACTIVE_PATH = "/ref/active.b2r"
#: The on-board flight logs, one ``.b2l`` file per flight (``protocols.flightlog``); read
#: by FTP, written only by the flight computer.
LOG_DIR = "/log"
#: The signing key: never readable over FTP.
SIGNING_PATH = "/signing.bin"
#: The flight computer's reference store (the RAM copy of the active table, and the bound of
#: a staged one), bytes: the largest ``.b2r`` it accepts. The ground refuses a larger table
#: before sending a byte; the firmware's RAM budget (``firmware_emulator.board``) reserves it.
REF_STORE_BYTES = 64 * 1024
#: Component metadata, read-only: the general file (at a well-known path, see
#: docs/firmware.md) names the parameter file by its ``mftp://`` URI.
METADATA_GENERAL_PATH = "/component_metadata/general.json.xz"
METADATA_PARAMETERS_PATH = "/component_metadata/parameters.json.xz"
#: ``COMP_METADATA_TYPE_PARAMETER`` of upstream common.xml (the enum is not in the common.xml
#: this project builds against, so no test can check it against the XML here).
COMP_METADATA_TYPE_PARAMETER = 1
