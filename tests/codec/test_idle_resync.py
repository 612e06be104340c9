"""A frame whose LEN byte was corrupted must not hold the frames behind it once the line is
idle: the parser gives the candidate up (``abandon_partial``) and finds what follows."""

from __future__ import annotations

from firmware_emulator.board.clock import BoardClock
from firmware_emulator.board.uart import Uart
from firmware_emulator.mavlink import Parser, Serializer
from tests.codec.peer import DIALECT


def _frames() -> tuple[bytes, bytes]:
    ser = Serializer(DIALECT, sysid=255, compid=190)
    first = ser.pack("PARAM_REQUEST_LIST", target_system=1, target_component=1)
    second = ser.pack("COMMAND_LONG", target_system=1, target_component=1, command=400)
    return first, second


def test_corrupt_length_holds_the_next_frame_until_abandoned() -> None:
    first, second = _frames()
    bad = bytearray(first)
    bad[1] = 250  # LEN: claims far more payload than will ever come
    parser = Parser(DIALECT)
    assert parser.feed(bytes(bad) + second) == []  # waiting for 250 bytes of payload
    assert parser.pending == len(bad) + len(second)
    frames = parser.abandon_partial()
    assert [f.name for f in frames] == ["COMMAND_LONG"]
    assert frames[0].fields["command"] == 400
    assert parser.pending == 0
    c = parser.counters
    assert c.frames_ok == 1
    assert c.dropped_bytes == len(bad)  # every byte accounted for
    assert parser.abandon_partial() == []  # nothing pending: a no-op


def test_uart_idle_time_follows_the_last_received_byte() -> None:
    clock = BoardClock()
    uart = Uart("USART1", 115200, clock)
    uart.line_receive(b"\x00" * 10)  # 10 bytes: 868.1 us on the wire, done at 869 us
    assert uart.rx_idle_us() == 0
    clock.advance_to(500)
    assert uart.rx_idle_us() == 0  # still receiving
    last = -(-10 * 10 * 1_000_000 // 115200)  # completion of byte 10, rounded up
    assert last == 869
    clock.advance_to(last + 5000)
    assert uart.rx_idle_us() == 5000
