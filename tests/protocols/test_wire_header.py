"""The C core's generated ``b2_wire.h`` holds the numbers of ``b2.xml`` (read here directly)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from firmware_emulator.arm.build import SRC_DIR
from protocols.dialect import XML_PATH
from protocols.wire_header import wire_header


def _xml(enum_name: str, prefix: str) -> dict[str, int]:
    root = ET.parse(XML_PATH).getroot()
    node = next(n for n in root.iter("enum") if n.get("name") == enum_name)
    return {
        e.get("name", "").removeprefix(prefix): int(e.get("value", "-1"))
        for e in node.iter("entry")
    }


def test_the_header_carries_every_state_and_fault_of_the_dialect() -> None:
    text = wire_header()
    enum_body = re.search(r"enum \{(.*?)\};", text, re.DOTALL)
    assert enum_body is not None
    states = {m[1]: int(m[2]) for m in re.finditer(r"B2_(\w+) = (\d+)", enum_body.group(1))}
    faults = {m[1]: int(m[2]) for m in re.finditer(r"#define B2_FAULT_(\w+) (\d+)", text)}
    assert states == _xml("B2_FC_STATE", "B2_FC_STATE_")
    assert faults == _xml("B2_FAULT", "B2_FAULT_")


def test_the_c_sources_take_states_and_faults_from_the_header_only() -> None:
    header = (SRC_DIR / "b2core.h").read_text()
    assert '#include "b2_wire.h"' in header
    for path in SRC_DIR.iterdir():
        if path.suffix in (".c", ".h"):
            src = path.read_text()
            assert not re.search(r"#define B2_FAULT_\w+ \d", src), path.name
            assert not re.search(r"B2_ABORT\s*=", src), path.name
