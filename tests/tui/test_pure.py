"""The TUI's pure parts: the message log, the notice line's rules, the key gate's order, and
parameter files against pymavlink's own ``mavparm`` (MAVProxy's reader and writer)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pymavlink.mavparm import MAVParmDict
from textual import events

from groundstation.errors import InputError, OutputError
from groundstation.tui import paramfile
from groundstation.tui.keygate import KeyGate
from groundstation.tui.messagelog import MERGE_S, MessageLog, NoticeBoard
from protocols.wire import MavSeverity


def test_the_log_counts_repeats_and_keeps_everything() -> None:
    log = MessageLog()
    for k in range(3):
        log.add(MavSeverity.ERROR, "FC", "PreArm: sensors stale", now=100.0 + k)
    log.add(MavSeverity.INFO, "FC state", "IDLE -> REFERENCE_LOADED", now=104.0)
    log.add(MavSeverity.ERROR, "FC", "PreArm: sensors stale", now=105.0)  # not consecutive
    records = list(log)
    assert [(r.text, r.count) for r in records] == [
        ("PreArm: sensors stale", 3),
        ("IDLE -> REFERENCE_LOADED", 1),
        ("PreArm: sensors stale", 1),
    ]
    assert records[0].last_s == 102.0 and "(x3)" in records[0].line()
    assert [r.text for r in log.tail(5, at_most=MavSeverity.WARNING)] == [
        "PreArm: sensors stale",
        "PreArm: sensors stale",
    ]


def test_a_refusal_quoting_the_statustext_is_one_notice() -> None:
    board = NoticeBoard()
    board.post("FC: PreArm: no valid reference table", MavSeverity.ERROR, 10.0,
               body="PreArm: no valid reference table")  # fmt: skip
    merged = board.post(
        "Arm failed: refused (DENIED): PreArm: no valid reference table; upload one first",
        MavSeverity.ERROR,
        10.4,
    )
    assert merged.text.startswith("Arm failed") and merged.count == 1 and merged.replaced == 0
    again = board.post(merged.text, MavSeverity.ERROR, 11.0)  # the same: counted, not stacked
    assert again.count == 2
    # something else replaces it (and says so); after its lifetime the line is empty
    other = board.post("Link lost", MavSeverity.ERROR, 11.0 + MERGE_S + 1)
    assert other.text == "Link lost" and other.replaced == 1
    assert board.active(other.expires_s - 0.01) is other
    assert board.active(other.expires_s) is None


def key(name: str) -> events.Key:
    return events.Key(name, name if len(name) == 1 else None)


def test_the_gate_holds_keys_until_the_focus_lands_and_keeps_their_order() -> None:
    gate = KeyGate()
    for k in "abc":
        gate.add(key(k))
    # a new context with nothing focused: held
    assert gate.next_key(("screen", "upload"), focused=False) is None
    # the focus landed: the first key, to be delivered after the context settles
    released = gate.next_key(("screen", "upload"), focused=True)
    assert released is not None and released[0].key == "a" and released[1]
    assert gate.next_key(("screen", "upload"), focused=True) is None  # one at a time
    gate.handled()
    second = gate.next_key(("screen", "upload"), focused=True)
    assert second is not None and second[0].key == "b" and not second[1]
    gate.handled()
    # the key before moved the focus to a dialog: the rest waits for it, even a hold timer
    # firing as the context moves (it was set for the old one) ...
    assert gate.next_key(("dialog", ""), focused=False, force=True) is None
    assert gate.next_key(("dialog", ""), focused=False) is None
    # ... until the focus lands there, or the dialog's own hold time is over
    third = gate.next_key(("dialog", ""), focused=False, force=True)
    assert third is not None and third[0].key == "c"
    assert gate.delivered == 3


def test_parm_files_as_mavproxy_writes_and_reads_them(tmp_path: Path) -> None:
    values = {"PD_KP_PITCH": 1.2000000476837158, "SRV_TRIM_L": -25.0, "LAUNCH_ACC": 14.5}
    ours = paramfile.write(tmp_path / "ours.parm", values)
    theirs = MAVParmDict()
    theirs.load(str(ours))  # MAVProxy's `param load` reader
    assert set(theirs) == set(values)
    # 9 significant digits: the REAL32 the flight computer holds reads back the same
    assert all(np.float32(theirs[n]) == np.float32(v) for n, v in values.items())
    # MAVProxy's `param save` (%-16.16s %f), comments and commas, read by ours
    saved = MAVParmDict()
    saved.update(values)
    saved.save(str(tmp_path / "theirs.parm"))
    text = (tmp_path / "theirs.parm").read_text()
    (tmp_path / "theirs.parm").write_text(f"# saved by MAVProxy\n{text}SRV_MAX,2000 # max\n")
    read = paramfile.read(tmp_path / "theirs.parm")
    assert read == pytest.approx({**values, "SRV_MAX": 2000.0}, abs=1e-6)
    # an existing file is refused unless forced
    with pytest.raises(OutputError, match="exists"):
        paramfile.write(ours, values)
    assert paramfile.write(ours, {"A": 1.0}, force=True).read_text() == f"{'A':<16s} 1\n"


def test_params_files_as_qgroundcontrol_writes_them(tmp_path: Path) -> None:
    values = {"PD_KP_PITCH": 1.2000000476837158, "TEL_RATE": 100.0}
    path = paramfile.write(tmp_path / "fc.params", values)
    lines = path.read_text().splitlines()
    assert lines[0] == "# Onboard parameters for Vehicle 1"
    assert "# Vehicle-Id Component-Id Name Value Type" in lines
    assert "1\t1\tPD_KP_PITCH\t1.20000005\t9" in lines and "1\t1\tTEL_RATE\t100\t9" in lines
    assert paramfile.read(path) == pytest.approx(values, rel=1e-8)
    # a QGroundControl file read whatever its name, with its 18-decimal floats
    qgc = tmp_path / "from-qgc.txt"
    qgc.write_text("# Onboard parameters for Vehicle 1\n#\n"
                   "# Vehicle-Id Component-Id Name Value Type\n"
                   "1\t1\tPD_KP_PITCH\t1.200000047683715820\t9\n")  # fmt: skip
    assert paramfile.read(qgc) == {"PD_KP_PITCH": pytest.approx(1.2000000476837158)}
    assert paramfile.diff(values, paramfile.read(qgc)) == [("TEL_RATE", 100.0, None)]


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("PD_KP_PITCH\n", "line 1: expected NAME VALUE"),
        ("PD_KP_PITCH abc\n", "line 1: 'abc' is not a number"),
        ("A 1\nB nan\n", "line 2: 'nan' is not a finite number"),
        ("THIS_NAME_IS_TOO_LONG 1\n", "not a parameter name"),
        ("# nothing\n", "holds no parameters"),
    ],
)
def test_a_bad_parameter_file_names_the_line(tmp_path: Path, text: str, why: str) -> None:
    path = tmp_path / "bad.parm"
    path.write_text(text)
    with pytest.raises(InputError, match=why):
        paramfile.read(path)
