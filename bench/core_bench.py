"""Micro-benchmark of the firmware core: core_step calls per second (prints one JSON object).

Runs a synthetic flight (boot, reference loaded, arm, hand-launch trigger, a long FLYING phase
with the PD loop, a stale tick now and then) and times only the core_step calls.
"""

from __future__ import annotations

import json
import random
import time

from firmware_emulator.core import CoreConfig, TickInputs, core_init, core_step, ref_view
from firmware_emulator.core.fixedpoint import f32_to_q
from protocols import b2r
from protocols.hil import TICK_US


def main() -> None:
    n_ref = 65_536
    table = b2r.from_columns(
        {
            "pitch": [0.35] * n_ref,
            "alt": [0.5] * n_ref,
            "tail": [0.1] * n_ref,
            "throttle": [1.0] * n_ref,
            "climb": [0.0] * n_ref,
            "pitch_rate": [0.0] * n_ref,
        },
        TICK_US,
    )
    ref = ref_view(table)
    cfg = CoreConfig()
    rng = random.Random(1)
    n_ticks = 60_000  # fewer than n_ref: FLYING all along
    inputs = []
    for k in range(n_ticks):
        acc = 30.0 if 50 <= k < 60 else rng.gauss(0.0, 0.5)
        inputs.append(
            TickInputs(
                k * TICK_US,
                k % 97 != 0,
                f32_to_q(0.3 + rng.gauss(0.0, 0.02), 16),
                f32_to_q(rng.gauss(0.0, 0.1), 16),
                f32_to_q(acc, 16),
                f32_to_q(1013.25 + rng.gauss(0.0, 0.02), 20),
                arm_request=k == 10,
            )
        )
    st = core_init(cfg)
    flying = 0
    t0 = time.perf_counter()
    for inp in inputs:
        st, out = core_step(cfg, st, inp, ref)
        flying += out.state == 4
    dt = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "bench": "core_step",
                "ticks": n_ticks,
                "flying_ticks": flying,
                "seconds": round(dt, 4),
                "calls_per_s": round(n_ticks / dt),
                "us_per_call": round(dt / n_ticks * 1e6, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
