"""Whole seeded HIL flights (``b2gs hil``'s ``fly``: b2fc child process, pty links, lockstep)
with the control core running as Cortex-M4 code: ``b2fc --core arm-checked`` runs every tick
on the ARM core and on the Python core and dies on the first difference, so a flight that
lands proves bit identity on every tick of a real HIL flight (with each toolchain's build);
``--core arm`` flies alone (with the default toolchain: GCC if installed, else zig)."""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import pytest

from firmware_emulator.arm.build import build
from groundstation.hil import reference, refsim
from groundstation.hil.fcproc import FcProcess
from groundstation.hil.flight import FlightConfig, fly, shared_plant
from groundstation.hil.flight_result import FlightResult
from groundstation.telemetry.tlog import read_records
from tests.arm.toolchains import TOOLCHAINS, require

pytestmark = pytest.mark.slow
B2FC = str(Path(sys.executable).with_name("b2fc"))
SUMMARY = re.compile(
    r"core: arm \(Cortex-M4 under Unicorn\), built with ((?:arm-none-eabi-gcc|zig cc) [^,]+), "
    r"(\d+) ticks, instructions per tick max (\d+) "
    r"median (\d+) .*budget at 180 MHz\)(?:, (\d+) ticks checked bit-identical)?"
)


@pytest.fixture(scope="module")
def sim_ref() -> reference.Reference:
    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5), duration_s=1.2)
    return reference.from_bytes(data, "simulated")


def _summary(stdout: list[str]) -> re.Match[str]:
    found = [m for m in map(SUMMARY.search, stdout) if m is not None]
    assert len(found) == 1, stdout
    return found[0]


def _fly(ref: reference.Reference, core: str, log: Path) -> tuple[FlightResult, list[str]]:
    procs: list[FcProcess] = []
    res = fly(ref, FlightConfig(seed=5, b2fc=(B2FC, "--core", core)), log_path=log,
              on_started=procs.append)  # fmt: skip
    return res, procs[0].stdout_lines


@pytest.mark.parametrize("toolchain", TOOLCHAINS)
def test_hil_flight_checked_tick_by_tick_against_the_python_core(
    sim_ref: reference.Reference, tmp_path: Path, toolchain: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    tc = require(toolchain)
    monkeypatch.setenv("B2_ARM_TOOLCHAIN", toolchain)  # b2fc builds (or takes) this one's ELF
    res, stdout = _fly(sim_ref, "arm-checked", tmp_path / "checked.tlog")
    assert res.outcome == "landed" and res.fc_state == "DONE"
    assert res.trigger_s is not None and res.throttle_max == pytest.approx(1.0)
    m = _summary(stdout)
    assert m.group(1) == build(toolchain=tc).compiler  # the summary names the compiler
    ticks, max_insn, median, checked = (int(g) for g in m.groups()[1:])
    assert checked == ticks > 100  # every tick of the flight compared
    assert 0 < median <= max_insn < 1_800_000 // 100  # far inside the 10 ms budget
    assert len(list(read_records(tmp_path / "checked.tlog"))) > 300


def test_hil_flight_on_the_arm_core_alone(sim_ref: reference.Reference, tmp_path: Path) -> None:
    res, stdout = _fly(sim_ref, "arm", tmp_path / "arm.tlog")
    assert res.outcome == "landed" and res.fc_state == "DONE"
    m = _summary(stdout)
    assert m.group(5) is None and int(m.group(2)) > 100


def test_arm_core_flight_gives_the_same_tlog_as_the_python_core(
    sim_ref: reference.Reference, tmp_path: Path
) -> None:
    """Lockstep flights are deterministic (board time is the plant's time_usec), so the
    same seed flown on the Python core and on the ARM core must log the same bytes."""
    py, _ = _fly(sim_ref, "python", tmp_path / "python.tlog")
    arm, stdout = _fly(sim_ref, "arm", tmp_path / "arm.tlog")
    assert py.outcome == arm.outcome == "landed" and py.fc_state == arm.fc_state == "DONE"
    assert int(_summary(stdout).group(2)) > 100  # the ARM core really flew the ticks
    py_bytes = (tmp_path / "python.tlog").read_bytes()
    assert len(py_bytes) > 10_000
    assert (tmp_path / "arm.tlog").read_bytes() == py_bytes


def test_a_banked_turn_checked_tick_by_tick_against_the_python_core(tmp_path: Path) -> None:
    """The turn on the 3D plant with the bank loop, ``--core arm-checked``: every tick of the
    flight (the lateral block, the folds, the heading zeroed at the trigger) bit-identical."""
    from tests.hil.turn_ref import turn_reference  # noqa: PLC0415

    res, stdout = _fly(turn_reference(), "arm-checked", tmp_path / "turn.tlog")
    assert res.fc_state == "DONE" and res.lateral is not None
    # it flew the turn (the 15 deg bound is the nominal flight's, tests/hil/test_turn.py: this
    # perturbed launch, seed 5, ends 15.05 deg short on either core)
    assert res.lateral.final_yaw_deg > 60.0
    ticks, max_insn, _median, checked = (int(g) for g in _summary(stdout).groups()[1:])
    assert checked == ticks > 300
    assert max_insn < 1_800_000 // 100
