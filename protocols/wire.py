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
