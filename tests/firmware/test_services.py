"""Services in-process: FTP retry rule, command retries, telemetry budget (parameters:
``test_params_units.py``)."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from firmware_emulator.mavlink import Dialect, Frame
from firmware_emulator.services.commands import CommandService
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
