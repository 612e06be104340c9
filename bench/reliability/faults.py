"""Faults campaign: uploads and flights through a damaged line, and the link lost mid-flight.

Everything runs on :class:`~bench.reliability.vrig.VirtualBench` (one virtual clock, the
firmware in-process, ``groundstation.hil.line`` LinkModels with seeded faults both ways):

* **upload**: the previous reference is active; the ground's FTP upload (adaptive chunks,
  pipelined writes, CRC32 check) then ``MAV_CMD_B2_ACTIVATE_REFERENCE`` through the faulty
  line. Outcome ``ok`` (the new table active and in flash), ``failed`` (the ground raised;
  the old table still active and in flash) or ``mixed`` (anything else: must never happen).
* **flight**: heartbeat, all parameters, arm through the faulty line, throw, fly the
  reference to DONE, recording a .tlog. The flight computer must finish on board whatever
  the line does; the ground's frame loss is compared with what independent byte faults
  predict, ``1 - (1 - p)^n`` for an ``n``-byte frame (drops and flips alike).
* **cut**: the same flight with the line dead both ways for ``cut_s`` while FLYING.

Fault kinds at rate ``r``: ``drop`` (each byte lost with probability r), ``flip`` (one bit
of a byte inverted), ``burst`` (bursts of 10 lost bytes starting with probability r/10:
r of the bytes lost).
"""

from __future__ import annotations

import itertools
import math
import statistics
import tempfile
from pathlib import Path
from typing import Any

from bench.reliability.vrig import VirtualBench
from groundstation.errors import B2Error, LinkTimeout
from groundstation.hil.ground import Step, WaitHeartbeat
from groundstation.hil.line import FaultConfig
from groundstation.link import commands
from groundstation.link.ftp import FtpUpload
from groundstation.link.params import ParamReadAll
from groundstation.telemetry.tlog import ReadReport, TlogWriter, read_frames
from protocols import b2r

STAGED = "/ref/staged.b2r"
B2_CONTROL_BYTES = 12 + 50  # header+CRC and payload of B2_CONTROL (unsigned)
BURST_LEN = 10


def table(n: int, phase: float = 0.0) -> bytes:
    cols = {
        "time": [k / 100 for k in range(n)],
        "pitch": [0.3 + 0.1 * math.sin(k / 20 + phase) for k in range(n)],
        "alt": [0.004 * k for k in range(n)],
        "climb": [0.4] * n,
        "tail": [0.05 * math.cos(k / 30) for k in range(n)],
        "throttle": [0.9] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


def faults(kind: str, rate: float) -> FaultConfig | None:
    if rate <= 0:
        return None
    if kind == "drop":
        return FaultConfig(drop=rate)
    if kind == "flip":
        return FaultConfig(bitflip=rate)
    if kind == "burst":
        return FaultConfig(burst_prob=rate / BURST_LEN, burst_len=BURST_LEN)
    raise ValueError(f"unknown fault kind {kind!r}")


def _bench(work: Path, old: bytes, f: FaultConfig | None, seed: int, **kw: Any) -> VirtualBench:
    flash = work / "flash"
    (flash / "ref").mkdir(parents=True, exist_ok=True)
    (flash / "ref" / "active.b2r").write_bytes(old)
    return VirtualBench(flash, faults_up=f, faults_down=f, seed=seed, **kw)


def upload_trial(
    kind: str, rate: float, seed: int, *, n_samples: int = 300, max_s: float = 300.0
) -> dict[str, Any]:
    old, new = table(100), table(n_samples, phase=1.0)
    with tempfile.TemporaryDirectory(prefix="b2-upload-") as tmp:
        vb = _bench(Path(tmp), old, faults(kind, rate), seed)
        up = FtpUpload(new, STAGED, baud=115200)
        steps: list[Step] = [("hb", WaitHeartbeat(10.0)), ("upload", up),
                 ("activate", commands.activate_reference(b2r.identity(new)))]  # fmt: skip
        error = None
        t0 = 0.0
        confirmed_by_status = False
        try:
            vb.run(steps[:1], 60.0)
            t0 = vb.t_us / 1e6
            vb.run(steps[1:2], max_s)
            try:
                vb.run(steps[2:], 30.0)
            except LinkTimeout:  # ACKs lost: the status stream says whether it happened
                confirmed_by_status = _status_confirms(vb, b2r.identity(new))
                if not confirmed_by_status:
                    raise
        except (B2Error, TimeoutError) as exc:
            error = f"{type(exc).__name__}: {str(exc)[:120]}"
        active = (Path(tmp) / "flash" / "ref" / "active.b2r").read_bytes()
        crc = vb.fw.refstore.identity
    flash = "new" if active == new else "old" if active == old else "MIXED"
    ram_matches = crc == b2r.identity(active)
    if error is None and flash == "new" and ram_matches:
        outcome = "ok"
    elif error is not None and flash == "old" and ram_matches:
        outcome = "failed"
    elif error is not None and flash == "new" and ram_matches:
        outcome = "activated, not confirmed"  # the ground said failed; the table is whole
    else:
        outcome = "mixed"
    return {
        "kind": kind,
        "rate": rate,
        "seed": seed,
        "bytes": len(new),
        "outcome": outcome,
        "flash": flash,
        "confirmed_by_status": confirmed_by_status,
        "error": error,
        "virtual_s": round(vb.t_us / 1e6 - t0, 2),
        "retransmissions": up.retransmissions,
        "frames_sent": up.frames_sent,
        "final_chunk": up.sizer.size if hasattr(up.sizer, "size") else None,
    }


def _status_confirms(vb: VirtualBench, identity: int, within_s: float = 2.0) -> bool:
    """As the ground's client does: B2_FC_STATUS reporting the table ``identity`` active."""
    end = vb.t_us + within_s * 1e6
    while vb.t_us < end:
        vb.tick()
        st = vb.session.observer.status
        if st is not None and st.ref_id == identity:
            return True
    return False


def upload_sweep(
    rates: list[tuple[str, float]], seeds: int, *, n_samples: int = 300, max_s: float = 300.0
) -> list[dict[str, Any]]:
    rows = []
    for kind, rate in rates:
        trials = [upload_trial(kind, rate, s, n_samples=n_samples, max_s=max_s)
                  for s in range(seeds)]  # fmt: skip
        ok = [t for t in trials if t["outcome"] == "ok"]
        rows.append(
            {
                "kind": kind,
                "rate": rate,
                "bytes": trials[0]["bytes"],
                "trials": len(trials),
                "ok": len(ok),
                "failed_old_kept": sum(t["outcome"] == "failed" for t in trials),
                "activated_not_confirmed": sum(
                    t["outcome"] == "activated, not confirmed" for t in trials
                ),
                "confirmed_by_status": sum(t["confirmed_by_status"] for t in trials),
                "mixed": sum(t["outcome"] == "mixed" for t in trials),
                "median_virtual_s": statistics.median(t["virtual_s"] for t in ok) if ok else None,
                "line_efficiency": round(
                    trials[0]["bytes"]
                    * 10
                    / 115200
                    / statistics.median(t["virtual_s"] for t in ok),
                    3,
                )
                if ok
                else None,
                "errors": sorted({t["error"].split(":")[0] for t in trials if t["error"]}),
            }
        )
    return rows


def flight_trial(
    kind: str, rate: float, seed: int, *, cut_s: float = 0.0, ref_samples: int = 300
) -> dict[str, Any]:
    """Set up, arm, throw and fly one reference through the faulty line (see module doc)."""
    ref = table(ref_samples)
    with tempfile.TemporaryDirectory(prefix="b2-flight-") as tmp:
        log = Path(tmp) / "flight.tlog"
        with TlogWriter(log) as rec:
            vb = _bench(Path(tmp), ref, faults(kind, rate), seed, recorder=rec)
            try:
                vb.run([("hb", WaitHeartbeat(10.0)), ("params", ParamReadAll()),
                        ("arm", commands.arm(True))], 120.0)  # fmt: skip
            except B2Error as exc:  # the ground gave up (retries spent): nothing was flown
                return {"kind": kind, "rate": rate, "seed": seed, "cut_s": cut_s,
                        "setup_error": f"{type(exc).__name__}: {exc}"[:160],
                        "fc_final_state": vb.fw.core_state.fc_state}  # fmt: skip
            vb.ticks(0.3)
            vb.throw()
            t_fly = None
            cut_at = None
            for _ in range(round((ref_samples / 100 + 3.0) * 100)):
                vb.tick()
                state = vb.fw.core_state.fc_state
                if state == 4 and t_fly is None:
                    t_fly = vb.t_us
                if t_fly is not None and cut_s and cut_at is None and vb.t_us - t_fly > 500_000:
                    vb.cut, cut_at = True, vb.t_us
                if cut_at is not None and vb.cut and vb.t_us - cut_at >= cut_s * 1e6:
                    vb.cut = False
                if state in (5, 6) and not vb.cut:
                    break
            vb.ticks(1.0)
            vb.drain()  # what is still on the line arrives; nothing new is sent
            records = rec.records
        report = ReadReport()
        rows = list(read_frames(log, report))
    sent = vb.fc_out.frames["B2_CONTROL"]
    got = vb.ground.received.get("B2Control", 0)
    gap = _largest_gap_s([r.time_us for r, _ in rows if r.link == 0])
    return {
        "kind": kind,
        "rate": rate,
        "seed": seed,
        "cut_s": cut_s,
        "setup_error": None,
        "fc_final_state": vb.fw.core_state.fc_state,
        "flew": 4 in vb.states,
        "fc_ticks": vb.fw.ticks,
        "actuator_answers_missing": vb.act_missing,
        "b2_control_sent": sent,
        "b2_control_received": got,
        "b2_control_loss": round(1 - got / sent, 4) if sent else None,
        "b2_control_loss_predicted": None if cut_s else round(_predicted_loss(kind, rate), 4),
        "seq_lost": vb.ground.seq.lost,
        "frames_sent_by_fc": sum(vb.fc_out.frames.values()),
        "frames_received": sum(vb.ground.received.values()),
        "tlog_records_written": records,
        "tlog_records_read": report.records,
        "tlog_undecodable": report.undecodable,
        "tlog_truncated_bytes": report.truncated_bytes,
        "largest_rx_gap_s": gap,
        "tx_dropped": vb.fw.tx_drops(),
    }


def _predicted_loss(kind: str, rate: float, n: int = B2_CONTROL_BYTES) -> float:
    """Independent faults per byte: a frame of n bytes survives with (1 - p)^n. Bursts of
    L lost bytes starting with probability q per byte: a frame is hit when one starts in
    it or in the L - 1 bytes before it, 1 - (1 - q)^(n + L - 1)."""
    if kind == "burst":
        return 1 - (1 - rate / BURST_LEN) ** (n + BURST_LEN - 1)
    return 1 - (1 - rate) ** n


def _largest_gap_s(times_us: list[int]) -> float:
    if len(times_us) < 2:
        return 0.0
    return round(max(b - a for a, b in itertools.pairwise(times_us)) / 1e6, 3)
