"""Link benchmark: reference upload and download efficiency at 115200 baud, recorder rate.

The reference is 2,000 samples x 6 channels (48,156 bytes). The figure of merit is
``raw_time / transfer_time`` with ``raw_time = bytes * 10 / baud``: 1.0 would be the file's
bytes alone at the full 8N1 line rate, with no framing and no round trips; MAVLink FTP's
framing caps it at 239 / 266 = 0.898.

* ``upload``: the ground station's sans-I/O client (``groundstation.link.ftp.FtpUpload``)
  against the flight computer's FTP server, parser and serializer over
  ``groundstation.hil.line.DuplexLink`` on a virtual clock, clean and with byte faults.
* ``download``: ``FtpDownload`` (BurstReadFile) against the whole flight computer in this
  process on a virtual clock (``bench/fw_rig.py``: UART pacing, TX queue, telemetry), on
  the ground (telemetry yields to the transfer) and flying (full telemetry: it keeps its
  rates, the burst has the rest).
* ``stock_upload``: pymavlink's ``mavftp.MAVFTP`` (write size 239) putting the table to a
  real ``b2fc`` process over a pseudo-terminal, on the host's clock (real time: machine
  load shows).

Recorder: ``TlogWriter.record`` of B2_CONTROL frames (one ``os.write`` each), and the reader
decoding them back, in messages per second of host time.

bench/ is neither side, so it may import both. Prints one JSON object.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.mavftp import MAVFTP, FtpError

from bench.fw_rig import FirmwareRig, reference_table
from bench.reliability.proc import FcChild
from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mavlink import Dialect, Parser, Serializer
from firmware_emulator.services.ftp import FtpServer
from groundstation.hil.line import DuplexLink, FaultConfig, VirtualClock
from groundstation.link.codec import MavCodec
from groundstation.link.events import MessageEvent
from groundstation.link.ftp import FtpDownload, FtpUpload
from groundstation.telemetry.tlog import TlogWriter, read_frames
from protocols import dialect
from protocols.wire import GCS_COMPID, GCS_SYSID, STAGED_PATH

BAUD = 115200


def _fraction(size: int, seconds: float) -> float:
    return round(size * 10 / BAUD / seconds, 3)


def upload(data: bytes, faults: FaultConfig | None, seed: int, window: int = 6) -> dict[str, Any]:
    clock = VirtualClock()
    link = DuplexLink(BAUD, clock, faults, faults, seed=seed)
    gcs = MavCodec()
    d = Dialect.load()
    fc_parser, fc_ser = Parser(d), Serializer(d, 1, 1)
    with tempfile.TemporaryDirectory() as tmp:
        server = FtpServer(FlashStore(Path(tmp)))
        up = FtpUpload(data, STAGED_PATH, baud=BAUD, window=window)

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
                    sender = (f.sysid, f.compid)
                    reply = server.handle(bytes(f.fields["payload"]), sender, clock.now_us)
                    assert reply is not None  # the upload never bursts
                    link.b.write(
                        fc_ser.pack(
                            "FILE_TRANSFER_PROTOCOL",
                            target_network=0,
                            target_system=GCS_SYSID,
                            target_component=GCS_COMPID,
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
    return {
        "bit_identical": stored == data,
        "upload_s": round(res.elapsed_s, 3),
        "fraction_of_baud_limit": _fraction(len(data), res.elapsed_s),
        "frames_sent": res.frames_sent,
        "retransmissions": res.retransmissions,
        "timeouts": res.timeouts,
        "final_chunk_bytes": res.final_chunk_size,
    }


def download(data: bytes, *, flying: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        rig = FirmwareRig(Path(tmp), baud=BAUD)
        if flying:
            rig.fly(data)
        else:
            rig.run(FtpUpload(data, STAGED_PATH, baud=BAUD))
        rig.received.clear()
        res = rig.run(FtpDownload(STAGED_PATH, baud=BAUD))
        telemetry = {k: v for k, v in sorted(rig.received.items()) if k != "FileTransferProtocol"}
        return {
            "bit_identical": res.data == data,
            "state": rig.state().name,
            "download_s": round(res.elapsed_s, 3),
            "fraction_of_baud_limit": _fraction(len(data), res.elapsed_s),
            "bursts": res.bursts,
            "packets": res.packets,
            "retransmissions": res.retransmissions,
            "telemetry_frames_meanwhile": telemetry,
            "tx_dropped": rig.fw.tx_drops(),
        }


def stock_upload(data: bytes) -> dict[str, Any]:
    """pymavlink's MAVFTP ``put`` to a real b2fc; timed from the put to its own callback."""
    with tempfile.TemporaryDirectory() as tmp:
        local = Path(tmp) / "t.b2r"
        local.write_bytes(data)
        fc = FcChild(Path(tmp) / "flash", "--pty")
        try:
            m = mavutil.mavlink_connection(fc.paths["telemetry"], baud=BAUD, source_system=255)
            m.wait_heartbeat(timeout=30)
            ftp = MAVFTP(m, 1, 1)
            ftp.ftp_settings.write_size = 239
            done: list[float] = []
            t0 = time.monotonic()
            ftp.cmd_put([str(local), STAGED_PATH], callback=lambda n: done.append(time.monotonic()))
            ret = ftp.process_ftp_reply("put", timeout=120)
            m.close()
            stored = (Path(tmp) / "flash" / "ref" / "staged.b2r").read_bytes()
        finally:
            fc.kill()
    if ret.error_code != FtpError.Success or not done:
        return {"error": f"MAVFTP put failed: {ret.error_code}"}
    return {
        "bit_identical": stored == data,
        "upload_s": round(done[0] - t0, 3),
        "fraction_of_baud_limit": _fraction(len(data), done[0] - t0),
        "write_size": 239,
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
    data = reference_table()
    cases = {
        "no_loss": None,
        "byte_drop_1pct": FaultConfig(drop=0.01),
        "byte_loss_1pct_bursts_of_10": FaultConfig(burst_prob=0.001, burst_len=10),
        "byte_drop_1pct_bitflip_0.1pct": FaultConfig(drop=0.01, bitflip=0.001),
    }
    results: dict[str, Any] = {
        "reference_bytes": len(data),
        "baud": BAUD,
        "ftp_framing_limit": round(239 / 266, 3),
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
        "download": {
            "on_the_ground": download(data, flying=False),
            "flying_full_telemetry": download(data, flying=True),
        },
        "stock_pymavlink_upload": stock_upload(data),
        "recorder": recorder_rate(),
        "host": {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)},
    }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
