"""Parameters of a running ``b2fc`` through stock peers: pymavlink's ``mavutil`` and MAVProxy.

The peers are the references: they decode PARAM_VALUE their own way (MAVProxy C-cast for a
non-PX4 autopilot, pymavlink as the float it is) and judge a set by their own rules
(MAVProxy: the echo within 1e-5 of what it sent). Nothing here uses our ground station.
Values are written as the spec numbers (REAL32 = 9, MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE = 2).
"""

from __future__ import annotations

import errno
import math
import os
import re
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavparm, mavutil

from tests.firmware.ground import B2fc

REAL32, INT32 = 9, 6
OUT_OF_RANGE = 2  # MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
N_PARAMS = 30  # the table in docs/firmware.md
CAP_COMMAND_INT, CAP_BYTEWISE, CAP_FTP, CAP_MAVLINK2, CAP_C_CAST = 8, 16, 32, 8192, 131072
MAV_TYPE_FLAPPING_WING, MAV_AUTOPILOT_GENERIC, MAV_MODE_FLAG_HIL_ENABLED = 16, 0, 32
REQUEST_MESSAGE, AUTOPILOT_VERSION_ID, COMPONENT_METADATA_ID = 512, 148, 397
DENIED, UNSUPPORTED, FAILED = 2, 3, 4


def f32(x: float) -> float:
    return float(np.float32(x))


@contextmanager
def stock_link(flash: Path) -> Iterator[Any]:
    """A ``b2fc`` process and pymavlink's own ``mavutil`` connection to its telemetry pty."""
    fc = B2fc(flash)
    conn = None
    try:
        conn = mavutil.mavlink_connection(
            fc.paths["telemetry"], baud=115200, source_system=255, source_component=190
        )
        assert conn.wait_heartbeat(timeout=10) is not None
        yield conn
    finally:
        if conn is not None:
            conn.close()
        fc.kill()


def recv(conn: Any, kind: str | list[str], timeout: float = 5.0, **fields: Any) -> Any:
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        m = conn.recv_match(type=kind, blocking=True, timeout=left)
        if m is not None and all(getattr(m, k) == v for k, v in fields.items()):
            return m
    raise TimeoutError(f"no {kind} {fields} within {timeout} s")


def recv_text(conn: Any, fragment: str, timeout: float = 5.0) -> str:
    """The first STATUSTEXT containing ``fragment`` (the boot's own texts may come first)."""
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=left)
        if m is not None and fragment in m.text:
            return str(m.text)
    raise TimeoutError(f"no STATUSTEXT with {fragment!r} within {timeout} s")


def fetch_all(conn: Any) -> dict[str, Any]:
    """PARAM_REQUEST_LIST, then every PARAM_VALUE by index, as a stock client collects them
    (the message itself: ``param_fetch_all`` does nothing within 2 s of the last one)."""
    conn.mav.param_request_list_send(1, 1)
    got: dict[int, Any] = {}
    while len(got) < N_PARAMS:
        m = recv(conn, "PARAM_VALUE")
        got[m.param_index] = m
    return {m.param_id: m for m in got.values()}


def read(conn: Any, name: str) -> Any:
    conn.param_fetch_one(name)
    return recv(conn, "PARAM_VALUE", param_id=name)


def test_pymavlink_lists_sets_and_reads_back_engineering_units(tmp_path: Path) -> None:
    flash = tmp_path / "flash"
    with stock_link(flash) as conn:
        params = fetch_all(conn)
        assert {m.param_type for m in params.values()} == {REAL32}
        assert {m.param_count for m in params.values()} == {N_PARAMS}
        value = {k: m.param_value for k, m in params.items()}
        assert value["PD_KP_PITCH"] == 1.0  # rad/rad, not 65536
        assert value["TRIG_ACC"] == 15.0  # m/s^2
        assert value["SENS_TO"] == f32(0.1)  # s
        assert value["SRV_MAX"] == 2000.0 and value["TRIG_COUNT"] == 3.0
        assert abs(value["PITCH_ABORT"] - math.radians(60)) < 2**-16
        assert conn.params["PD_KP_PITCH"] == 1.0  # mavutil's own bookkeeping agrees

        # pymavlink's MAVParmDict.mavset: REAL32, confirmed by the echo
        assert mavparm.MAVParmDict().mavset(conn, "PD_KD_PITCH", 0.07, parm_type=REAL32)
        assert read(conn, "PD_KD_PITCH").param_value == 4588 / 65536  # nearest Q16.16 step
        conn.param_set_send("TRIG_ACC", 20.5)
        assert recv(conn, "PARAM_VALUE", param_id="TRIG_ACC").param_value == 20.5
        conn.param_set_send("SENS_TO", 0.25)
        assert recv(conn, "PARAM_VALUE", param_id="SENS_TO").param_value == f32(0.25)

    with stock_link(flash) as conn:  # persisted as stored: the same numbers after a reboot
        assert read(conn, "PD_KD_PITCH").param_value == 4588 / 65536
        assert read(conn, "TRIG_ACC").param_value == 20.5
        assert read(conn, "SENS_TO").param_value == f32(0.25)


@pytest.mark.parametrize(
    ("name", "value", "why"),
    [
        ("BARO_WIN", 65.0, "BARO_WIN=65 refused: range 1..64"),
        ("PD_KP_PITCH", -0.5, "range 0..16"),
        ("TRIG_COUNT", 2.5, "TRIG_COUNT=2.5 refused: 2.5 is not a whole number"),
        ("PD_KP_ALT", 1e10, "does not fit Q16.16"),
        ("PD_KP_ALT", math.nan, "not a finite number"),
        ("SRV_DIR_L", 0.0, "allowed -1, 1"),
    ],
)
def test_out_of_range_and_non_representable_values_are_refused_with_the_reason(
    tmp_path: Path, name: str, value: float, why: str
) -> None:
    with stock_link(tmp_path / "flash") as conn:
        before = {k: m.param_value for k, m in fetch_all(conn).items()}
        conn.param_set_send(name, value)
        recv_text(conn, why)
        err = recv(conn, "PARAM_ERROR")
        assert (err.param_id, err.error, err.target_system) == (name, OUT_OF_RANGE, 255)
        echo = recv(conn, "PARAM_VALUE", param_id=name)
        assert echo.param_value == before[name]
        after = {k: m.param_value for k, m in fetch_all(conn).items()}
        assert after == before  # nothing changed


def test_an_int32_typed_set_is_refused(tmp_path: Path) -> None:
    """pymavlink's mavset with parm_type INT32 packs the int byte-wise (3 -> 4.2e-45); read
    C-cast that would set PD_KP_PITCH to 0, so it is refused by type."""
    with stock_link(tmp_path / "flash") as conn:
        conn.mav.param_set_send(1, 1, b"PD_KP_PITCH", 4.2e-45, INT32)
        recv_text(conn, "PD_KP_PITCH: type INT32 refused, REAL32 only")
        assert recv(conn, "PARAM_VALUE", param_id="PD_KP_PITCH").param_value == 1.0


def test_heartbeat_and_autopilot_version_say_what_b2fc_is(tmp_path: Path) -> None:
    with stock_link(tmp_path / "flash") as conn:
        hb = recv(conn, "HEARTBEAT")
        assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2 on the wire
        assert (hb.type, hb.autopilot) == (MAV_TYPE_FLAPPING_WING, MAV_AUTOPILOT_GENERIC)
        assert hb.base_mode & MAV_MODE_FLAG_HIL_ENABLED  # its sensors come over the HIL link
        # no COMPONENT_METADATA (397) in this common.xml: refused, as the protocol has it
        conn.mav.command_long_send(1, 1, REQUEST_MESSAGE, 0, COMPONENT_METADATA_ID, *[0] * 6)
        refusal = recv(conn, "COMMAND_ACK", command=REQUEST_MESSAGE).result
        assert refusal in (DENIED, UNSUPPORTED, FAILED)
        conn.mav.command_long_send(1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION_ID, *[0] * 6)
        caps = recv(conn, "AUTOPILOT_VERSION").capabilities
        assert caps & CAP_MAVLINK2 and caps & CAP_FTP and caps & CAP_C_CAST
        assert not caps & CAP_BYTEWISE
        assert not caps & CAP_COMMAND_INT
        # ... and what it says holds: COMMAND_INT is answered UNSUPPORTED, FTP answers
        conn.mav.command_int_send(1, 1, 0, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0)
        assert recv(conn, "COMMAND_ACK", command=400).result == UNSUPPORTED
        conn.mav.file_transfer_protocol_send(0, 1, 1, list(b"\x01\x00\x00\x03\x01" + bytes(246)))
        ftp = recv(conn, "FILE_TRANSFER_PROTOCOL")
        assert ftp.payload[3] in (128, 129)  # an ACK or a NAK: the server is there


def _fill(directory: Path) -> Path:
    """Fill the file system of ``directory`` until not one more byte fits."""
    filler = directory / "filler"
    with filler.open("wb", buffering=0) as f:
        for size in (4096, 1):
            try:
                while True:
                    f.write(b"\0" * size)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    return filler


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a 64 KiB tmpfs needs root (CI is root)")
def test_a_set_on_a_full_flash_is_refused_and_b2fc_goes_on(tmp_path: Path) -> None:
    """Issue 14 item 2 on a real full file system: the set is refused with the cause, the
    old value stays in RAM and flash, and the flight computer keeps answering."""
    flash = tmp_path / "flash"
    flash.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(flash)], check=True)
    try:
        with stock_link(flash) as conn:
            conn.param_set_send("TRIG_COUNT", 5.0)
            assert recv(conn, "PARAM_VALUE", param_id="TRIG_COUNT").param_value == 5.0
            stored = (flash / "params.bin").read_bytes()
            filler = _fill(flash)
            conn.param_set_send("TRIG_COUNT", 9.0)
            recv_text(conn, "TRIG_COUNT not set: flash write ENOSPC")
            assert recv(conn, "PARAM_VALUE", param_id="TRIG_COUNT").param_value == 5.0
            assert (flash / "params.bin").read_bytes() == stored
            recv(conn, "HEARTBEAT")  # alive
            assert read(conn, "TRIG_COUNT").param_value == 5.0
            filler.unlink()
            conn.param_set_send("TRIG_COUNT", 9.0)  # room again: taken
            assert recv(conn, "PARAM_VALUE", param_id="TRIG_COUNT").param_value == 9.0
        with stock_link(flash) as conn:
            assert read(conn, "TRIG_COUNT").param_value == 9.0
    finally:
        subprocess.run(["umount", str(flash)], check=True)


def test_mavsdk_gets_and_sets_with_its_own_rules(tmp_path: Path) -> None:
    """MAVSDK (the native binding, in-process): it reads the REAL32s as float parameters,
    confirms a set only on an exact echo, and turns PARAM_ERROR into its result."""
    from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: PLC0415 (heavy, native)
    from mavsdk.plugins.param.param import Param, ParamError  # noqa: PLC0415

    fc = B2fc(tmp_path / "flash")
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"serial://{fc.paths['telemetry']}:115200")
        system = sdk.first_autopilot(15.0)
        assert system is not None
        param = Param(system)
        every = param.get_all_params()
        assert len(every.float_params) == N_PARAMS and not every.int_params
        assert param.get_param_float("PD_KP_PITCH") == 1.0
        param.set_param_float("PD_KP_PITCH", 2.5)
        assert param.get_param_float("PD_KP_PITCH") == 2.5
        param.set_param_float("PD_KD_PITCH", 4588 / 65536)  # on the Q16.16 grid: exact echo
        assert param.get_param_float("PD_KD_PITCH") == 4588 / 65536
        with pytest.raises(ParamError, match="VALUE_OUT_OF_RANGE"):
            param.set_param_float("TRIG_COUNT", 99.0)
        assert param.get_param_float("TRIG_COUNT") == 3.0
    finally:
        sdk.destroy()
        fc.kill()


class MavProxy:
    """MAVProxy in a subprocess, driven through its console: write a command, wait for the
    line it prints (with a deadline, never a sleep)."""

    def __init__(self, master: str, state_dir: Path) -> None:
        cmd = [sys.executable, "-m", "MAVProxy.mavproxy", f"--master={master}"]
        cmd += ["--baudrate=115200", f"--state-basedir={state_dir}", "--nodtr"]
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            cwd=state_dir,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.out = ""

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line.encode() + b"\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float = 30.0) -> re.Match[str]:
        """The first match of ``pattern`` in what MAVProxy printed since the last match."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout
        while (m := re.search(pattern, self.out)) is None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError(f"MAVProxy never printed {pattern!r}; it printed:\n{self.out}")
            chunk = os.read(fd, 4096)
            if not chunk:
                raise RuntimeError(f"MAVProxy exited; it printed:\n{self.out}")
            self.out += chunk.decode(errors="replace")
        self.out = self.out[m.end() :]
        return m

    def close(self) -> None:
        if self.proc.poll() is None:
            self.send("exit")
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            if f is not None:
                f.close()


@pytest.mark.slow
def test_mavproxy_param_show_set_and_read_back(tmp_path: Path) -> None:
    flash = tmp_path / "flash"
    fc = B2fc(flash)
    proxy = MavProxy(fc.paths["telemetry"], tmp_path)
    try:
        proxy.expect(rf"Received {N_PARAMS} parameters")
        proxy.send("param show PD_KP_PITCH")
        assert float(proxy.expect(r"PD_KP_PITCH\s+(\S+)")[1]) == 1.0  # not 9.18e-41
        proxy.send("param show TRIG_ACC")
        assert float(proxy.expect(r"TRIG_ACC\s+(\S+)")[1]) == 15.0

        # a set MAVProxy confirms by its own rule (echo within 1e-5 of 0.05), then read back
        proxy.send("param set PD_KD_PITCH 0.05")
        proxy.send("param fetch PD_KD_PITCH")
        assert float(proxy.expect(r"PD_KD_PITCH = (\S+)")[1]) == pytest.approx(0.05, abs=1e-5)
        assert "Failed to set PD_KD_PITCH" not in proxy.out

        # refused: the flight computer's reason on MAVProxy's console, the old value kept
        proxy.send("param set TRIG_COUNT 99")
        proxy.expect(r"TRIG_COUNT=99 refused: range 1\.\.50")
        proxy.expect(r"Failed to set TRIG_COUNT to 99")
        proxy.send("param show TRIG_COUNT")
        assert float(proxy.expect(r"TRIG_COUNT\s+(\S+)")[1]) == 3.0
    finally:
        proxy.close()
        fc.kill()
    with stock_link(flash) as conn:  # another peer sees what MAVProxy set
        assert read(conn, "PD_KD_PITCH").param_value == 3277 / 65536
        assert read(conn, "TRIG_COUNT").param_value == 3.0
