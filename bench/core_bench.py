"""Micro-benchmark of the firmware core: core_step calls per second (prints one JSON object).

Runs two synthetic flights (boot, reference loaded, arm, hand-launch trigger, a long FLYING
phase, a stale tick now and then) and times only the core_step calls: a launch (the PD loop
alone) and a banked turn (the PD loop and the bank loop on a lateral reference, folds and
heading). Each figure is the best of ``--repeat`` (3) passes; the machine is shared, so the
JSON carries the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import time

from firmware_emulator.core import CoreConfig, TickInputs, core_init, core_step, ref_view
from firmware_emulator.core.fixedpoint import f32_to_q
from protocols import b2r
from protocols.hil import TICK_US

N_REF = 65_536
N_TICKS = 60_000  # fewer than N_REF: FLYING all along


def _reference(turn: bool) -> b2r.ReferenceTable:
    cols = {
        "pitch": [0.35] * N_REF,
        "alt": [0.5] * N_REF,
        "tail": [0.1] * N_REF,
        "throttle": [1.0] * N_REF,
        "climb": [0.0] * N_REF,
        "pitch_rate": [0.0] * N_REF,
    }
    if turn:
        cols |= {"roll": [0.4] * N_REF, "yaw": [k * 1e-3 for k in range(N_REF)],
                 "fold_r": [0.21] * N_REF, "fold_l": [0.22] * N_REF,
                 "tail_rot": [0.01] * N_REF}  # fmt: skip
    return b2r.from_columns(cols, TICK_US)


def _inputs(turn: bool) -> list[TickInputs]:
    rng = random.Random(1)
    out = []
    for k in range(N_TICKS):
        acc = 30.0 if 50 <= k < 60 else rng.gauss(0.0, 0.5)
        lat = ()
        if turn:
            lat = (f32_to_q(0.4 + rng.gauss(0.0, 0.02), 16), f32_to_q(rng.gauss(0.0, 0.1), 16),
                   f32_to_q(((k * 1e-3 + 3.14159) % 6.28318) - 3.14159, 16),
                   f32_to_q(rng.gauss(0.0, 0.1), 16))  # fmt: skip
        out.append(
            TickInputs(
                k * TICK_US,
                k % 97 != 0,
                f32_to_q(0.3 + rng.gauss(0.0, 0.02), 16),
                f32_to_q(rng.gauss(0.0, 0.1), 16),
                f32_to_q(acc, 16),
                f32_to_q(1013.25 + rng.gauss(0.0, 0.02), 20),
                k == 10,
                False,
                False,
                True,
                *lat,
            )
        )
    return out


def _run(turn: bool, repeat: int) -> dict[str, object]:
    ref, cfg, inputs = ref_view(_reference(turn)), CoreConfig(), _inputs(turn)
    best = float("inf")
    flying = banked = 0
    for _ in range(repeat):
        st = core_init(cfg)
        flying = banked = 0
        t0 = time.perf_counter()
        for inp in inputs:
            st, out = core_step(cfg, st, inp, ref)
            flying += out.state == 4
            banked += out.lateral_active
        best = min(best, time.perf_counter() - t0)
    return {
        "ticks": N_TICKS,
        "flying_ticks": flying,
        "bank_loop_ticks": banked,
        "seconds": round(best, 4),
        "calls_per_s": round(N_TICKS / best),
        "us_per_call": round(best / N_TICKS * 1e6, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    launch = _run(False, args.repeat)
    turn = _run(True, args.repeat)
    print(json.dumps({"bench": "core_step", "launch": launch, "turn": turn,
                      "load_1min": [round(load0, 2), round(os.getloadavg()[0], 2)]}))  # fmt: skip


if __name__ == "__main__":
    main()
