"""The C control core on the emulated Cortex-M4: instructions (and a worst-case cycle bound)
per control tick against the 10 ms budget at 180 MHz, speed of the ARM core next to the
Python core, and a whole HIL flight's real-time factor with each (prints one JSON object).

Representative flights: the golden nominal flight (boot, reference, arm, launch, flight,
done) and a 27 s synthetic one: a 23 s reference with all 7 channels (about the most the
64 KB reference store holds) flown in FLYING with the D terms and the tail rotation, a stale
sample now and then. Every tick runs through ``ArmCore.step``.

``--toolchain gcc`` or ``--toolchain zig`` picks the compiler (default: GCC if installed,
else zig, as ``build()`` picks); the JSON names the one used. The figures differ between the
two (different code), the bit-identity does not.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

from firmware_emulator.arm.build import build
from firmware_emulator.arm.core import TICK_BUDGET_CYCLES, ArmCore
from firmware_emulator.arm.cycles import CycleModel
from firmware_emulator.arm.elf import read_elf
from firmware_emulator.arm.toolchain import NAMES, find_toolchain
from firmware_emulator.core import (
    CoreConfig,
    CoreState,
    RefView,
    TickInputs,
    TickOutputs,
    core_init,
    core_step,
    ref_view,
)
from firmware_emulator.core.fixedpoint import f32_to_q
from protocols import b2r
from protocols.hil import TICK_US

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
Flight = tuple[RefView, list[TickInputs]]
CoreStep = Callable[
    [CoreConfig, CoreState, TickInputs, RefView | None], tuple[CoreState, TickOutputs]
]


def synthetic_flight(n_ref: int = 2300, n_ticks: int = 2700) -> Flight:
    t = [k * TICK_US / 1e6 for k in range(n_ref)]
    table = b2r.from_columns(
        {
            "pitch": [0.35 - 0.1 * math.sin(x) for x in t],
            "alt": [0.5 * (1 - math.cos(x / 5)) for x in t],
            "tail": [0.1 + 0.05 * math.sin(2 * x) for x in t],
            "throttle": [1.0] * n_ref,
            "climb": [0.1 * math.sin(x / 5) for x in t],
            "pitch_rate": [-0.1 * math.cos(x) for x in t],
            "tail_rot": [0.05 * math.sin(3 * x) for x in t],
        },
        TICK_US,
    )
    rng = random.Random(1)
    ticks = []
    for k in range(n_ticks):
        acc = 30.0 if 50 <= k < 60 else rng.gauss(0.0, 0.5)
        ticks.append(
            TickInputs(
                1_000_000 + k * TICK_US, k % 97 != 0, f32_to_q(0.3 + rng.gauss(0.0, 0.02), 16),
                f32_to_q(rng.gauss(0.0, 0.1), 16), f32_to_q(acc, 16),
                f32_to_q(1013.25 + rng.gauss(0.0, 0.02), 20), arm_request=k == 10,
            )
        )  # fmt: skip
    return ref_view(table), ticks


def per_tick_counts(arm: ArmCore, flights: list[Flight]) -> dict[str, object]:
    by_state: dict[str, list[int]] = defaultdict(list)
    names = ["BOOT", "IDLE", "REFERENCE_LOADED", "ARMED", "FLYING", "DONE", "ABORT"]
    cfg = CoreConfig()
    for ref, ticks in flights:
        st = core_init(cfg)
        for inp in ticks:
            st, out = arm.step(cfg, st, inp, ref)
            by_state[names[out.state]].append(arm.last_instructions)
    ins, cyc = arm.tick_instructions, arm.tick_cycle_bounds
    return {
        "ticks": len(ins),
        "instructions_max": max(ins),
        "instructions_median": int(statistics.median(ins)),
        "instructions_p99": sorted(ins)[int(0.99 * len(ins))],
        "instructions_max_by_state": {k: max(v) for k, v in by_state.items()},
        "cycle_bound_max": max(cyc),
        "cycle_bound_median": int(statistics.median(cyc)),
        "cycles_per_instruction_bound": round(max(c / i for c, i in zip(cyc, ins, strict=True)), 2),
        "budget_cycles": TICK_BUDGET_CYCLES,
        "budget_fraction_instructions_max": max(ins) / TICK_BUDGET_CYCLES,
        "budget_fraction_cycle_bound_max": max(cyc) / TICK_BUDGET_CYCLES,
    }


def ticks_per_s(step: CoreStep, ref: RefView, ticks: list[TickInputs]) -> float:
    cfg = CoreConfig()
    st = core_init(cfg)
    t0 = time.perf_counter()
    for inp in ticks:
        st, _ = step(cfg, st, inp, ref)
    return len(ticks) / (time.perf_counter() - t0)


def hil_rtf() -> dict[str, float]:
    from groundstation.hil import reference, refsim  # noqa: PLC0415
    from groundstation.hil.flight import FlightConfig, fly, shared_plant  # noqa: PLC0415

    data = refsim.simulated_reference(shared_plant(), tail_rad=math.radians(5), duration_s=1.2)
    ref = reference.from_bytes(data, "simulated")
    b2fc = str(Path(sys.executable).with_name("b2fc"))
    out: dict[str, float] = {}
    for _ in range(3):  # best of 3, interleaved (the machine is shared)
        for core in ("python", "arm"):
            res = fly(ref, FlightConfig(seed=5, b2fc=(b2fc, "--core", core)))
            out[core] = max(out.get(core, 0.0), res.realtime_factor)
    return {"hil_realtime_factor_python": round(out["python"], 2),
            "hil_realtime_factor_arm": round(out["arm"], 2)}  # fmt: skip


def main() -> None:
    from tests.arm.test_core_arm import _golden_flight  # noqa: PLC0415 (needs REPO on the path)

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--toolchain", choices=NAMES, help="gcc or zig (default: as build())")
    args = parser.parse_args()
    tc = find_toolchain(args.toolchain)
    os.environ["B2_ARM_TOOLCHAIN"] = tc.name  # the HIL flights' b2fc builds with the same one
    b = build(toolchain=tc)
    image = read_elf(b.elf)
    model = CycleModel(b.disassembly.read_text())
    g = _golden_flight("core_nominal.json")
    ref, ticks = synthetic_flight()
    arm = ArmCore(image=image, record=True, cycle_model=model)
    flights: list[Flight] = [(g.ref, list(g.ticks)), (ref, ticks)]
    result: dict[str, object] = {"bench": "arm_core", "toolchain": b.toolchain}
    result["compiler"] = b.compiler
    result.update(per_tick_counts(arm, flights))
    result["core_ticks_per_s_python"] = round(ticks_per_s(core_step, ref, ticks))
    result["core_ticks_per_s_arm_counted"] = round(ticks_per_s(ArmCore(image=image).step, ref,
                                                               ticks))  # fmt: skip
    uncounted = ArmCore(image=image, count_instructions=False)
    result["core_ticks_per_s_arm_uncounted"] = round(ticks_per_s(uncounted.step, ref, ticks))
    result.update(hil_rtf())
    print(json.dumps(result))


if __name__ == "__main__":
    main()
