"""The whole control tick: C ``b2_core_step`` on the emulated Cortex-M4 against the Python
``core_step``, state and outputs bit for bit, on the golden flights and on 100 000+ ticks of
seeded random flights; and ``ArmCore`` as a drop-in (same dataclasses in and out).

The Python side of a batch flight is run once per session and kept as one digest per tick
(of the outputs' ``repr``, the packed state and, every 97th tick, the state's ``repr``); each
toolchain's build is compared with it, and a difference is explained tick by tick."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import struct

import pytest

from firmware_emulator.arm.abi import (
    CORE_STATE,
    TICK_INPUTS,
    TICK_OUTPUTS,
    AbiRangeError,
    pack_cfg,
    pack_inputs,
    pack_state,
    unpack_outputs,
    unpack_state,
)
from firmware_emulator.arm.core import ArmCore, pack_ref_columns
from firmware_emulator.arm.elf import ElfImage
from firmware_emulator.arm.machine import ArmFaultError
from firmware_emulator.core import CoreConfig, Reason, TickInputs, core_init, core_step
from firmware_emulator.core.baro import BaroConfig
from tests.arm.flights import Flight, random_flight
from tests.arm.harness import CTX_BASE, IN_BASE, OUT_BASE, Batch
from tests.firmware_core.make_golden import (
    GOLDEN_DIR,
    V1_TICK_FIELDS,
    _config_from_dict,
    _ref_from_dict,
)

GOLDEN_FLIGHTS = (
    "core_nominal.json", "core_abort.json", "core_timeout.json", "core_turn.json",
    "core_roll_abort.json",
)  # fmt: skip
JOB, CFG, STATE, REFD = CTX_BASE, CTX_BASE + 64, CTX_BASE + 256, CTX_BASE + 1024
CHUNK = 2000


def _golden_flight(name: str) -> Flight:
    d = json.loads((GOLDEN_DIR / name).read_text())["inputs"]
    ticks = []
    for row in d["ticks"]:
        kw = dict(zip(d.get("tick_fields", V1_TICK_FIELDS), row, strict=True))
        for b in ("sensor_fresh", "arm_request", "disarm_request", "clear_request", "boot_done"):
            kw[b] = bool(kw[b])
        ticks.append(TickInputs(**kw))
    ref = _ref_from_dict(d["ref"])
    assert ref is not None
    return Flight(_config_from_dict(d["config"]), ref, tuple(ticks), (True,) * len(ticks))


def _digest(out: str, packed_state: bytes, state: str) -> bytes:
    return hashlib.blake2b(f"{out}\0{state}".encode() + packed_state, digest_size=16).digest()


PythonRun = tuple[list[bytes], set[tuple[int, int]], int]
_PYTHON_RUNS: dict[str, PythonRun] = {}


def _python_run(key: str, fl: Flight) -> PythonRun:
    """The Python core over the flight: a digest per tick, the (state, reason) pairs seen and
    the ticks the bank loop ran; computed once per ``key`` and shared by the toolchains'
    copies of a test."""
    if key not in _PYTHON_RUNS:
        st = core_init(fl.cfg)
        digests, seen, banked = [], set(), 0
        for k, (inp, p) in enumerate(zip(fl.ticks, fl.ref_present, strict=True)):
            st, out = core_step(fl.cfg, st, inp, fl.ref if p else None)
            digests.append(_digest(repr(out), pack_state(st), repr(st) if k % 97 == 0 else ""))
            seen.add((out.state, out.reason))
            banked += out.lateral_active
        _PYTHON_RUNS[key] = (digests, seen, banked)
    return _PYTHON_RUNS[key]


def _explain(fl: Flight, tick: int, c_out: str, c_state: str) -> str:
    """Where the C differs from the Python at ``tick``: the Python core rerun up to it."""
    st = core_init(fl.cfg)
    for inp, p in zip(fl.ticks[: tick + 1], fl.ref_present[: tick + 1], strict=True):
        st, out = core_step(fl.cfg, st, inp, fl.ref if p else None)
    where = f"tick {tick} ({fl.ticks[tick]}, ref={'yes' if fl.ref_present[tick] else 'None'})"
    return (
        f"{where}:\n outputs C {c_out}\n      Python {out!r}\n state C {c_state}\n    Python {st!r}"
    )


def _run_batch(batch: Batch, key: str, fl: Flight) -> tuple[set[tuple[int, int]], int]:
    """All ticks of a flight through b2_t_core_seq, compared tick by tick with core_step;
    returns the (state, reason) pairs seen and the ticks the bank loop ran."""
    expected, seen, banked = _python_run(key, fl)
    m = batch.m
    store = m.image.addr("b2_ref_store")
    size = m.image.addr("b2_ref_store_end") - store
    desc, blob = pack_ref_columns(fl.ref, store, size)
    batch.write(store, blob)
    batch.write(REFD, desc)
    batch.write(CFG, pack_cfg(fl.cfg))
    batch.write(STATE, pack_state(core_init(fl.cfg)))
    window = fl.cfg.baro.window
    for k0 in range(0, len(fl.ticks), CHUNK):
        part = fl.ticks[k0 : k0 + CHUNK]
        pres = fl.ref_present[k0 : k0 + CHUNK]
        recs = b"".join(
            pack_inputs(t) + struct.pack("<II", p, 0) for t, p in zip(part, pres, strict=True)
        )
        n = len(part)
        states_at = OUT_BASE + n * TICK_OUTPUTS.size
        batch.write(IN_BASE, recs)
        batch.write(JOB, struct.pack("<7I", CFG, STATE, REFD, n, IN_BASE, OUT_BASE, states_at))
        batch.call("b2_t_core_seq", JOB)
        outs = batch.read(OUT_BASE, n * TICK_OUTPUTS.size)
        states = batch.read(states_at, n * CORE_STATE.size)
        for k in range(n):
            tick = k0 + k
            c_out = repr(unpack_outputs(outs[k * TICK_OUTPUTS.size : (k + 1) * TICK_OUTPUTS.size]))
            c_raw = states[k * CORE_STATE.size : (k + 1) * CORE_STATE.size]
            c_state = repr(unpack_state(c_raw, window)) if tick % 97 == 0 else ""
            if _digest(c_out, c_raw, c_state) != expected[tick]:
                c_state = repr(unpack_state(c_raw, window))
                raise AssertionError(_explain(fl, tick, c_out, c_state))
    assert len(fl.ticks) > 0
    return seen, banked


@pytest.mark.parametrize("name", GOLDEN_FLIGHTS)
def test_golden_flights_batch(batch: Batch, name: str) -> None:
    seen, banked = _run_batch(batch, name, _golden_flight(name))
    assert {s for s, _ in seen} >= {2, 3, 4}
    assert (banked > 0) == (name in ("core_turn.json", "core_roll_abort.json"))


def test_100k_ticks_of_random_flights(batch: Batch) -> None:
    seen: set[tuple[int, int]] = set()
    total = banked = 0
    for seed in range(34):
        fl = random_flight(seed, 4000, turn=seed >= 26)  # the last 8: banked turns
        s, b = _run_batch(batch, f"random {seed}", fl)
        seen |= s
        banked += b
        total += len(fl.ticks)
    assert total >= 100_000
    # every transition's reason was taken at least once (the roll abort too), every state
    # reached, and the bank loop ran on thousands of those ticks
    assert {r for _, r in seen} == {int(r) for r in Reason}, sorted(seen)
    assert banked > 2000
    assert {s for s, _ in seen} >= set(range(1, 7))


@pytest.mark.parametrize("name", GOLDEN_FLIGHTS)
def test_arm_core_drop_in_on_golden_flights(arm_image: ElfImage, name: str) -> None:
    fl = _golden_flight(name)
    arm = ArmCore(image=arm_image, record=True)
    s_py = s_arm = core_init(fl.cfg)
    for inp in fl.ticks:
        s_py, o_py = core_step(fl.cfg, s_py, inp, fl.ref)
        s_arm, o_arm = arm.step(fl.cfg, s_arm, inp, fl.ref)
        assert repr(o_arm) == repr(o_py)
        assert repr(s_arm) == repr(s_py)
    assert len(arm.tick_instructions) == 200
    assert 0 < max(arm.tick_instructions) < 5_000  # far inside the 1.8 M-cycle tick budget


def test_arm_core_repacks_foreign_states_and_switches_refs(arm_image: ElfImage) -> None:
    """States not returned by the ArmCore itself (copies, reconfigured) are packed afresh, and
    the reference may come and go or change between ticks."""
    a, b = random_flight(101, 1500), random_flight(102, 1500)
    arm = ArmCore(image=arm_image, count_instructions=False)
    st_py = st_arm = core_init(a.cfg)
    for k, (inp, p) in enumerate(zip(a.ticks, a.ref_present, strict=True)):
        ref = (a.ref if k % 500 < 400 else b.ref) if p else None
        if k % 7 == 0:
            st_arm = dataclasses.replace(st_arm)  # an equal but foreign object
        st_py, o_py = core_step(a.cfg, st_py, inp, ref)
        st_arm, o_arm = arm.step(a.cfg, st_arm, inp, ref)
        assert repr(o_arm) == repr(o_py), k
        assert repr(st_arm) == repr(st_py), k


def test_arm_init_matches_core_init(arm_image: ElfImage) -> None:
    arm = ArmCore(image=arm_image)
    for w in (1, 8, 64):
        cfg = CoreConfig(baro=BaroConfig(window=w))
        assert repr(arm.init_state(w)) == repr(core_init(cfg))


def test_values_outside_the_c_types_are_refused(arm_image: ElfImage) -> None:
    arm = ArmCore(image=arm_image)
    cfg = CoreConfig()
    with pytest.raises(AbiRangeError, match="tick inputs"):
        arm.step(cfg, core_init(cfg), TickInputs(time_us=-1), None)
    with pytest.raises(AbiRangeError, match="core config"):
        arm.step(CoreConfig(tick_us=2**31), core_init(cfg), TickInputs(time_us=0), None)
    big = random_flight(1, 1).ref
    huge = dataclasses.replace(
        big, n_samples=20_000, pitch=(1,) * 20_000, alt=(1,) * 20_000, tail=(0,) * 20_000,
        throttle=(0,) * 20_000, pitch_rate=(0,) * 20_000, climb=(0,) * 20_000,
        tail_rot=(0,) * 20_000,
    )  # fmt: skip
    with pytest.raises(AbiRangeError, match="reference store holds 65536 B"):
        arm.step(cfg, core_init(cfg), TickInputs(time_us=0), huge)


def test_runaway_call_is_an_arm_fault(arm_image: ElfImage) -> None:
    arm = ArmCore(image=arm_image)
    with pytest.raises(ArmFaultError, match="instruction limit"):
        arm.machine.call("b2_abi_core_step", limit=20)


def test_abi_sizes_match_the_c_structs() -> None:
    assert (CORE_STATE.size, TICK_INPUTS.size, TICK_OUTPUTS.size) == (400, 48, 168)
