"""Real pseudo-terminal pairs: raw mode, non-blocking master, usable by pyserial."""

from __future__ import annotations

import os
import select
import stat

import pytest
import serial

from firmware_emulator.board.pty import open_pty_pair

ALL_BYTES = bytes(range(256)) * 4  # every value, including ^C, ^D, CR, LF, XON/XOFF, 0xFD


def read_exactly(fd: int, n: int, timeout_s: float = 5.0) -> bytes:
    """Read n bytes from fd, waiting with select (no sleeping)."""
    out = b""
    while len(out) < n:
        ready, _, _ = select.select([fd], [], [], timeout_s)
        if not ready:
            raise TimeoutError(f"got {len(out)} of {n} bytes")
        out += os.read(fd, n - len(out))
    return out


def test_slave_is_a_pts_character_device() -> None:
    with open_pty_pair() as pair:
        assert pair.slave_path.startswith("/dev/pts/")
        assert stat.S_ISCHR(os.stat(pair.slave_path).st_mode)


def test_master_is_non_blocking() -> None:
    with open_pty_pair() as pair, pytest.raises(BlockingIOError):
        os.read(pair.master_fd, 10)


def test_every_byte_value_passes_unchanged_both_ways() -> None:
    with open_pty_pair() as pair:
        peer = os.open(pair.slave_path, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(pair.master_fd, ALL_BYTES)
            assert read_exactly(peer, len(ALL_BYTES)) == ALL_BYTES
            os.write(peer, ALL_BYTES[::-1])
            assert read_exactly(pair.master_fd, len(ALL_BYTES)) == ALL_BYTES[::-1]
            # no echo came back to the writer in raw mode
            assert select.select([pair.master_fd, peer], [], [], 0.05)[0] == []
        finally:
            os.close(peer)


def test_pyserial_opens_the_slave_path() -> None:
    with open_pty_pair() as pair:
        port = serial.serial_for_url(pair.slave_path, baudrate=921600, timeout=5)
        try:
            port.write(b"\xfd\x00\x03hello\r\n")
            assert read_exactly(pair.master_fd, 10) == b"\xfd\x00\x03hello\r\n"
            os.write(pair.master_fd, b"\x03\x04\x11\x13ok")
            assert port.read(6) == b"\x03\x04\x11\x13ok"
        finally:
            port.close()
        # the pair keeps its slave fd: closing the peer does not make the master fail
        os.write(pair.master_fd, b"x")
        with pytest.raises(BlockingIOError):
            os.read(pair.master_fd, 1)


def test_close_is_idempotent() -> None:
    pair = open_pty_pair()
    pair.close()
    assert pair.closed
    pair.close()  # must not close whatever reused the fd numbers
