"""Crash campaign: ``b2fc`` killed with SIGKILL mid-upload, mid-activation, mid-parameter
write and mid-flight; the ground station killed mid-recording.

After every kill of ``b2fc`` its flash directory is checked byte for byte (the active
reference is exactly the old or exactly the new table, never a mix; ``/params.bin``
decodes, independently of the firmware, to the values set before) and then ``b2fc`` is
started again on the same ``--flash``: it must boot without a flash fault, report the
same reference and parameters over the link, and take a new upload.
"""

from __future__ import annotations

import itertools
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from bench.reliability.faults import table
from bench.reliability.oracle import DOC_PARAMS
from bench.reliability.proc import FcChild
from bench.reliability.rig import decode_params_bin
from groundstation.errors import B2Error
from groundstation.link import commands
from groundstation.link.client import STAGED_PATH, FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.ftp import FtpUpload
from groundstation.link.messages import CommandLong
from groundstation.link.service import run_service
from groundstation.telemetry.tlog import ReadReport, read_frames
from protocols import b2r
from protocols.wire import Fault

DEFAULTS = {k: v[2] for k, v in DOC_PARAMS.items()}  # no params.bin: every default


def _connect(fc: FcChild) -> Connection:
    conn = Connection(fc.paths["telemetry"], 115200, reconnect=False)
    conn.open()
    conn.wait_heartbeat(15.0)
    return conn


def _restart_check(flash: Path, old: bytes, new: bytes, params: dict[str, int]) -> dict[str, Any]:
    """Start b2fc again on ``flash``: boot state, reference and parameters, a new upload."""
    active = (flash / "ref" / "active.b2r").read_bytes()
    pbin = flash / "params.bin"
    stored = decode_params_bin(pbin.read_bytes()) if pbin.exists() else DEFAULTS
    with FcChild(flash, "--pty") as fc:
        conn = _connect(fc)
        try:
            client = FlightComputer(conn)
            st = client.wait_status(5.0)
            got = {k: client.read_param(k).value for k in params}
            again = table(120, phase=2.0)
            client.upload_reference(again)
            after = client.wait_status(5.0)
        finally:
            conn.close()
    return {
        "flash_active": "new" if active == new else "old" if active == old else "MIXED",
        "flash_params_intact": all(stored.get(k) == v for k, v in params.items()),
        "boot_flash_fault": bool(st.faults & Fault.FLASH),
        "boot_ref_matches_flash": st.ref_id == b2r.identity(active),
        "boot_params_match": got == params,
        "upload_after_restart": after.ref_id == b2r.identity(again),
    }


def upload_kill_trial(seed: int, work: Path, *, at: str | float) -> dict[str, Any]:
    """Kill b2fc at a fraction of the FTP upload, or ``at="activate"`` right after the
    activation command was written (with a random delay of 0..20 ms), or ``"ack"`` when
    its COMMAND_ACK arrived."""
    rng = random.Random(seed)
    flash = work / f"flash-{seed}-{at}"
    old, new = table(150), table(600, phase=float(seed))
    params = {"TRIG_COUNT": rng.randint(4, 50), "SRV_TRIM_L": rng.randint(-200, 200)}
    fc = FcChild(flash, "--pty")
    conn = _connect(fc)
    killed_at = None
    ground_error = None
    try:
        client = FlightComputer(conn)
        client.upload_reference(old)
        for k, v in params.items():
            client.set_param(k, v)

        def kill() -> None:
            nonlocal killed_at
            if killed_at is None:
                killed_at = time.monotonic()
                os.kill(fc.pid, signal.SIGKILL)

        if isinstance(at, float):
            up = FtpUpload(new, STAGED_PATH, baud=115200,
                           on_progress=lambda d, n: kill() if d >= at * n else None)  # fmt: skip
            try:
                run_service(conn, up)
            except B2Error as exc:  # expected: the flight computer is gone
                ground_error = f"{type(exc).__name__}: {exc}"[:120]
        else:
            run_service(conn, FtpUpload(new, STAGED_PATH, baud=115200))
            crc = b2r.identity(new)
            if at == "ack":
                client.command(commands.activate_reference(crc))
                kill()
            else:
                conn.send(CommandLong(1, 1, 45300, 0, float(crc & 0xFFFF), float(crc >> 16)))
                delay = rng.uniform(0.0, 0.02)
                timer = threading.Timer(delay, kill)
                timer.start()
                timer.join()
        if killed_at is None:
            kill()
    finally:
        conn.close()
        code = fc.proc.wait(timeout=20)
        fc.stop()
    result = _restart_check(flash, old, new, params)
    expect_new = at == "ack"
    return {"at": at, "seed": seed, "exit": code, "ground_error": ground_error,
            "consistent": result["flash_active"] != "MIXED"
            and (result["flash_active"] == "new" or not expect_new), **result}  # fmt: skip


def param_kill_trial(seed: int, work: Path) -> dict[str, Any]:
    """Kill b2fc at a random moment while it writes parameter after parameter."""
    rng = random.Random(seed)
    flash = work / f"flash-param-{seed}"
    ref = table(100)
    values = [rng.randint(1, 50) for _ in range(40)]
    fc = FcChild(flash, "--pty")
    conn = _connect(fc)
    try:
        client = FlightComputer(conn)
        client.upload_reference(ref)
        client.set_param("TRIG_COUNT", values[0])
        t_kill = rng.uniform(0.05, 0.6)
        timer = threading.Timer(t_kill, lambda: os.kill(fc.pid, signal.SIGKILL))
        timer.start()
        for v in values[1:]:
            try:
                client.set_param("TRIG_COUNT", v)
            except B2Error:
                break
        timer.join()
    finally:
        conn.close()
        fc.proc.wait(timeout=20)
        fc.stop()
    stored = decode_params_bin((flash / "params.bin").read_bytes())
    value = stored["TRIG_COUNT"]
    result = _restart_check(flash, ref, ref, {"TRIG_COUNT": value})
    return {"seed": seed, "killed_after_s": round(t_kill, 3),
            "params_bin_value_was_sent": value in values, **result}  # fmt: skip


def flight_kill_trial(seed: int, work: Path, *, after_s: float = 0.5) -> dict[str, Any]:
    """A lockstep HIL flight (``groundstation.hil.flight.fly``), b2fc killed ``after_s``
    into FLYING; its flash copied at once and b2fc restarted on the copy."""
    from groundstation.errors import HilError  # noqa: PLC0415
    from groundstation.hil import refsim  # noqa: PLC0415
    from groundstation.hil.flight import FlightConfig, fly, shared_plant  # noqa: PLC0415
    from groundstation.hil.reference import from_bytes  # noqa: PLC0415

    plant = shared_plant()
    data = refsim.simulated_reference(plant, duration_s=1.5)
    ref = from_bytes(data)
    copy = work / f"flash-flight-{seed}"
    state: dict[str, Any] = {}

    def started(fc: Any) -> None:
        state["fc"] = fc

    def on_tick(rec: Any) -> None:
        if rec.act.throttle > 0 and "t_fly" not in state:
            state["t_fly"] = rec.time_usec
        t_fly = state.get("t_fly")
        if t_fly is not None and "killed" not in state and rec.time_usec - t_fly >= after_s * 1e6:
            fc = state["fc"]
            os.kill(fc.pid, signal.SIGKILL)
            fc.proc.wait(timeout=20)
            shutil.copytree(fc.flash_dir, copy)
            state["killed"] = rec.time_usec

    error = None
    try:
        fly(ref, FlightConfig(seed=seed), on_started=started, on_tick=on_tick)
    except HilError as exc:
        error = str(exc)[:120]
    if "killed" not in state:
        raise RuntimeError(  # say why: a flight that ended early, or the link's error
            f"the flight ended before the kill (FLYING from t = {state.get('t_fly')} us; "
            f"error: {error})"
        )
    result = _restart_check(copy, data, data, {"TRIG_COUNT": 3})
    return {"seed": seed, "killed_after_s": after_s, "fly_error": error, **result}


GROUND_CHILD = r"""
import sys
from groundstation.link.connection import Connection
from groundstation.telemetry.tlog import TlogWriter
rec = TlogWriter(sys.argv[2])
conn = Connection(sys.argv[1], 115200, recorder=rec)
conn.open()
conn.wait_heartbeat(15.0)
print("ready", flush=True)
sys.stdin.read()
"""


def ground_kill_trial(seed: int, work: Path, *, record_s: float = 2.0) -> dict[str, Any]:
    """A ground station (Connection + recorder) in a child process, killed mid-recording."""
    log = work / f"ground-{seed}.tlog"
    with FcChild(work / f"flash-ground-{seed}", "--pty") as fc:
        child = subprocess.Popen(
            [sys.executable, "-c", GROUND_CHILD, fc.paths["telemetry"], str(log)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            assert child.stdout is not None
            if child.stdout.readline().strip() != "ready":
                raise RuntimeError("the ground-station child did not start")
            t_kill = record_s + random.Random(seed).uniform(0, 0.5)
            timer = threading.Timer(t_kill, lambda: child.send_signal(signal.SIGKILL))
            timer.start()
            timer.join()
        finally:
            child.kill()
            child.wait(timeout=10)
    report = ReadReport()
    rx = [f for r, f in read_frames(log, report) if r.link == 0 and f.sysid == 1]
    seqs = [f.seq for f in rx]
    gaps = sum((b - a) % 256 != 1 for a, b in itertools.pairwise(seqs))
    return {"seed": seed, "killed_after_s": round(t_kill, 3), "records": report.records,
            "truncated_bytes": report.truncated_bytes, "undecodable": report.undecodable,
            "fc_frames": len(rx), "fc_seq_gaps": gaps,
            "log_bytes": os.path.getsize(log)}  # fmt: skip


def campaign(trials: int, seed: int = 0) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="b2-crash-") as tmp:
        work = Path(tmp)
        rng = random.Random(seed)
        uploads = [upload_kill_trial(seed + k, work, at=rng.choice(
            (0.1, 0.3, 0.5, 0.7, 0.9, 0.99, "activate", "activate", "ack")))
            for k in range(trials)]  # fmt: skip
        params = [param_kill_trial(seed + k, work) for k in range(max(1, trials // 3))]
        flights = [
            flight_kill_trial(seed + k, work, after_s=0.1 + 0.15 * (k % 8))
            for k in range(max(1, trials // 5))
        ]  # fmt: skip (the flight lasts ~1.4 s)
        grounds = [ground_kill_trial(seed + k, work) for k in range(max(1, trials // 5))]
    return {"campaign": "crash (SIGKILL)", "uploads": uploads, "params": params,
            "flights": flights, "ground": grounds}  # fmt: skip
