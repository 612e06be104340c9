"""Fuzz campaign: hostile telemetry-link traffic against the flight computer.

In-process (the bulk): :class:`~bench.reliability.rig.InProcessFc` fed chunks of
:mod:`bench.reliability.fuzzgen` traffic, each closed by a probe whose answer must come
back; the UART paces every byte at the link's baud. Over a pty (a slice): the real
``b2fc`` process, its heartbeats timed on the host clock and its RSS read from /proc
(:mod:`bench.reliability.ptyfuzz`).

After a campaign: the active reference is byte-identical to the one loaded before it, the
parameters (RAM, ``/params.bin`` decoded independently, and read back over the link) equal
the oracle's (defaults + the deliberate in-range sets), the signing key is unchanged.

With ``hil=True`` the HIL link is fuzzed too (``fuzzhil``). With ``flash_faults="any"`` each
chunk without deliberate parameter sets may arm one flash fault (ENOSPC, EIO, ENOTDIR) on any
operation and path in the flight computer's fault plan; with ``"params"`` each chunk with
deliberate sets arms one on the writes of ``/params.bin``, and the oracle expects the set it
refuses to have changed nothing. After any campaign the dispatch guard must have counted no
unexpected failure (a traceback in the flight computer is a bug: ``guard_failed``, with the
first tracebacks).

``python -m bench.reliability fuzz --frames 1000000`` prints one JSON object.
"""

from __future__ import annotations

import errno
import faulthandler
import hashlib
import logging
import math
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.reliability import wire
from bench.reliability.fuzzgen import FuzzStream
from bench.reliability.oracle import ParamOracle
from bench.reliability.rig import InProcessFc, decode_params_bin, rss_kib
from protocols import b2r

SIGNING_TS0 = 300_000_000_000  # 2015 + ~35 days, in 10 us units: any start works
HANG_S = 120.0  # one chunk taking longer than this is a hang (the watchdog dumps stacks)


def reference(n: int = 400) -> bytes:
    cols = {
        "time": [k / 100 for k in range(n)],
        "pitch": [0.3 * math.sin(k / 30) for k in range(n)],
        "alt": [0.005 * k for k in range(n)],
        "tail": [0.02] * n,
        "throttle": [0.9] * n,
    }
    return b2r.encode(b2r.from_columns(cols, 10_000))


def fuzz_key(seed: int) -> bytes:
    return hashlib.sha256(f"b2 fuzz campaign {seed}".encode()).digest()


def setup_signing_frame(key: bytes, ts0: int) -> bytes:
    return wire.frame_v2(*wire.pack("SETUP_SIGNING", ts0, 1, 1, key))


def inprocess(
    frames: int,
    seed: int,
    *,
    signing: bool = False,
    chunk: int = 200,
    workdir: Path | None = None,
    baud: int = 115200,
    hil: bool = False,
    flash_faults: str | None = None,
) -> dict[str, Any]:
    """Run ``frames`` items of fuzz traffic in-process; returns the campaign's figures."""
    with tempfile.TemporaryDirectory(prefix="b2-fuzz-", dir=_shm()) as tmp:
        work = workdir or Path(tmp)
        opts = _Options(signing, chunk, baud, hil, flash_faults)
        with _GuardLog() as log:
            return {**_inprocess(frames, seed, opts, work=work), **log.report()}


@dataclass(frozen=True)
class _Options:
    signing: bool
    chunk: int
    baud: int
    hil: bool
    flash_faults: str | None


class _GuardLog(logging.Handler):
    """The flight computer's log during a campaign: refusals counted, the first few
    tracebacks of unexpected failures kept (bugs), nothing printed."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.refusals = 0
        self.tracebacks: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info is None:
            self.refusals += 1
        elif len(self.tracebacks) < 5:
            self.tracebacks.append(logging.Formatter().format(record))

    def __enter__(self) -> _GuardLog:
        log = logging.getLogger("firmware_emulator")
        self._saved = (log.propagate, log.level)
        log.addHandler(self)
        log.propagate = False
        log.setLevel(logging.WARNING)
        return self

    def __exit__(self, *exc: object) -> None:
        log = logging.getLogger("firmware_emulator")
        log.removeHandler(self)
        log.propagate, level = self._saved
        log.setLevel(level)

    def report(self) -> dict[str, Any]:
        return {"guard_log_refusals": self.refusals, "guard_tracebacks": self.tracebacks}


def _shm() -> str | None:
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() else None


def _inprocess(frames: int, seed: int, opts: _Options, *, work: Path) -> dict[str, Any]:
    signing, chunk, baud = opts.signing, opts.chunk, opts.baud
    flash = work / "flash"
    (flash / "ref").mkdir(parents=True, exist_ok=True)
    ref = reference()
    (flash / "ref" / "active.b2r").write_bytes(ref)
    rig = InProcessFc(flash, baud=baud)
    rig.step()
    assert rig.fw.refstore.identity == b2r.identity(ref), "the campaign's reference did not load"
    key = fuzz_key(seed) if signing else None
    if key is not None:
        rig.send(setup_signing_frame(key, SIGNING_TS0))
        rig.run_until_idle()
        if rig.fw.signing.config is None:
            raise RuntimeError("SETUP_SIGNING was not accepted")
    signing_bin = (flash / "signing.bin").read_bytes() if signing else None
    stream = FuzzStream(seed, key=key, ts0=SIGNING_TS0 + 1, reference=ref, hil=opts.hil,
                        flash_faults=opts.flash_faults)  # fmt: skip
    oracle = ParamOracle()
    kinds: dict[str, int] = {}
    sent = refusable = replays = probes_missed = 0
    faults_armed = faults_fired = params_refused_by_flash = oracle_fault_mismatch = 0
    fired_on: dict[str, int] = {}
    crash: dict[str, Any] | None = None
    rss: list[tuple[int, int]] = [(0, rss_kib())]
    wall0 = time.perf_counter()
    next_sample = 10_000
    while sent < frames and crash is None:
        n = min(chunk, frames - sent)
        if key is not None:  # our stream's timestamps follow the board clock (10 us units)
            stream.advance_ts(SIGNING_TS0 + rig.now_us // 10)
        c = stream.chunk(n)
        fault = None
        if c.fault is not None:
            f = c.fault
            fault = rig.faults.add(f.errno, ops=f.ops, path=f.path, skip=f.skip)
            faults_armed += 1
        faulthandler.dump_traceback_later(HANG_S, exit=True)
        try:
            rig.send_hil(c.hil)
            rig.send(c.data)
            if not rig.run_until_idle(c.probe):
                probes_missed += 1
        except Exception as exc:  # a crash: keep the input that caused it
            path = work / f"crash-{seed}-{sent}.bin"
            path.write_bytes(c.data)
            crash = {"error": repr(exc), "at_frame": sent, "input": str(path),
                     "traceback": traceback.format_exc(limit=6)}  # fmt: skip
        finally:
            faulthandler.cancel_dump_traceback_later()
        failed_write = None
        if fault is not None:
            faults_fired += fault.fired
            for op, path, err in rig.faults.log:
                where = f"{op.value} {path} {errno.errorcode[err]}"
                fired_on[where] = fired_on.get(where, 0) + 1
            rig.faults.log.clear()
            rig.faults.clear()
            if c.effects:  # a fault on /params.bin: the skip-th value-changing set refused
                failed_write = c.fault.skip if c.fault is not None else None
        writes = oracle.apply(c.effects, failed_write=failed_write)
        if failed_write is not None and fault is not None:
            hit = writes > failed_write
            params_refused_by_flash += hit
            oracle_fault_mismatch += hit != bool(fault.fired)
        for k, v in c.kinds.items():
            kinds[k] = kinds.get(k, 0) + v
        refusable += c.intact_refusable
        replays += c.replays
        sent += n
        if sent >= next_sample:
            rss.append((sent, rss_kib()))
            next_sample += max(10_000, frames // 20)
    wall = time.perf_counter() - wall0
    rss.append((sent, rss_kib()))
    checks = _final_checks(rig, stream, oracle, ref, flash, signing_bin) if crash is None else {}
    tp = rig.fw.telem_parser.counters
    out = rig.out
    warm = rss[1][1] if len(rss) > 2 else rss[0][1]
    return {
        "campaign": "fuzz in-process" + (" (signing on)" if signing else ""),
        "seed": seed,
        "frames": sent,
        "bytes_in": rig.fw.telem_uart.rx_bytes,
        "board_s": round(rig.now_us / 1e6, 1),
        "wall_s": round(wall, 1),
        "kinds": kinds,
        "crashes": 0 if crash is None else 1,
        "crash": crash,
        "hangs": 0,  # a hang ends the process through the watchdog (stacks on stderr)
        "probes": stream.probes,
        "probes_unanswered": probes_missed,
        "max_heartbeat_gap_s": round(out.max_hb_gap_us / 1e6, 3),
        "heartbeats": out.frames["HEARTBEAT"],
        "rss_kib_start": rss[0][1],
        "rss_kib_after_warmup": warm,
        "rss_kib_end": rss[-1][1],
        "rss_growth_after_warmup_kib": rss[-1][1] - warm,
        "parser": {k: getattr(tp, k) for k in tp.__dataclass_fields__},
        "expected_refused_signing": refusable if signing else None,
        "replays_sent": replays if signing else None,
        "wrong_target_ignored": rig.fw.wrong_target,
        "uart_overruns": rig.fw.telem_uart.overruns,
        "tx_dropped": rig.fw.telem_uart.tx_dropped,
        "tx_dropped_priority": rig.fw.telem_uart.tx_dropped_priority,
        "replies": dict(out.frames),
        "ftp_replies": dict(out.ftp),
        "command_ack_results": {str(k): v for k, v in sorted(out.acks.items())},
        "statustext_kinds": len(out.texts),
        "deliberate_param_sets": kinds.get("effect", 0),
        "services": rig.fw.service_totals(),  # summed over every boot
        "guard_refused": dict(rig.fw.guard.counters.refused),
        "guard_failed": dict(rig.fw.guard.counters.failed),  # unexpected: bugs, must be {}
        "hil_pairs_refused": rig.fw.timebase.refused,
        "flash_faults_armed": faults_armed,
        "flash_faults_fired": faults_fired,
        "flash_faults_fired_on": fired_on,  # "operation path errno": times
        "params_refused_by_flash": params_refused_by_flash,
        "oracle_fault_mismatch": oracle_fault_mismatch,  # the oracle's prediction vs the plan
        "boots": rig.fw.boots,
        "files_in_ref": len(list((flash / "ref").iterdir())),
        **checks,
    }


def _final_checks(  # noqa: PLR0917
    rig: InProcessFc,
    stream: FuzzStream,
    oracle: ParamOracle,
    ref: bytes,
    flash: Path,
    signing_bin: bytes | None,
) -> dict[str, Any]:
    """Reference, parameters and key after the campaign, each read two ways."""
    rig.out.params.clear()
    data, cmd = stream.probe()
    msgid, body = wire.pack("PARAM_REQUEST_LIST", 1, 1)
    req = stream.signed(msgid, body) if stream.key is not None else wire.frame_v2(msgid, body)
    status = wire.command_long(512, 52500.0)  # REQUEST_MESSAGE B2_FC_STATUS
    st = stream.signed(*status) if stream.key is not None else wire.frame_v2(*status)
    rig.send(data + req + st)
    rig.run_until_idle(cmd)
    rig.run_until_idle(max_extra_us=1_000_000)
    for _ in range(20):
        rig.step()
    active = (flash / "ref" / "active.b2r").read_bytes()
    stored = decode_params_bin(p.read_bytes()) if (p := flash / "params.bin").exists() else {}
    expected = oracle.values
    changed = {k: v for k, v in expected.items() if v != ParamOracle().values[k]}
    return {
        "reference_unchanged": hashlib.sha256(active).digest() == hashlib.sha256(ref).digest()
        and rig.fw.refstore.identity == b2r.identity(ref),
        "params_ram_match_oracle": dict(rig.fw.params.values) == expected,
        "params_flash_match_oracle": all(stored.get(k, v) == v for k, v in expected.items())
        and all(stored.get(k) == v for k, v in changed.items()),
        "params_link_match_oracle": rig.out.params == expected,
        "params_changed_by_deliberate_sets": len(changed),
        "signing_key_unchanged": None
        if signing_bin is None
        else (flash / "signing.bin").read_bytes()[:32] == signing_bin[:32],
        "status_rx_bad_signature": rig.out.status.get("rx_bad_signature"),
        "status_signing": rig.out.status.get("signing"),
    }
