"""The board UART in-process: 8N1 pacing on the virtual clock, overrun, bounded TX queue."""

from __future__ import annotations

import pytest

from firmware_emulator.board.clock import BoardClock
from firmware_emulator.board.uart import Uart

BAUD = 115200


def _uart(rx_buffer: int = 4096, tx_queue: int = 4096) -> tuple[BoardClock, Uart]:
    clock = BoardClock()
    return clock, Uart("U", BAUD, clock, rx_buffer=rx_buffer, tx_queue_bytes=tx_queue)


def test_1000_byte_burst_takes_86_8_ms_of_virtual_time_rx() -> None:
    clock, u = _uart()
    data = bytes(range(256)) * 3 + bytes(232)
    u.line_receive(data)
    # 1000 bytes x 10 bits / 115200 baud = 86805.6 us: last byte complete at ceil = 86806 us
    assert u.rx_wire_done_us() == 86806
    clock.advance_to(86805)
    got = u.read()
    assert len(got) == 999  # floor(86805 * 115200 / 10e6)
    clock.advance_to(86806)
    got += u.read()
    assert got == data
    assert u.overruns == 0


def test_bytes_complete_one_byte_time_apart() -> None:
    clock, u = _uart()
    u.line_receive(b"abc")
    # byte k completes at ceil(k * 86.805.. us)
    for t, n in ((86, 0), (87, 1), (173, 1), (174, 2), (260, 2), (261, 3)):
        clock.advance_to(t)
        assert u.rx_count() == n, t


def test_chunking_of_host_writes_does_not_change_timing() -> None:
    c1, whole = _uart()
    c2, chunked = _uart()
    data = bytes(range(250)) * 2
    whole.line_receive(data)
    for k in range(0, 500, 7):
        chunked.line_receive(data[k : k + 7])
    assert whole.rx_wire_done_us() == chunked.rx_wire_done_us()
    for t in range(0, 44_000, 997):
        c1.advance_to(t)
        c2.advance_to(t)
        assert whole.read() == chunked.read(), t


def test_1000_byte_burst_takes_86_8_ms_of_virtual_time_tx() -> None:
    clock, u = _uart()
    assert u.send(bytes(1000), priority=True)
    assert u.tx_done_us() == 86806
    clock.advance_to(43403)  # half way
    assert len(u.take_output()) == 500
    clock.advance_to(86805)
    assert len(u.take_output()) == 499
    clock.advance_to(86806)
    assert len(u.take_output()) == 1
    assert u.tx_idle()


def test_data_register_overrun_loses_the_new_byte_and_sets_ore() -> None:
    """rx_buffer=1 is the bare RDR: the second byte completing before a read is an overrun."""
    clock, u = _uart(rx_buffer=1)
    u.line_receive(b"XYZ")
    clock.advance_to(261)  # all three complete, nobody read
    u.service()
    assert u.rxne and u.ore
    assert u.overruns == 1 and u.rx_lost_bytes == 2
    assert u.read_rdr() == ord("X")  # the held byte survives, the new ones are lost
    assert u.read_rdr() is None


def test_data_register_drained_in_time_has_no_overrun() -> None:
    clock, u = _uart(rx_buffer=1)
    u.line_receive(b"XYZ")
    got = []
    for t in (87, 174, 261):
        clock.advance_to(t)
        b = u.read_rdr()
        assert b is not None
        got.append(b)
    assert bytes(got) == b"XYZ" and not u.ore and u.overruns == 0


def test_dma_ring_overflow_is_the_overrun_condition() -> None:
    clock, u = _uart(rx_buffer=512)
    data = bytes(range(200)) * 3
    u.line_receive(data)
    clock.advance_to(u.rx_wire_done_us() or 0)
    got = u.read()
    assert got == data[:512]  # the ring kept the first 512, the rest was lost
    assert u.ore and u.overruns == 1 and u.rx_lost_bytes == 88
    u.clear_ore()
    assert not u.ore


def test_dma_ring_serviced_every_tick_keeps_up() -> None:
    clock, u = _uart(rx_buffer=512)
    data = bytes(range(250)) * 8  # 2000 bytes, 174 ms on the wire
    u.line_receive(data)
    got = b""
    while u.rx_pending():
        clock.advance(10_000)  # the firmware drains once per 10 ms tick (~115 bytes)
        got += u.read()
    assert got == data and u.overruns == 0


def test_tx_queue_drops_whole_telemetry_frames_and_counts() -> None:
    clock, u = _uart(tx_queue=100)
    assert u.send(b"A" * 30)  # goes straight onto the shift register
    assert u.send(b"B" * 60)
    assert u.send(b"C" * 40)
    assert not u.send(b"D" * 10)  # 60 + 40 queued: 10 more does not fit
    assert u.tx_dropped == 1
    clock.advance_to(10**6)
    assert u.take_output() == b"A" * 30 + b"B" * 60 + b"C" * 40


def test_priority_frames_go_first_and_evict_telemetry() -> None:
    clock, u = _uart(tx_queue=100)
    u.send(b"A" * 30)  # on the shift register: never cut
    u.send(b"T" * 50)
    u.send(b"U" * 50)
    assert u.send(b"P" * 20, priority=True)  # evicts the oldest telemetry frame
    assert u.tx_dropped == 1
    clock.advance_to(10**6)
    assert u.take_output() == b"A" * 30 + b"P" * 20 + b"U" * 50


def test_priority_frame_dropped_only_when_queue_is_all_priority() -> None:
    _, u = _uart(tx_queue=50)
    u.send(b"A", priority=True)
    assert u.send(b"P" * 50, priority=True)
    assert not u.send(b"Q", priority=True)
    assert u.tx_dropped_priority == 1 and u.tx_dropped == 0


def test_bad_configuration_is_refused() -> None:
    with pytest.raises(ValueError, match="baud"):
        Uart("U", 0, BoardClock())
