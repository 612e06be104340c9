"""The Firmware object in-process (memory links, injected host clock): timing rules."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from firmware_emulator.board.clock import HostClock
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.board.hostport import MemoryPort, memory_pair
from firmware_emulator.firmware import Firmware, FirmwareConfig
from firmware_emulator.services.params import PARAMS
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
    assert status and status[-1].faults & 4  # B2_FAULT_UART_OVERRUN (b2.xml)
    assert status[-1].uart_overruns == 1


def test_real_time_loop_ticks_at_100_hz_and_answers_each_tick(tmp_path: Path) -> None:
    fw, host, _, g_hil, mav = _setup(tmp_path, lockstep=False)
    for _ in range(100):
        host.t += 10_000
        fw.step()
    assert fw.ticks == 101  # t = 0 and every 10 ms up to 1 s
    acts = [m for m in _msgs(mav, g_hil.read()) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert len(acts) >= 100 and acts[-1].flags == 0  # not lockstep


def _pair(mav: Any, t: int, xacc: float = 0.0) -> bytes:
    return MAV.MAVLink_hil_sensor_message(
        t, xacc, 0, -9.81, 0, 0, 0, 0, 0, 0, 1013.25, 0, 0, 20, 0x1FFF, 0
    ).pack(mav) + MAV.MAVLink_hil_state_quaternion_message(
        t, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    ).pack(mav)


def test_lockstep_time_is_the_plants_and_never_the_hosts(tmp_path: Path) -> None:
    fw, host, g_tel, g_hil, mav = _setup(tmp_path, lockstep=True)
    host.t = 2_000_000
    fw.step()
    # no HIL pair yet: the board clock stands still and nothing runs or is sent
    assert fw.clock.now_us == 0 and not fw.session_active() and fw.ticks == 0
    assert g_tel.read() == b"" and fw.wait_hint_s() is None
    for k in range(1, 11):
        t = 7_000_000 + 10_000 * k
        g_hil.write(_pair(mav, t))
        fw.step()  # no host time passes: the board waits on its HIL UART
        acts = [m for m in _msgs(mav, g_hil.read()) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        assert [a.time_usec for a in acts] == [t] and acts[0].flags == 1
        # the tick ran at the pair's time; the clock stopped when the answer was out
        assert t < fw.clock.now_us < t + 1_100  # 93 bytes at 921600 baud: 1,009 us
    assert fw.ticks == 10 and fw.session_active()
    ctl = [m.time_boot_ms for m in _msgs(mav, g_tel.read()) if m.get_type() == "B2_CONTROL"]
    assert len(ctl) >= 5 and ctl == [7_010 + 10 * i for i in range(len(ctl))]
    before = fw.clock.now_us
    host.t += 5_000_000  # the plant is gone: nothing moves, the board waits for it
    fw.step()
    assert fw.clock.now_us == before and fw.ticks == 10


def _lockstep_run(tmp_path: Path, chunk: int, host_step_us: int) -> tuple[bytes, bytes]:
    """30 pairs with parameter requests between them; the ground's bytes delivered in
    ``chunk``-byte pieces over several steps while the host clock jumps by ``host_step_us``."""
    fw, host, g_tel, g_hil, mav = _setup(tmp_path, lockstep=True)
    req = MAV.MAVLink_param_request_list_message(1, 1).pack(mav)
    tel_out, hil_out = b"", b""
    for k in range(1, 31):  # the second list's last PARAM_VALUEs leave by tick 30
        data = req if k in (2, 9) else b""
        for i in range(0, len(data), chunk):
            g_tel.write(data[i : i + chunk])
            host.t += host_step_us
            fw.step()
        g_hil.write(_pair(mav, 10_000 * k, xacc=0.1 * k))
        host.t += host_step_us
        fw.step()
        tel_out += g_tel.read()
        hil_out += g_hil.read()
    return tel_out, hil_out


def test_lockstep_output_depends_on_the_bytes_only(tmp_path: Path) -> None:
    """The same bytes from plant and ground give the same output bytes, however the host
    delivers them and whatever its clock does (what makes HIL logs reproducible)."""
    a = _lockstep_run(tmp_path / "a", chunk=1000, host_step_us=0)
    b = _lockstep_run(tmp_path / "b", chunk=7, host_step_us=123_457)
    assert a == b
    values = [m for m in _msgs(MAV.MAVLink(_Sink()), a[0]) if m.get_type() == "PARAM_VALUE"]
    assert len(values) == 2 * len(PARAMS)  # both lists answered, nothing lost
