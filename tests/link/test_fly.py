"""``b2gs fly`` end to end: b2fc with the HIL plant (the hil package's RealtimePlant), the
command in a child process, the throw when it says it is armed."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.hil import refsim
from groundstation.hil.flight import shared_plant
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.realtime import RealtimePlant
from groundstation.link.b2_messages import B2Control
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.telemetry.export import load_tables
from groundstation.telemetry.tlog import read_frames

pytestmark = pytest.mark.slow


def test_fly_records_the_flight_until_done(tmp_path: Path) -> None:
    plant = shared_plant()
    ref = refsim.simulated_reference(plant, duration_s=0.8)
    log = tmp_path / "flight.tlog"
    with RealtimePlant(plant, HandLaunch(math.radians(20)), seed=3, speed=2.0) as rt:
        with Connection(rt.telemetry_path, 115200) as conn:
            conn.wait_heartbeat(5.0)
            FlightComputer(conn).upload_reference(ref)
        fly = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "groundstation.cli",
                "fly",
                "--port",
                rt.telemetry_path,
                "--log",
                str(log),
                "--timeout",
                "10",
                "--wait",
                "30",
                "--max-flight",
                "30",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert fly.stdout is not None
        first = fly.stdout.readline()
        assert first.startswith("armed; recording to"), (
            first + fly.stderr.read() if fly.stderr else ""
        )
        rt.throw()
        out, err = fly.communicate(timeout=120)
    assert fly.returncode == 0, err
    assert "launch detected: flying" in out and "flight DONE: faults none" in out
    assert "RMS pitch error" in out and f"log {log}" in out
    ticks = [f.message for _, f in read_frames(log) if isinstance(f.message, B2Control)]
    flying = [t for t in ticks if t.state == 4]
    assert len(flying) > 20 and flying[-1].t_ref_ms > flying[0].t_ref_ms
    tables = load_tables(log)
    assert {"B2_CONTROL", "B2_FC_STATUS", "HEARTBEAT", "COMMAND_ACK"} <= set(tables)
