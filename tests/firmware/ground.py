"""The ground side of the b2fc tests: pymavlink's generated bindings over a pyserial pty.

Nothing here imports the firmware: the tests talk to a running ``b2fc`` process (started by
the ground station's launcher, :mod:`groundstation.hil.fcproc`) the way the ground station
does. Waiting is always on frames with a deadline (pyserial reads block for at
most ``READ_TIMEOUT_S``), never a sleep.
"""

from __future__ import annotations

import math
import struct
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import serial

from groundstation.hil.fcproc import FcProcess
from protocols import b2r, dialect

MAV = dialect.load()
READ_TIMEOUT_S = 0.05
GS_SYSID, GS_COMPID = 255, 190
FC_SYSID, FC_COMPID = 1, 1

# MAVLink FTP opcodes / NAK codes (spec numbers, written out independently of the server)
TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE, MKDIR = 1, 2, 3, 4, 5, 6, 7, 8, 9
OPEN_WO, CRC32, ACK, NAK = 11, 14, 128, 129
FAIL, FAIL_ERRNO, INVALID_DATA_SIZE, INVALID_SESSION, NO_SESSIONS = 1, 2, 3, 4, 5
EOF_, UNKNOWN_COMMAND, FILE_EXISTS, FILE_PROTECTED, FILE_NOT_FOUND = 6, 7, 8, 9, 10


class Peer:
    """One end of a link: a pyserial port and a pymavlink MAVLink object."""

    def __init__(self, path: str, sysid: int = GS_SYSID, compid: int = GS_COMPID) -> None:
        self.port = serial.Serial(path, 115200, timeout=READ_TIMEOUT_S)
        self.port.reset_input_buffer()  # telemetry queued before we opened the port
        self.mav = MAV.MAVLink(self.port, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.seen: list[Any] = []
        self._unread: deque[Any] = deque()  # polled, not yet looked at by wait()
        #: Called before every read: in lockstep the plant steps here (time moves only then).
        self.idle: Callable[[], object] | None = None

    def close(self) -> None:
        self.port.close()

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def _read(self) -> None:
        if self.idle is not None:
            self.idle()
        data = self.port.read(max(1, self.port.in_waiting))
        msgs = self.mav.parse_buffer(data) if data else None
        out = [m for m in msgs or [] if m.get_type() != "BAD_DATA"]
        self.seen += out
        self._unread.extend(out)

    def poll(self) -> list[Any]:
        """Messages not yet consumed, after one read (which waits at most READ_TIMEOUT_S)."""
        self._read()
        out = list(self._unread)
        self._unread.clear()
        return out

    def wait(self, pred: Callable[[Any], bool], timeout: float = 5.0) -> Any:
        """The first unconsumed message matching ``pred``; those before it are consumed, those
        after it stay for the next call (one read may bring several replies)."""
        deadline = time.monotonic() + timeout
        unread = self._unread
        while True:
            while unread:
                m = unread.popleft()
                if pred(m):
                    return m
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no matching message within {timeout} s")
            self._read()

    def wait_type(self, name: str, timeout: float = 5.0, **fields: Any) -> Any:
        def ok(m: Any) -> bool:
            return m.get_type() == name and all(getattr(m, k) == v for k, v in fields.items())

        return self.wait(ok, timeout)

    def texts(self) -> str:
        """Every STATUSTEXT received so far (chunks reassembled by id), joined with " | "."""
        order: list[str | int] = []
        chunks: dict[int, list[str]] = {}
        for m in self.seen:
            if m.get_type() != "STATUSTEXT":
                continue
            if m.id == 0:
                order.append(m.text)
                continue
            if m.id not in chunks:
                chunks[m.id] = []
                order.append(m.id)
            chunks[m.id].append(m.text)
        return " | ".join(x if isinstance(x, str) else "".join(chunks[x]) for x in order)

    # --- services -----------------------------------------------------------------------
    def command(
        self, cmd: int, *params: float, target: int = FC_SYSID, confirmation: int = 0
    ) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(self.mav.command_long_encode(target, FC_COMPID, cmd, confirmation, *p))

    def command_ack(self, cmd: int, *params: float, timeout: float = 5.0) -> Any:
        self.command(cmd, *params)
        return self.wait_type("COMMAND_ACK", timeout, command=cmd)

    def ftp(
        self,
        seq: int,
        opcode: int,
        *,
        session: int = 0,
        offset: int = 0,
        data: bytes = b"",
        size: int | None = None,
    ) -> Any:
        """Send one FTP request and wait for the reply with seq + 1."""
        n = len(data) if size is None else size
        payload = struct.pack("<HBBBBBBI", seq, session, opcode, n, 0, 0, 0, offset) + data
        payload = payload.ljust(251, b"\0")
        self.send(self.mav.file_transfer_protocol_encode(0, FC_SYSID, FC_COMPID, list(payload)))
        return self.wait(
            lambda m: (
                m.get_type() == "FILE_TRANSFER_PROTOCOL"
                and struct.unpack_from("<H", bytes(m.payload))[0] == (seq + 1) & 0xFFFF
            )
        )


def ftp_fields(msg: Any) -> tuple[int, int, int, int, int, bytes]:
    """(seq, session, opcode, size, req_opcode, data[:size]) of an FTP reply."""
    p = bytes(msg.payload)
    seq, session, opcode, size, req_op, _b, _pad, _off = struct.unpack_from("<HBBBBBBI", p)
    return seq, session, opcode, size, req_op, p[12 : 12 + size]


def upload(peer: Peer, path: str, data: bytes, seq0: int = 100) -> int:
    """CreateFile + WriteFile chunks + TerminateSession; returns the next free seq."""
    seq = seq0
    r = ftp_fields(peer.ftp(seq, RESET))
    assert r[2] == ACK
    seq += 2
    r = ftp_fields(peer.ftp(seq, CREATE, data=path.encode()))
    assert r[2] == ACK, r
    seq += 2
    for off in range(0, len(data), 239):
        r = ftp_fields(peer.ftp(seq, WRITE, offset=off, data=data[off : off + 239]))
        assert r[2] == ACK, r
        seq += 2
    r = ftp_fields(peer.ftp(seq, TERMINATE))
    assert r[2] == ACK, r
    return seq + 2


class B2fc(FcProcess):
    """``b2fc --pty --hil-pty`` (real time, or with ``lockstep`` on the plant's clock: then
    nothing happens until the plant steps), started at once by the project's one launcher;
    ``paths`` holds its two pty paths."""

    def __init__(self, flash: Path, *extra: str, lockstep: bool = False) -> None:
        args = ("--pty", "--hil-pty", *(("--lockstep",) if lockstep else ()), *extra)
        super().__init__(flash, args, start_timeout_s=30.0, stop_timeout_s=10.0)
        self.start()


FcHandles = tuple["B2fc", Peer, Peer]


@contextmanager
def running(flash: Path, *extra: str, lockstep: bool = False) -> Iterator[tuple[B2fc, Peer, Peer]]:
    fc = B2fc(flash, *extra, lockstep=lockstep)
    tel = hil = None
    try:
        tel = Peer(fc.paths["telemetry"])
        hil = Peer(fc.paths["hil"], sysid=1, compid=26)
        yield fc, tel, hil
    finally:
        for p in (tel, hil):
            if p is not None:
                p.close()
        fc.kill()


def reference_bytes(n: int = 50, throttle: float = 1.0) -> bytes:
    """A small valid .b2r: n samples at 100 Hz, gentle climb, full throttle."""
    cols = {
        "time": [k / 100 for k in range(n)],
        "pitch": [0.2] * n,
        "alt": [0.01 * k for k in range(n)],
        "tail": [0.0] * n,
        "throttle": [throttle] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


class Hil:
    """The plant's side of the lockstep contract (sensor pair out, actuators back)."""

    def __init__(self, peer: Peer) -> None:
        self.peer = peer
        self.t_us = 1_000_000
        self.steps = 0

    def step(self, *, xacc: float = 0.0, pitch: float = 0.0, hpa: float = 1013.25) -> Any:
        """Send one HIL_SENSOR + HIL_STATE_QUATERNION pair; return its HIL_ACTUATOR_CONTROLS."""
        self.t_us += 10_000
        self.steps += 1
        t = self.t_us
        mav = self.peer.mav
        self.peer.send(
            mav.hil_sensor_encode(t, xacc, 0, -9.81, 0, 0, 0, 0.2, 0, 0.4, hpa, 0, 0, 20.0, 0x1FFF)
        )
        q = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
        self.peer.send(
            mav.hil_state_quaternion_encode(t, q, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        )
        return self.peer.wait_type("HIL_ACTUATOR_CONTROLS", 5.0, time_usec=t)
