"""Record golden vectors of the firmware core: integer inputs and the exact integer outputs.

Run once: ``python -m tests.firmware_core.make_golden`` (from the repository root). Refuses to
overwrite an existing file unless ``--force`` is given; a behaviour change must be a
deliberate, reviewed re-recording. ``test_golden.py`` replays every file and compares exactly.

Each file holds ``inputs`` (and the configuration) next to ``outputs``; the ``replay_*``
functions below turn recorded inputs into outputs and are what the test calls.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_emulator.core import fixedpoint as fp
from firmware_emulator.core.baro import (
    BaroConfig,
    altitude_from_pressure,
    baro_init,
    baro_start_zeroing,
    baro_step,
)
from firmware_emulator.core.controller import core_init, core_step
from firmware_emulator.core.core_types import CoreConfig, TickInputs, TickOutputs
from firmware_emulator.core.lateral import LateralConfig, LateralInputs, lateral_step
from firmware_emulator.core.pd import PdConfig, PdInputs, pd_reset, pd_step
from firmware_emulator.core.reference import RefView
from firmware_emulator.core.state_machine import FcState, next_state_mask
from firmware_emulator.core.trigger import TriggerConfig, trigger_init, trigger_step
from tests.firmware_core.scenarios import Event, launch_table, sensor_ticks, turn_table, turn_ticks

GOLDEN_DIR = Path(__file__).with_name("golden")
I32 = (fp.INT32_MIN, fp.INT32_MAX)
EDGES = [fp.INT32_MIN, fp.INT32_MIN + 1, -65537, -65536, -1, 0, 1, 65535, 65536, fp.INT32_MAX]

# ---------------------------------------------------------------- fixedpoint

BINARY_OPS: dict[str, Callable[[int, int], int]] = {
    "add32": fp.add32,
    "sub32": fp.sub32,
    "mul32": fp.mul32,
    "qadd": fp.qadd,
    "qsub": fp.qsub,
    "smull": fp.smull,
    "smmul": fp.smmul,
    "smmulr": fp.smmulr,
    "mul_q16": fp.mul_q16,
    "mul_q16_sat": fp.mul_q16_sat,
    "mul_q16_round_sat": fp.mul_q16_round_sat,
    "div_trunc": fp.div_trunc,
    "mod_trunc": fp.mod_trunc,
}


def _fixedpoint_inputs() -> list[list[int]]:
    rng = random.Random(20240501)
    pairs = [[a, b] for a in EDGES for b in EDGES]
    pairs += [[rng.randint(*I32), rng.randint(*I32)] for _ in range(200)]
    pairs += [[rng.randint(-(2**20), 2**20), rng.randint(-(2**20), 2**20)] for _ in range(100)]
    return pairs


def replay_fixedpoint(data: dict[str, Any]) -> dict[str, list[int | None]]:
    out: dict[str, list[int | None]] = {}
    for name, op in BINARY_OPS.items():
        col: list[int | None] = []
        for a, b in data["inputs"]:
            col.append(None if b == 0 and name.startswith(("div", "mod")) else op(a, b))
        out[name] = col
    for n in (1, 8, 16, 31):
        out[f"asr_{n}"] = [fp.asr(a, n) for a, _ in data["inputs"]]
        out[f"ssat_{n}"] = [fp.ssat(a, n) for a, _ in data["inputs"]]
    return out


# ---------------------------------------------------------------- baro


def _baro_inputs() -> dict[str, Any]:
    rng = random.Random(7)
    sweep = [rng.randint(250 << 20, 1250 << 20) for _ in range(300)]
    sweep += [900 << 20, 1013 << 20, (1013 << 20) + (1 << 18), 1100 << 20, 300 << 20, 1200 << 20]
    p, seq = 1005.0, []
    for _ in range(300):
        p += rng.gauss(0.0, 0.01)
        seq.append(fp.f32_to_q(p, 20))
    return {
        "sweep": sweep,
        "filter": {"window": 10, "zero_samples": 7, "zero_at": 100, "pressures": seq},
    }


def replay_baro(data: dict[str, Any]) -> dict[str, Any]:
    inp = data["inputs"]
    f = inp["filter"]
    cfg = BaroConfig(window=f["window"], zero_samples=f["zero_samples"])
    st = baro_init(cfg)
    alts, h0s = [], []
    for k, p in enumerate(f["pressures"]):
        if k == f["zero_at"]:
            st = baro_start_zeroing(cfg, st)
        st, alt = baro_step(cfg, st, p)
        alts.append(alt)
        h0s.append(st.h0)
    return {
        "sweep_alt": [altitude_from_pressure(p) for p in inp["sweep"]],
        "filter_alt": alts,
        "filter_h0": h0s,
    }


# ---------------------------------------------------------------- trigger


def _trigger_inputs() -> dict[str, Any]:
    rng = random.Random(3)
    acc = []
    for k in range(300):
        a = rng.gauss(0.0, 1.5)
        if k in (40, 90, 91):
            a = 35.0
        if 200 <= k < 220:
            a = 22.0 + rng.gauss(0.0, 4.0)
        acc.append(fp.f32_to_q(a, 16))
    return {"threshold": 15 << 16, "count": 3, "acc_x": acc}


def replay_trigger(data: dict[str, Any]) -> dict[str, Any]:
    inp = data["inputs"]
    cfg = TriggerConfig(inp["threshold"], inp["count"])
    st = trigger_init(cfg)
    fired, above = [], []
    for k, a in enumerate(inp["acc_x"]):
        st, f = trigger_step(cfg, st, a, k * 10_000)
        fired.append(int(f))
        above.append(st.above)
    return {"fired": fired, "above": above, "fire_time_us": st.fire_time_us}


# ---------------------------------------------------------------- pd


def _pd_inputs() -> dict[str, Any]:
    rng = random.Random(11)
    rows = []
    for _ in range(300):

        def q(lo: float, hi: float) -> int:
            return fp.f32_to_q(rng.uniform(lo, hi), 16)

        rows.append(
            [q(-0.7, 0.7), q(-3, 6), q(-0.3, 0.3), q(-0.7, 0.7), q(-5, 5), q(-3, 6),
             q(-2, 2), q(-2, 2), q(-0.3, 0.3), q(-3, 6)]
        )  # fmt: skip
    return {"config": dataclasses.asdict(PdConfig(trim_left_us=-12, trim_right_us=9)), "rows": rows}


PD_FIELDS = ("pitch_ref", "alt_ref", "tail_ff", "pitch", "pitch_rate", "alt",
             "pitch_rate_ref", "climb_ref", "tail_rot_ref")  # fmt: skip


def replay_pd(data: dict[str, Any]) -> dict[str, Any]:
    cfg = PdConfig(**data["inputs"]["config"])
    out: dict[str, list[int]] = {k: [] for k in ("pitch_err", "alt_err", "climb", "tail_cmd",
                                                  "tail_rot_cmd", "left_us", "right_us",
                                                  "saturated")}  # fmt: skip
    for row in data["inputs"]["rows"]:
        inp = PdInputs(**dict(zip(PD_FIELDS, row[:9], strict=True)))
        _, o = pd_step(cfg, pd_reset(cfg, row[9]), inp)
        for k, v in (("pitch_err", o.pitch_err), ("alt_err", o.alt_err), ("climb", o.climb),
                     ("tail_cmd", o.mix.tail_cmd), ("tail_rot_cmd", o.mix.tail_rot_cmd),
                     ("left_us", o.mix.servo_left_us), ("right_us", o.mix.servo_right_us),
                     ("saturated", int(o.mix.saturated))):  # fmt: skip
            out[k].append(v)
    return out


# ---------------------------------------------------------------- state machine


def replay_state_machine(data: dict[str, Any]) -> dict[str, Any]:
    """[dst, reason] for every state and every condition mask (7 x 1024)."""
    n = data["inputs"]["n_conditions"]
    return {
        FcState(s).name: [list(map(int, next_state_mask(s, m))) for m in range(1 << n)]
        for s in data["inputs"]["states"]
    }


# ---------------------------------------------------------------- whole core

TICK_FIELDS = [f.name for f in dataclasses.fields(TickInputs)]
OUTPUT_FIELDS = [f.name for f in dataclasses.fields(TickOutputs)]
#: The whole-core flights recorded before the bank loop (core_nominal/abort/timeout.json):
#: their tick rows hold the first ten TickInputs fields and their outputs the first 27
#: TickOutputs fields. Replayed with the lateral inputs at 0 (what a launch has) those outputs
#: are unchanged; files recorded since name their fields ("tick_fields", "output_fields").
V1_TICK_FIELDS = TICK_FIELDS[:10]
V1_OUTPUT_FIELDS = OUTPUT_FIELDS[:27]


def _config_from_dict(d: dict[str, Any]) -> CoreConfig:
    nested = ("pd", "trigger", "baro", "lateral")
    return CoreConfig(
        pd=PdConfig(**d["pd"]),
        trigger=TriggerConfig(**d["trigger"]),
        baro=BaroConfig(**d["baro"]),
        lateral=LateralConfig(**d.get("lateral", {})),
        **{k: v for k, v in d.items() if k not in nested},
    )


def _ref_from_dict(d: dict[str, Any] | None) -> RefView | None:
    if d is None:
        return None
    fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return RefView(**fields)


def _core_inputs(kind: str) -> dict[str, Any]:
    events = {
        "nominal": Event(arm_at=5, launch_at=40),
        "abort": Event(arm_at=5, launch_at=40, pitch_spike_at=70, clear_at=110),
        "timeout": Event(arm_at=5, launch_at=40, stale_from=60, stale_ticks=12, clear_at=90),
    }
    ticks = sensor_ticks(200, events[kind], seed=42)
    ref = launch_table()
    return {
        "config": dataclasses.asdict(CoreConfig()),
        "ref": dataclasses.asdict(ref),
        "ticks": [[int(getattr(t, f)) for f in TICK_FIELDS] for t in ticks],
    }


def replay_core(data: dict[str, Any]) -> dict[str, Any]:
    inp = data["inputs"]
    cfg = _config_from_dict(inp["config"])
    ref = _ref_from_dict(inp["ref"])
    st = core_init(cfg)
    names = inp.get("tick_fields", V1_TICK_FIELDS)
    keep = inp.get("output_fields", V1_OUTPUT_FIELDS)
    cols: dict[str, list[Any]] = {k: [] for k in keep}
    for row in inp["ticks"]:
        kwargs = dict(zip(names, row, strict=True))
        for b in ("sensor_fresh", "arm_request", "disarm_request", "clear_request", "boot_done"):
            kwargs[b] = bool(kwargs[b])
        st, out = core_step(cfg, st, TickInputs(**kwargs), ref)
        for k in keep:
            v = getattr(out, k)
            cols[k].append(list(v) if isinstance(v, tuple) else int(v))
    return cols


def _turn_inputs(kind: str) -> dict[str, Any]:
    """A lateral flight (the bank loop runs), recorded with its field names."""
    ev = Event(arm_at=5, launch_at=40, clear_at=110 if kind == "roll_abort" else None)
    ticks = turn_ticks(200, ev, seed=43, roll_spike_at=80 if kind == "roll_abort" else None)
    return {
        "config": dataclasses.asdict(CoreConfig()),
        "ref": dataclasses.asdict(turn_table()),
        "tick_fields": TICK_FIELDS,
        "output_fields": OUTPUT_FIELDS,
        "ticks": [[int(getattr(t, f)) for f in TICK_FIELDS] for t in ticks],
    }


# ---------------------------------------------------------------- lateral block

LATERAL_IN = [f.name for f in dataclasses.fields(LateralInputs)]


def _lateral_inputs() -> dict[str, Any]:
    rng = random.Random(17)
    pi = fp.PI_Q16
    rows = []
    for _ in range(300):
        rows.append(
            [rng.randint(-pi // 2, pi // 2), rng.randint(-3 * pi, 3 * pi),
             rng.randint(-20000, 20000), rng.randint(-1000, 7000), rng.randint(-1000, 7000),
             rng.randint(-pi // 2, pi // 2), rng.randint(-300000, 300000), rng.randint(-pi, pi),
             rng.randint(-pi, pi)]
        )  # fmt: skip
    rows += [[fp.INT32_MAX] * 9, [fp.INT32_MIN] * 9, [pi, -pi, 0, 0, 0, -pi, 0, pi, -pi]]
    cfg = LateralConfig(rot_gain=-(1 << 15), kp_roll=3 << 16, kd_roll=1 << 14)
    return {"config": dataclasses.asdict(cfg), "rows": rows}


def replay_lateral(data: dict[str, Any]) -> dict[str, Any]:
    cfg = LateralConfig(**data["inputs"]["config"])
    names = ("yaw_rel", "roll_err", "yaw_err", "bank", "tail_rot", "retract_r", "retract_l")
    out: dict[str, list[int]] = {k: [] for k in names}
    for row in data["inputs"]["rows"]:
        o = lateral_step(cfg, LateralInputs(**dict(zip(LATERAL_IN, row, strict=True))))
        for k in names:
            out[k].append(getattr(o, k))
    return out


# ---------------------------------------------------------------- files

GOLDEN: dict[str, tuple[Callable[[], Any], Callable[[dict[str, Any]], Any]]] = {
    "fixedpoint.json": (_fixedpoint_inputs, replay_fixedpoint),
    "baro.json": (_baro_inputs, replay_baro),
    "trigger.json": (_trigger_inputs, replay_trigger),
    "pd.json": (_pd_inputs, replay_pd),
    "state_machine.json": (
        lambda: {"states": [int(s) for s in FcState], "n_conditions": 10},
        replay_state_machine,
    ),
    "core_nominal.json": (lambda: _core_inputs("nominal"), replay_core),
    "core_abort.json": (lambda: _core_inputs("abort"), replay_core),
    "core_timeout.json": (lambda: _core_inputs("timeout"), replay_core),
    "lateral.json": (_lateral_inputs, replay_lateral),
    "core_turn.json": (lambda: _turn_inputs("nominal"), replay_core),
    "core_roll_abort.json": (lambda: _turn_inputs("roll_abort"), replay_core),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="overwrite existing golden files")
    ap.add_argument("names", nargs="*", help=f"files to write (default all: {sorted(GOLDEN)})")
    args = ap.parse_args(argv)
    names = args.names or sorted(GOLDEN)
    GOLDEN_DIR.mkdir(exist_ok=True)
    refused = []
    for name in names:
        path = GOLDEN_DIR / name
        if path.exists() and not args.force:
            refused.append(name)
            continue
        make_inputs, replay = GOLDEN[name]
        data: dict[str, Any] = {"inputs": make_inputs()}
        data["outputs"] = replay(data)
        path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
        print(f"wrote {path}")
    if refused:
        print(f"refusing to overwrite {refused} (use --force)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
