"""The telemetry link lost mid-flight, against the real ``b2fc`` and a real ground station.

``b2fc --lockstep`` flies with the HIL plant paced to the host clock
(``groundstation.hil.realtime.RealtimePlant``); the ground station is a
``groundstation.link.connection.Connection`` with its ``.tlog`` recorder, reaching ``b2fc``
through :class:`PtyRelay`: a pty pair of our own whose slave is behind a symlink (the
ground's port path). Mid-flight the relay *unplugs* (closes the ground pty: the device
disappears, as a USB cable pulled out); after ``outage_s`` it *replugs* a new pty behind
the same symlink. The Connection must see the error, go LOST, reopen by path and resume
recording, while the flight goes on on board: every tick answered, DONE reached.
"""

from __future__ import annotations

import itertools
import math
import os
import select
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from firmware_emulator.board.pty import PtyPair, open_pty_pair
from groundstation.hil import refsim
from groundstation.hil.flight import shared_plant
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.realtime import RealtimePlant
from groundstation.link.b2_messages import B2Control, B2FcStatus
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.events import (
    EventQueue,
    LinkErrorEvent,
    LinkState,
    LinkStateEvent,
    MessageEvent,
)
from groundstation.telemetry.tlog import ReadReport, TlogWriter, read_frames


class PtyRelay:
    """Forwards bytes between ``b2fc``'s telemetry pty and a ground pty behind ``link``."""

    def __init__(self, fc_path: str, link: Path) -> None:
        self.fc_fd = os.open(fc_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.link = link
        self._lock = threading.Lock()
        self.ground: PtyPair | None = None
        self.dropped = 0
        self.replug()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="relay", daemon=True)
        self._thread.start()

    def replug(self) -> None:
        with self._lock:
            self.ground = open_pty_pair()
            tmp = self.link.with_name(self.link.name + ".new")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self.ground.slave_path)
            os.replace(tmp, self.link)

    def unplug(self) -> None:
        with self._lock:
            if self.ground is not None:
                self.ground.close()
                self.ground = None

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                g = self.ground
                fds = [self.fc_fd] + ([g.master_fd] if g else [])
            readable = select.select(fds, [], [], 0.02)[0]
            with self._lock:
                g = self.ground
                for fd in readable:
                    try:
                        data = os.read(fd, 65536)
                    except (BlockingIOError, OSError):
                        continue
                    if fd == self.fc_fd:
                        if g is None:
                            self.dropped += len(data)
                        else:
                            _write(g.master_fd, data)
                    elif g is not None and fd == g.master_fd:
                        _write(self.fc_fd, data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.unplug()
        os.close(self.fc_fd)


def _write(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            select.select([], [fd], [], 0.01)
            continue
        except OSError:
            return  # the ground pty was unplugged meanwhile
        view = view[n:]


def _next(q: EventQueue, pred: Any, timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ev = q.get(timeout=0.05)
        if ev is not None and pred(ev):
            return ev
    raise TimeoutError(f"{what} not seen within {timeout} s")


def run(outage_s: float = 1.5, seed: int = 1, speed: float = 1.0) -> dict[str, Any]:
    plant = shared_plant()
    ref = refsim.simulated_reference(plant, duration_s=2.5)
    with tempfile.TemporaryDirectory(prefix="b2-linkloss-") as tmp:
        work = Path(tmp)
        log = work / "ground.tlog"
        link = work / "telemetry"
        rt = RealtimePlant(plant, HandLaunch(math.radians(20)), seed=seed, speed=speed)
        with rt, TlogWriter(log) as rec:
            relay = PtyRelay(rt.telemetry_path, link)
            conn = Connection(str(link), lost_after_s=1.0, backoff_s=(0.02, 0.2), recorder=rec)
            try:
                conn.open()
                fc = FlightComputer(conn)
                conn.wait_heartbeat(10.0)
                fc.upload_reference(ref)
                fc.arm()
                with conn.queue() as q:
                    rt.throw()
                    _next(
                        q,
                        lambda e: (
                            isinstance(e, MessageEvent)
                            and isinstance(e.message, B2Control)
                            and e.message.state == 4
                        ),
                        10.0,
                        "FLYING",
                    )
                    d = rt.driver
                    assert d is not None
                    ticks_before = len(d.records)
                    relay.unplug()
                    t_unplug = time.monotonic()
                    err = _next(q, lambda e: isinstance(e, LinkErrorEvent), 5.0, "link error")
                    _next(q, lambda e: isinstance(e, LinkStateEvent)
                          and e.state is LinkState.LOST, 5.0, "LOST")  # fmt: skip
                    while time.monotonic() - t_unplug < outage_s:
                        q.get(timeout=0.05)  # the flight goes on meanwhile
                    ticks_during = len(d.records) - ticks_before
                    relay.replug()
                    _next(q, lambda e: isinstance(e, LinkStateEvent) and e.reconnected,
                                 10.0, "reconnect")  # fmt: skip
                    t_back = time.monotonic()
                    done = _next(
                        q,
                        lambda e: (
                            isinstance(e, MessageEvent)
                            and isinstance(e.message, B2FcStatus)
                            and e.message.state in (5, 6)
                        ),
                        20.0,
                        "DONE",
                    )
                stats = conn.stats()
            finally:
                conn.close()
                relay.close()
            records = rec.records
            acts = [r.time_usec for r in d.records]
        report = ReadReport()
        rows = [(r.time_us, f.message) for r, f in read_frames(log, report) if r.link == 0]
    ctl = [(t, m) for t, m in rows if isinstance(m, B2Control)]
    gaps = [(b[0] - a[0], a[1], b[1]) for a, b in itertools.pairwise(ctl)]
    gap_us, before, after = max(gaps, key=lambda g: g[0])
    return {
        "campaign": "link lost mid-flight (b2fc + realtime plant + Connection)",
        "seed": seed,
        "outage_s": outage_s,
        "link_error": type(err.error).__name__,
        "reconnects": stats.reconnects,
        "reconnect_after_replug_s": round(t_back - t_unplug - outage_s, 3),
        "fc_ticks_during_outage": ticks_during,
        "fc_final_state": done.message.state,
        "ticks_contiguous": all(b - a == 10_000 for a, b in itertools.pairwise(acts)),
        "tlog_records": records,
        "tlog_records_read": report.records,
        "tlog_undecodable": report.undecodable,
        "tlog_gap_s": round(gap_us / 1e6, 3),
        "state_before_gap": before.state,
        "state_after_gap": after.state,
        "t_ref_jump_s": round((after.t_ref_ms - before.t_ref_ms) / 1e3, 3),
        "relay_bytes_dropped": relay.dropped,
        "ground_seq_lost": sum(s.lost for s in stats.sources),
    }
