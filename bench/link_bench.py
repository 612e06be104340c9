"""Link benchmark: reference upload efficiency on a virtual 115200 baud line, recorder rate.

Upload: the ground station's sans-I/O FTP client (``groundstation.link.ftp.FtpUpload``)
against the flight computer's own FTP server, parser and serializer
(``firmware_emulator.services.ftp_server``, ``firmware_emulator.mavlink``) over
``groundstation.hil.line.DuplexLink`` on a ``VirtualClock``. bench/ is neither side, so it may
import both. The reference is 2,000 samples x 6 channels (48,156 bytes). The figure of
merit is ``raw_time / upload_time`` with ``raw_time = bytes * 10 / baud``: 1.0 would be
the file's bytes alone at the full 8N1 line rate, with no framing and no round trips.

Recorder: ``TlogWriter.record`` of B2_CONTROL frames (one ``os.write`` each), and the
reader decoding them back, in messages per second of host time.

Prints one JSON object.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mavlink import Dialect, Parser, Serializer
from firmware_emulator.services.ftp_server import FtpServer
from groundstation.hil.line import DuplexLink, FaultConfig, VirtualClock
from groundstation.link.codec import MavCodec
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import FtpUpload
from groundstation.telemetry.tlog import TlogWriter, read_frames
from protocols import b2r, dialect

BAUD = 115200
PATH = "/ref/staged.b2r"


def reference_bytes() -> bytes:
    n = 2000
    cols = {
        "time": [k * 0.01 for k in range(n)],
        "pitch": [0.35 + 0.1 * math.sin(k / 8) for k in range(n)],
        "alt": [0.002 * k for k in range(n)],
        "climb": [0.2] * n,
        "tail": [0.1 * math.cos(k / 50) for k in range(n)],
        "throttle": [0.8] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


def upload(data: bytes, faults: FaultConfig | None, seed: int, window: int = 6) -> dict[str, Any]:
    clock = VirtualClock()
    link = DuplexLink(BAUD, clock, faults, faults, seed=seed)
    gcs = MavCodec()
    d = Dialect.load()
    fc_parser, fc_ser = Parser(d), Serializer(d, 1, 1)
    with tempfile.TemporaryDirectory() as tmp:
        server = FtpServer(FlashStore(Path(tmp)))
        up = FtpUpload(data, PATH, baud=BAUD, window=window)

        def now() -> float:
            return clock.now_us / 1e6

        for m in up.start(now()):
            link.a.write(gcs.encode(m))
        while not up.done:
            dl = up.deadline
            times = [t for t in (link.next_arrival_us(), dl and math.ceil(dl * 1e6)) if t]
            clock.advance_to(min(times))
            for f in fc_parser.feed(link.b.read()):
                if f.name == "FILE_TRANSFER_PROTOCOL":
                    reply = server.handle(bytes(f.fields["payload"]))
                    link.b.write(
                        fc_ser.pack(
                            "FILE_TRANSFER_PROTOCOL",
                            target_network=0,
                            target_system=255,
                            target_component=190,
                            payload=reply,
                        )
                    )
            out: list[Any] = []
            for fr in gcs.feed(link.a.read()):
                out.extend(up.handle(MessageEvent.from_frame(fr, now()), now()))
            if not up.done:
                out.extend(up.poll(now()))
            for m in out:
                link.a.write(gcs.encode(m))
        res = up.result()
        stored = (Path(tmp) / "ref" / "staged.b2r").read_bytes()
    raw_time = len(data) * 10 / BAUD
    return {
        "bit_identical": stored == data,
        "upload_s": round(res.elapsed_s, 3),
        "raw_time_s": round(raw_time, 3),
        "fraction_of_baud_limit": round(raw_time / res.elapsed_s, 3),
        "frames_sent": res.frames_sent,
        "retransmissions": res.retransmissions,
        "timeouts": res.timeouts,
        "final_chunk_bytes": res.final_chunk_size,
    }


def recorder_rate(n: int = 100_000) -> dict[str, float]:
    m = dialect.load()
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for k in range(256):
        f = [k, k, k, k * 3, -k, k * 7, 0, 1, 2, 3, 4, 1500, 1500, 1800, 4, 0]
        frames.append(bytes(m.MAVLink_b2_control_message(*f).pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.tlog"
        rec = TlogWriter(path)
        t0 = time.perf_counter()
        for k in range(n):
            rec.record(frames[k & 255], 0, 1_700_000_000_000_000 + 10_000 * k)
        t1 = time.perf_counter()
        rec.close()
        size = path.stat().st_size
        t2 = time.perf_counter()
        count = sum(1 for _ in read_frames(path))
        t3 = time.perf_counter()
    assert count == n
    return {
        "messages": n,
        "record_msgs_per_s": round(n / (t1 - t0)),
        "record_mb_per_s": round(size / (t1 - t0) / 1e6, 1),
        "read_decode_msgs_per_s": round(n / (t3 - t2)),
    }


def main() -> None:
    data = reference_bytes()
    cases = {
        "no_loss": None,
        "byte_drop_1pct": FaultConfig(drop=0.01),
        "byte_loss_1pct_bursts_of_10": FaultConfig(burst_prob=0.001, burst_len=10),
        "byte_drop_1pct_bitflip_0.1pct": FaultConfig(drop=0.01, bitflip=0.001),
    }
    results: dict[str, Any] = {
        "reference_bytes": len(data),
        "baud": BAUD,
        "upload": {name: upload(data, f, seed=1) for name, f in cases.items()},
        # best possible goodput of any FTP chunk size when each byte is lost independently
        # with p = 1 %: max_d d / (d + 27) * 0.99 ** (d + 54) (27 framing bytes each way)
        "iid_1pct_drop_upper_bound": round(
            max(d / (d + 27) * 0.99 ** (d + 54) for d in range(1, 240)), 3
        ),
        "upload_no_loss_by_window": {
            str(w): upload(data, None, seed=1, window=w)["fraction_of_baud_limit"]
            for w in (1, 2, 4, 6, 8)
        },
        "recorder": recorder_rate(),
        "host": {"cpus": os.cpu_count()},
    }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
