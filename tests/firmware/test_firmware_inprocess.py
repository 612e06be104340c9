"""The Firmware object in-process (memory links, injected host clock): timing rules."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import MemoryPort, memory_pair
from firmware_emulator.firmware import B2_FAULT_UART_OVERRUN, Firmware, FirmwareConfig
from protocols import dialect

MAV = dialect.load()


class FakeHost:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


class _Sink:
    def write(self, data: bytes) -> None:
        raise AssertionError("pack() only")


Rig = tuple[Firmware, "FakeHost", MemoryPort, MemoryPort, Any]


def _setup(tmp_path: Path, lockstep: bool) -> Rig:
    host = FakeHost()
    g_tel, f_tel = memory_pair()
    g_hil, f_hil = memory_pair()
    fw = Firmware(
        FirmwareConfig(lockstep=lockstep), FlashStore(tmp_path), f_tel, f_hil, HostClock(host)
    )
    mav = MAV.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    mav.robust_parsing = True
    return fw, host, g_tel, g_hil, mav


def _msgs(mav: Any, data: bytes) -> list[Any]:
    return [m for m in mav.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


def test_host_stall_is_not_an_overrun(tmp_path: Path) -> None:
    """A 2 kB burst and a 500 ms host hiccup: the firmware still drains its ring in time."""
    fw, host, g_tel, _, mav = _setup(tmp_path, lockstep=False)
    req = MAV.MAVLink_param_request_read_message(1, 1, b"TRIG_COUNT", -1).pack(mav)
    g_tel.write(req * (2000 // len(req)))
    host.t += 500_000
    fw.step()
    assert fw.telem_uart.overruns == 0
    assert fw.clock.now_us == 500_000
    host.t += 500_000
    fw.step()  # replies drain at 115200 baud
    values = [m for m in _msgs(mav, g_tel.read()) if m.get_type() == "PARAM_VALUE"]
    assert len(values) == 2000 // len(req)


def test_stalled_firmware_overruns_and_reports_it(tmp_path: Path) -> None:
    fw, host, g_tel, _, mav = _setup(tmp_path, lockstep=False)
    fw.telem_uart.line_receive(bytes(1000))
    fw.clock.advance(100_000)  # nobody serviced the ring for 100 ms (a stalled loop)
    host.t = 100_000
    fw.step()
    assert fw.telem_uart.overruns == 1 and fw.telem_uart.rx_lost_bytes == 1000 - 512
    host.t += 600_000
    fw.step()
    status = [m for m in _msgs(mav, g_tel.read()) if m.get_type() == "B2_FC_STATUS"]
    assert status and status[-1].faults & B2_FAULT_UART_OVERRUN
    assert status[-1].uart_overruns == 1


def test_real_time_loop_ticks_at_100_hz_and_answers_each_tick(tmp_path: Path) -> None:
    fw, host, _, g_hil, mav = _setup(tmp_path, lockstep=False)
    for _ in range(100):
        host.t += 10_000
        fw.step()
    assert fw.ticks == 101  # t = 0 and every 10 ms up to 1 s
    acts = [m for m in _msgs(mav, g_hil.read()) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert len(acts) >= 100 and acts[-1].flags == 0  # not lockstep


def test_lockstep_time_follows_time_usec_and_idles_on_host_clock(tmp_path: Path) -> None:
    fw, host, _, g_hil, mav = _setup(tmp_path, lockstep=True)
    host.t = 2_000_000
    fw.step()
    assert fw.clock.now_us == 2_000_000 and not fw.session_active()
    ticks0 = fw.ticks
    for k in range(1, 4):
        t = 7_000_000 + 10_000 * k
        g_hil.write(
            MAV.MAVLink_hil_sensor_message(
                t, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 1013.25, 0, 0, 20, 0x1FFF, 0
            ).pack(mav)
            + MAV.MAVLink_hil_state_quaternion_message(
                t, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            ).pack(mav)
        )
        fw.step()  # no host time passes: the board waits on its HIL UART
        acts = [m for m in _msgs(mav, g_hil.read()) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        assert [a.time_usec for a in acts] == [t]
        assert fw.clock.now_us >= 2_000_000 + 10_000 * (k - 1)
    assert fw.ticks - ticks0 == 3 and fw.session_active()
    assert fw.clock.now_us - 2_000_000 < 30_000  # board time moved by the HIL steps only
    host.t += 2_000_000  # the plant is gone: after the idle timeout the clock free-runs
    fw.step()
    assert not fw.session_active()
    host.t += 100_000
    fw.step()
    assert fw.clock.now_us >= 2_100_000
    assert math.isclose(fw.ticks - ticks0 - 3, 10, abs_tol=1)
