"""Fuzz slice against the real ``b2fc`` process over its pseudo-terminal.

The same :mod:`~bench.reliability.fuzzgen` chunks as in-process, written to ``b2fc --pty``
(real time); each chunk's closing probe must be answered before the next chunk goes (so
the writer never runs ahead of the line, and every answer proves the process got through
the chunk). A chunk whose probe stays unanswered after three probes of 10 s each is a
hang. Heartbeat gaps are timed on the host clock; the process's RSS is read from
``/proc/PID/status`` along the way. Afterwards ``b2fc`` is stopped with SIGTERM (a crash
would have shown as an early exit) and its flash is checked as in-process.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.reliability import wire
from bench.reliability.fuzz import SIGNING_TS0, fuzz_key, reference, setup_signing_frame
from bench.reliability.fuzzgen import FuzzStream
from bench.reliability.oracle import ParamOracle
from bench.reliability.proc import FcChild, PtyReader, open_raw, write_all
from bench.reliability.rig import OutputTally, decode_params_bin, rss_kib

PROBE_TIMEOUT_S = 10.0


def over_pty(
    frames: int,
    seed: int,
    *,
    signing: bool = False,
    baud: int = 115200,
    chunk: int = 100,
    workdir: Path | None = None,
) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="b2-ptyfuzz-") as tmp:
        work = workdir or Path(tmp)
        return _run(frames, seed, signing=signing, baud=baud, chunk=chunk, work=work)


def _probe_seen(cmd: int) -> Any:
    return lambda t: cmd in t.probes


def _run(
    frames: int, seed: int, *, signing: bool, baud: int, chunk: int, work: Path
) -> dict[str, Any]:
    flash = work / "flash"
    (flash / "ref").mkdir(parents=True, exist_ok=True)
    ref = reference()
    (flash / "ref" / "active.b2r").write_bytes(ref)
    fc = FcChild(flash, "--pty", "--baud", str(baud))
    fd = open_raw(fc.paths["telemetry"])
    reader = PtyReader(fd)
    t0 = time.monotonic()
    try:
        key = fuzz_key(seed) if signing else None
        if not reader.wait_for(lambda t: t.frames["HEARTBEAT"] >= 1, 15.0):
            raise TimeoutError("no heartbeat from b2fc")
        if key is not None:
            write_all(fd, setup_signing_frame(key, SIGNING_TS0))
            if not reader.wait_for(lambda t: any("signing enabled" in x for x in t.texts), 10):
                raise RuntimeError("SETUP_SIGNING not accepted")
        t_sign = time.monotonic()
        stream = FuzzStream(seed, key=key, ts0=SIGNING_TS0 + 1)
        oracle = ParamOracle()
        sent = hangs = retried = refusable = 0
        rss: list[int] = [rss_kib(fc.pid)]
        while sent < frames and fc.alive():
            if key is not None:
                stream.advance_ts(SIGNING_TS0 + int((time.monotonic() - t_sign) * 1e5))
            c = stream.chunk(min(chunk, frames - sent))
            write_all(fd, c.data)
            ok = reader.wait_for(_probe_seen(c.probe), PROBE_TIMEOUT_S)
            tries = 1
            while not ok and tries < 3 and fc.alive():  # its answer may have been dropped
                retried += 1
                data, cmd = stream.probe()
                write_all(fd, data)
                ok = reader.wait_for(_probe_seen(cmd), PROBE_TIMEOUT_S)
                tries += 1
            if not ok:
                hangs += 1
                break
            oracle.apply(c.effects)
            refusable += c.intact_refusable
            sent += len(c.kinds) and sum(v for k, v in c.kinds.items() if k != "effect")
            if len(rss) < 2 or sent % (chunk * 20) == 0:
                rss.append(rss_kib(fc.pid))
        alive = fc.alive()
        rss.append(rss_kib(fc.pid) if alive else -1)
        final = _final(fd, reader, stream, fc) if alive else {}
        wall = time.monotonic() - t0
    finally:
        reader.close()
        code = fc.stop()
        os.close(fd)
    tally: OutputTally = reader.tally
    active = (flash / "ref" / "active.b2r").read_bytes()
    stored = decode_params_bin(p.read_bytes()) if (p := flash / "params.bin").exists() else {}
    defaults = ParamOracle().values
    expected = oracle.values
    return {
        "campaign": "fuzz over pty (b2fc process)" + (" (signing on)" if signing else ""),
        "seed": seed,
        "baud": baud,
        "frames": sent,
        "bytes_out_read": reader.bytes,
        "wall_s": round(wall, 1),
        "crashes": 0 if alive and code == 0 else 1,
        "exit_code": code,
        "stderr": fc.stderr()[-500:] if code else "",
        "hangs": hangs,
        "probes": stream.probes,
        "probe_retries": retried,
        "max_heartbeat_gap_s": round(tally.max_hb_gap_us / 1e6, 3),
        "heartbeats": tally.frames["HEARTBEAT"],
        "rss_kib_start": rss[0],
        "rss_kib_after_warmup": rss[1] if len(rss) > 2 else rss[0],
        "rss_kib_max": max(rss),
        "rss_kib_end": rss[-1],
        "expected_refused_signing": refusable if signing else None,
        "status": final.get("status"),
        "reference_unchanged": hashlib.sha256(active).digest() == hashlib.sha256(ref).digest(),
        "params_flash_match_oracle": all(stored.get(k, v) == v for k, v in expected.items())
        and all(stored.get(k) == v for k, v in expected.items() if v != defaults[k]),
        "params_link_match_oracle": final.get("params") == expected,
        "params_changed_by_deliberate_sets": sum(expected[k] != defaults[k] for k in expected),
    }


def _final(fd: int, reader: PtyReader, stream: FuzzStream, fc: FcChild) -> dict[str, Any]:
    """Parameters read back and one B2_FC_STATUS requested, after the campaign."""
    reader.tally.params.clear()
    msgid, body = wire.pack("PARAM_REQUEST_LIST", 1, 1)
    req = stream.signed(msgid, body) if stream.key is not None else wire.frame_v2(msgid, body)
    status = wire.command_long(512, 52500.0)
    st = stream.signed(*status) if stream.key is not None else wire.frame_v2(*status)
    before = reader.tally.frames["B2_FC_STATUS"]
    write_all(fd, req + st)
    reader.wait_for(lambda t: len(t.params) >= 21 and t.frames["B2_FC_STATUS"] > before, 10.0)
    with reader._cond:
        return {"params": dict(reader.tally.params), "status": dict(reader.tally.status)}
