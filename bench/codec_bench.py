"""Parse and pack rates of the flight computer's MAVLink codec against pymavlink's.

Both codecs handle the same stream in the same run: a HIL-link / telemetry mix
(HIL_SENSOR, HIL_STATE_QUATERNION, B2_CONTROL three times each, then one each of
HEARTBEAT, PARAM_VALUE and FILE_TRANSFER_PROTOCOL per cycle), fed in 64-byte chunks as a
UART driver would read them. Prints one JSON object: messages/s (median of the repetitions)
and the ratios ours / pymavlink.

    python bench/codec_bench.py [--messages N] [--reps R] [--chunk BYTES]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

from firmware_emulator.mavlink import Dialect, Parser, Serializer
from protocols import dialect as b2

CYCLE = ["HIL_SENSOR", "HIL_STATE_QUATERNION", "B2_CONTROL"] * 3 + [
    "HEARTBEAT",
    "PARAM_VALUE",
    "FILE_TRANSFER_PROTOCOL",
]


def random_fields(dialect: Dialect, name: str, rng: random.Random) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dialect.by_name[name].fields:
        if f.type == "char":
            out[f.name] = bytes(rng.randrange(65, 91) for _ in range(rng.randrange(1, 12)))
        elif f.type in ("float", "double"):
            vals = [round(rng.uniform(-100, 100), 3) for _ in range(f.array_length or 1)]
            out[f.name] = vals if f.array_length else vals[0]
        else:
            assert f.minimum is not None and f.maximum is not None
            hi = min(f.maximum, 100_000)
            vals = [rng.randint(max(f.minimum, -hi), hi) for _ in range(f.array_length or 1)]
            out[f.name] = vals if f.array_length else vals[0]
    if name == "FILE_TRANSFER_PROTOCOL":  # a typical FTP data packet: 239 bytes used
        out["payload"] = [rng.randrange(256) for _ in range(239)] + [0] * 12
    return out


def median_rate(fn: Callable[[], int], reps: int) -> float:
    rates = []
    for _ in range(reps):
        t0 = time.perf_counter()
        count = fn()
        rates.append(count / (time.perf_counter() - t0))
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=6000)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--chunk", type=int, default=64)
    args = ap.parse_args(argv)

    dialect = Dialect.load()
    mod = b2.load()
    rng = random.Random(1)
    msgs = [(n, random_fields(dialect, n, rng)) for n in (CYCLE * (args.messages // len(CYCLE)))]
    classes = {n: getattr(mod, f"MAVLink_{n.lower()}_message") for n in set(CYCLE)}

    def pack_ours() -> int:
        ser = Serializer(dialect, 1, 1)
        for name, fields in msgs:
            ser.pack(name, **fields)
        return len(msgs)

    def pack_pymavlink() -> int:
        mav = mod.MAVLink(None, 1, 1)
        for name, fields in msgs:
            classes[name](**fields).pack(mav)
            mav.seq = (mav.seq + 1) % 256
        return len(msgs)

    ser = Serializer(dialect, 1, 1)
    stream = b"".join(ser.pack(name, **fields) for name, fields in msgs)
    chunks = [stream[i : i + args.chunk] for i in range(0, len(stream), args.chunk)]

    def parse_ours() -> int:
        p = Parser(dialect)
        count = 0
        for c in chunks:
            count += len(p.feed(c))
        assert count == len(msgs), count
        return count

    def parse_pymavlink() -> int:
        mav = mod.MAVLink(None, 255, 190)
        count = 0
        for c in chunks:
            got = mav.parse_buffer(c)
            if got:
                count += len(got)
        assert count == len(msgs), count
        return count

    parse_ours()  # warm-up (dialect caches, bytecode)
    parse_pymavlink()
    rates = {
        "parse_ours_msgs_per_s": median_rate(parse_ours, args.reps),
        "parse_pymavlink_msgs_per_s": median_rate(parse_pymavlink, args.reps),
        "pack_ours_msgs_per_s": median_rate(pack_ours, args.reps),
        "pack_pymavlink_msgs_per_s": median_rate(pack_pymavlink, args.reps),
    }
    result = {
        "messages": len(msgs),
        "stream_bytes": len(stream),
        "chunk_bytes": args.chunk,
        "reps": args.reps,
        **{k: round(v) for k, v in rates.items()},
        "parse_ratio": round(
            rates["parse_ours_msgs_per_s"] / rates["parse_pymavlink_msgs_per_s"], 2
        ),
        "pack_ratio": round(rates["pack_ours_msgs_per_s"] / rates["pack_pymavlink_msgs_per_s"], 2),
        "python": sys.version.split()[0],
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
