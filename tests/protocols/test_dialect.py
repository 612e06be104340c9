"""The B2 dialect: ids outside every bundled dialect, bindings generated (not committed)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from protocols import dialect

REPO = Path(__file__).resolve().parents[2]


def _ids_in(xml_text: str) -> tuple[set[int], set[int]]:
    msgs = {int(m) for m in re.findall(r'<message id="(\d+)"', xml_text)}
    cmd_block = re.search(r'<enum name="MAV_CMD".*?</enum>', xml_text, re.S)
    cmds = (
        {int(v) for v in re.findall(r'value="(\d+)"', cmd_block.group(0))} if cmd_block else set()
    )
    return msgs, cmds


def _bundled_ids() -> tuple[set[int], set[int]]:
    """Every message and MAV_CMD id of pymavlink's all.xml and of the files it includes."""
    xml_dir = dialect.pymavlink_xml_dir()
    msgs: set[int] = set()
    cmds: set[int] = set()
    todo, seen = ["all.xml"], set()
    while todo:
        name = todo.pop()
        if name in seen or not (xml_dir / name).exists():
            continue
        seen.add(name)
        text = (xml_dir / name).read_text(encoding="utf-8")
        m, c = _ids_in(text)
        msgs |= m
        cmds |= c
        todo.extend(re.findall(r"<include>([^<]+)</include>", text))
    assert "common.xml" in seen and len(seen) > 5  # all.xml really was read through
    return msgs, cmds


def _own_ids() -> tuple[set[int], set[int]]:
    return _ids_in(dialect.XML_PATH.read_text(encoding="utf-8"))


def test_custom_ids_are_in_our_ranges() -> None:
    msgs, cmds = _own_ids()
    assert msgs == {52500, 52501, 52502}  # B2_FC_STATUS, B2_CONTROL, B2_LATERAL
    assert cmds and all(c in dialect.COMMAND_ID_RANGE for c in cmds)
    assert all(m in dialect.MESSAGE_ID_RANGE for m in msgs)
    assert all(52500 <= m <= 52599 for m in msgs)  # the range the issue reserves


def test_no_bundled_dialect_uses_our_ids() -> None:
    bundled_msgs, bundled_cmds = _bundled_ids()
    clash_msgs = bundled_msgs & set(dialect.MESSAGE_ID_RANGE)
    clash_cmds = bundled_cmds & set(dialect.COMMAND_ID_RANGE)
    assert not clash_msgs, f"message ids {sorted(clash_msgs)} are used by pymavlink dialects"
    assert not clash_cmds, f"MAV_CMD ids {sorted(clash_cmds)} are used by pymavlink dialects"


def test_bindings_generated_for_mavlink2_with_our_messages() -> None:
    mav = dialect.load()
    assert mav.MAVLINK_MSG_ID_B2_CONTROL == 52501
    assert mav.MAVLINK_MSG_ID_B2_FC_STATUS == 52500
    assert mav.MAVLINK_MSG_ID_B2_LATERAL == 52502
    assert mav.MAV_CMD_B2_ACTIVATE_REFERENCE == 45300
    assert mav.PROTOCOL_MARKER_V2 == 0xFD
    link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = link.b2_fc_status_encode(1, 2, 3, 4, 5, 6, 7, 8, 9, 4, 1).pack(link)
    assert frame[0] == 0xFD  # MAVLink 2 framing, chosen explicitly
    decoded = mav.MAVLink(None).parse_buffer(frame)
    assert decoded is not None and decoded[0].state == 4 and decoded[0].ref_id == 2


def test_bindings_cache_is_keyed_by_xml_hash(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("B2GS_CACHE_DIR", str(tmp_path))
    path = dialect.generated_path()
    assert path.parent.name == dialect.dialect_hash()
    assert path.is_relative_to(tmp_path)
    assert "class MAVLink_b2_control_message" in path.read_text(encoding="utf-8")


def test_generated_code_is_not_committed() -> None:
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    generated = [
        p for p in tracked if p.endswith(".py") and "Generated from" in (REPO / p).read_text()[:400]
    ]
    assert generated == []
    assert not any(p.endswith("common.xml") for p in tracked)
