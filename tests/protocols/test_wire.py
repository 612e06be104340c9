"""Every wire enum in ``protocols/`` agrees with the XML it comes from.

The reference is the XML itself, parsed here with ElementTree: ``b2.xml`` for the
dialect's enums, pymavlink's bundled ``common.xml``/``standard.xml``/``minimal.xml`` for
the standard ones. An enum member the XML does not have, or a value it gives otherwise,
fails; so does a dialect entry the enum lacks.
"""

from __future__ import annotations

import enum
import xml.etree.ElementTree as ET
from functools import cache

import pytest

from protocols import ftp, wire
from protocols.dialect import XML_PATH, pymavlink_xml_dir


@cache
def _entries(enum_name: str) -> dict[str, int]:
    files = [XML_PATH] + [
        pymavlink_xml_dir() / n for n in ("common.xml", "standard.xml", "minimal.xml")
    ]
    found: dict[str, int] = {}
    for path in files:
        for node in ET.parse(path).getroot().iter("enum"):
            if node.get("name") != enum_name:
                continue
            for entry in node.iter("entry"):
                found[entry.get("name", "")] = int(entry.get("value", "-1"))
    return found


# (python enum, XML enum name, prefix of the XML entry names, whether the enum must be whole)
CASES: list[tuple[type[enum.Enum], str, str, bool]] = [
    (wire.FcState, "B2_FC_STATE", "B2_FC_STATE_", True),
    (wire.Fault, "B2_FAULT", "B2_FAULT_", True),
    (wire.B2Command, "MAV_CMD", "MAV_CMD_B2_", False),
    (wire.MavCmd, "MAV_CMD", "MAV_CMD_", False),
    (wire.MavResult, "MAV_RESULT", "MAV_RESULT_", False),
    (wire.MavSeverity, "MAV_SEVERITY", "MAV_SEVERITY_", True),
    (wire.MavParamType, "MAV_PARAM_TYPE", "MAV_PARAM_TYPE_", True),
    (wire.MavParamError, "MAV_PARAM_ERROR", "MAV_PARAM_ERROR_", False),
    (wire.MavProtocolCapability, "MAV_PROTOCOL_CAPABILITY", "MAV_PROTOCOL_CAPABILITY_", False),
    (wire.MavType, "MAV_TYPE", "MAV_TYPE_", False),
    (wire.MavAutopilot, "MAV_AUTOPILOT", "MAV_AUTOPILOT_", False),
    (wire.MavModeFlag, "MAV_MODE_FLAG", "MAV_MODE_FLAG_", False),
    (wire.MavState, "MAV_STATE", "MAV_STATE_", False),
    (wire.FirmwareVersionType, "FIRMWARE_VERSION_TYPE", "FIRMWARE_VERSION_TYPE_", True),
]


@pytest.mark.parametrize(
    ("py", "xml_name", "prefix", "whole"), CASES, ids=lambda c: getattr(c, "__name__", None)
)
def test_enum_matches_xml(py: type[enum.Enum], xml_name: str, prefix: str, whole: bool) -> None:
    xml = _entries(xml_name)
    assert xml, f"{xml_name} not found in the XML"
    for member in py:
        key = prefix + member.name
        assert key in xml, f"{py.__name__}.{member.name}: no {key} in the XML"
        assert xml[key] == member.value, (
            f"{py.__name__}.{member.name} = {member.value}, XML {xml[key]}"
        )
    if whole:
        ours = {prefix + m.name for m in py}
        theirs = {k for k in xml if k.startswith(prefix)}
        assert theirs == ours, f"{py.__name__} lacks {sorted(theirs - ours)}"


# the XML spells the FTP names without underscores (OPENFILERO, FAILERRNO, CALCFILECRC)
FTP_SPELLED = {"RESET_SESSIONS": "RESETSESSION", "CALC_FILE_CRC32": "CALCFILECRC"}


@pytest.mark.parametrize(
    ("py", "xml_name"), [(ftp.FtpOpcode, "MAV_FTP_OPCODE"), (ftp.FtpError, "MAV_FTP_ERR")]
)
def test_ftp_enums_match_xml(py: type[enum.IntEnum], xml_name: str) -> None:
    xml = {k.removeprefix(xml_name + "_"): v for k, v in _entries(xml_name).items()}
    ours = {FTP_SPELLED.get(m.name, m.name.replace("_", "")): m.value for m in py}
    assert ours == xml


def test_fault_describe_names_every_bit() -> None:
    assert wire.Fault.describe(0) == "none"
    assert wire.Fault.describe(0x01) == "PITCH_LIMIT"
    assert wire.Fault.describe(0x21) == "PITCH_LIMIT|FLASH"
    assert wire.Fault.describe(0x101) == "PITCH_LIMIT|0x100"


def test_state_names_and_armed() -> None:
    assert wire.FcState.name_of(4) == "FLYING"
    assert wire.FcState.name_of(99) == "state 99"
    assert [s.name for s in wire.FcState if s.armed] == ["ARMED", "FLYING"]
