"""Board pieces in-process: RAM budget, PWM timers, flash confinement, lockstep timebase."""

from __future__ import annotations

from pathlib import Path

import pytest

from firmware_emulator.board import RAM_BUDGET, REF_STORE_BYTES, SRAM_BYTES
from firmware_emulator.board.clock import HilTimebase
from firmware_emulator.board.flash import FlashPathError, FlashStore
from firmware_emulator.board.pwm import PwmOutputs
from protocols import b2r


def test_ram_budget_fits_192_kib_and_holds_a_2000_x_6_reference() -> None:
    assert SRAM_BYTES == 196_608
    assert sum(RAM_BUDGET.values()) == SRAM_BYTES
    assert all(v >= 0 for v in RAM_BUDGET.values())
    cols = {name: [0.0] * 2000 for name in ("time", "pitch", "alt", "tail", "throttle", "climb")}
    size = len(b2r.encode(b2r.from_columns(cols, 10_000)))
    assert 48_000 < size <= REF_STORE_BYTES


def test_pwm_ccr_is_pulse_width_in_us() -> None:
    pwm = PwmOutputs()
    assert pwm.tim3.period_us == 20_000  # 50 Hz frame
    assert pwm.tim4.period_us == 20_000  # the fold servos' timer, same frame
    pwm.write_ccr(1100, 1900, 2000, 1400, 1700)
    assert pwm.pulses() == (1100, 1900, 2000, 1400, 1700)
    pwm.write_ccr(25_000, 0, 1000, 2000, 2000)  # CCR > ARR: high the whole period
    assert pwm.pulses()[0] == 20_000


@pytest.mark.parametrize("path", ["../x", "/ref/../../x", "ref/../../etc/passwd", "a\0b"])
def test_flash_paths_cannot_leave_the_root(tmp_path: Path, path: str) -> None:
    flash = FlashStore(tmp_path / "flash")
    with pytest.raises(FlashPathError):
        flash.resolve(path)


def test_flash_symlink_out_is_refused(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path / "flash")
    (flash.root / "ref" / "out").symlink_to(tmp_path)
    with pytest.raises(FlashPathError):
        flash.resolve("/ref/out/secret")


def test_flash_atomic_write_replaces_whole_file(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path / "flash")
    flash.write_atomic("/params.bin", b"old")
    flash.write_atomic("/params.bin", b"new contents")
    assert flash.read("/params.bin") == b"new contents"
    assert [p.name for p in flash.root.iterdir() if p.name.startswith(".")] == []


def test_lockstep_timebase_is_the_plants_time_and_monotonic() -> None:
    tb = HilTimebase()
    assert not tb.active
    # the board clock stood still until the first pair: board time becomes time_usec
    assert tb.on_pair(5_000_000, board_now=1_100) == 5_000_000 and tb.active
    assert tb.on_pair(5_010_000, board_now=5_000_500) == 5_010_000
    # the plant's clock went back (a new run): continue from board time, never go back
    assert tb.on_pair(10_000, board_now=5_010_500) == 5_010_500
    assert tb.rebases == 1
    assert tb.on_pair(20_000, board_now=5_011_000) == 5_020_500  # same offset from then on
    # a first pair stamped before the bytes carrying it completed is not a rebase
    tb2 = HilTimebase()
    assert tb2.on_pair(0, board_now=1_100) == 1_100 and tb2.rebases == 0
