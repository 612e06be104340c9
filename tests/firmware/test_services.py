"""Services in-process: FTP retry rule, command retries, params table, telemetry budget."""

from __future__ import annotations

import struct
from pathlib import Path
from types import MappingProxyType
from typing import Any

import pytest

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.core import CoreConfig
from firmware_emulator.mavlink import Dialect, Frame
from firmware_emulator.services.commands import CommandService
from firmware_emulator.services.params import (
    PARAMS,
    ParamTable,
    config_from,
    decode_bytewise,
    encode_bytewise,
)
from firmware_emulator.services.telemetry import TelemetryScheduler


class _Target:
    def __init__(self) -> None:
        self.activations = 0
        self.clears = 0
        self.arms: list[bool] = []

    def fc_state(self) -> int:
        return 2

    def request_arm(self, arm: bool) -> None:
        self.arms.append(arm)

    def request_clear(self) -> None:
        self.clears += 1

    def activate_reference(self, crc32: int) -> str | None:
        self.activations += 1
        return None

    def schedule_reboot(self) -> None:
        raise AssertionError("not expected")

    def set_message_interval(self, msgid: int, interval_us: int) -> bool:
        return True

    def request_message(self, msgid: int) -> bool:
        return True


def _cmd(command: int, *params: float, confirmation: int = 0) -> Frame:
    p = [*params, *([0.0] * (7 - len(params)))]
    fields: dict[str, Any] = {f"param{i + 1}": v for i, v in enumerate(p)}
    fields.update(command=command, confirmation=confirmation, target_system=1, target_component=1)
    return Frame(76, "COMMAND_LONG", 255, 190, 0, MappingProxyType(fields), False, None, None, b"")


def test_command_retry_is_idempotent() -> None:
    t = _Target()
    svc = CommandService(t)
    first = svc.handle(_cmd(45300, 0x1234, 0x5678))
    again = svc.handle(_cmd(45300, 0x1234, 0x5678, confirmation=1))
    assert first == again and t.activations == 1
    assert svc.counters.retries_answered == 1
    # a new command (confirmation 0) is acted on again
    svc.handle(_cmd(45300, 0x1234, 0x5678))
    assert t.activations == 2


def test_arm_ack_waits_for_the_tick_and_retries_do_not_duplicate() -> None:
    t = _Target()
    svc = CommandService(t)
    assert svc.handle(_cmd(400, 1.0)) == []
    assert svc.handle(_cmd(400, 1.0, confirmation=1)) == []
    assert t.arms == [True] and svc.pending
    outs = svc.tick_done(2, ["PreArm: sensors stale or never received"])
    assert [o.name for o in outs] == ["STATUSTEXT", "COMMAND_ACK"]
    assert outs[-1].fields["result"] == 2
    assert svc.tick_done(3, []) == []  # nothing pending any more


@pytest.mark.parametrize("value", [0, 1, -1, -37, 65536, -200, 2**22, 10485760])
def test_bytewise_encoding_round_trips_through_float32(value: int) -> None:
    f = encode_bytewise(value)
    assert struct.pack("<f", f) == struct.pack("<i", value)
    assert decode_bytewise(f) == value


def test_param_defaults_are_the_core_defaults() -> None:
    assert config_from({p.name: p.default for p in PARAMS}) == CoreConfig()
    assert all(len(p.name) <= 16 for p in PARAMS)
    assert len({p.name for p in PARAMS}) == len(PARAMS)


def test_params_documented_in_firmware_md() -> None:
    doc = (Path(__file__).parents[2] / "docs" / "firmware.md").read_text()
    for p in PARAMS:
        assert f"`{p.name}`" in doc, p.name


def test_corrupt_params_file_falls_back_to_defaults(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path)
    table = ParamTable(flash)
    assert table.set("TRIG_COUNT", 7) is None
    raw = bytearray((tmp_path / "params.bin").read_bytes())
    raw[10] ^= 0xFF
    (tmp_path / "params.bin").write_bytes(bytes(raw))
    fresh = ParamTable(flash)
    problems = fresh.load()
    assert problems and "CRC" in problems[0]
    assert fresh.values["TRIG_COUNT"] == 3


def test_cross_parameter_check_uses_the_core_validation(tmp_path: Path) -> None:
    table = ParamTable(FlashStore(tmp_path))
    assert table.set("SRV_MIN", 1400) is None
    assert table.values["SRV_MIN"] == 1400
    assert table.set("TRIG_COUNT", 0) == "TRIG_COUNT=0 refused: range 1..50"


def test_baud_budget_decimates_b2_control() -> None:
    d = Dialect.load()
    assert TelemetryScheduler(d, 115200, 10_000).control_divisor == 1
    assert TelemetryScheduler(d, 115200, 10_000, signed=True).control_divisor == 2
    assert TelemetryScheduler(d, 57600, 10_000).control_divisor == 3
    for baud in (9600, 19200, 57600, 115200, 921600):
        plan = TelemetryScheduler(d, baud, 10_000)
        # what the plan sends fits the telemetry share (75 %) of the link
        per_s = (
            sum(
                plan.frame_bytes(mid) * 1_000_000 / plan.effective_interval_us(mid)
                for mid in plan.streams
            )
            + plan.frame_bytes(52501) * 100 / plan.control_divisor
        )
        assert per_s <= baud / 10 * 0.75, baud
    assert TelemetryScheduler(d, 9600, 10_000).effective_interval_us(0) == 1_000_000
