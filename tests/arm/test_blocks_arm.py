"""Each control block, C on the emulated Cortex-M4 against the Python block, bit for bit: the
golden vectors, then at least 100 000 random and edge cases per block (INT32 extremes,
saturation, sign changes, random configurations and restarts).

Where the cases are independent rows, they and the Python results are made once per session
(``functools.cache``) and compared with each toolchain's build."""

from __future__ import annotations

import functools
import json
import struct

import numpy as np

from firmware_emulator.arm.abi import BARO_STATE, TRIGGER_STATE, pd_cfg_words, unpack_baro
from firmware_emulator.core import fixedpoint as fp
from firmware_emulator.core.baro import (
    BaroConfig,
    altitude_from_pressure,
    baro_init,
    baro_start_zeroing,
    baro_step,
    pressure_in_range,
)
from firmware_emulator.core.pd import PdConfig, PdInputs, PdState, mix, pd_step
from firmware_emulator.core.prearm import prearm_checks
from firmware_emulator.core.servo import (
    angle_to_pulse_us,
    fold_to_pulse_us,
    pulse_to_ccr,
    throttle_to_pulse_us,
)
from firmware_emulator.core.state_machine import next_state_mask
from firmware_emulator.core.trigger import TriggerConfig, TriggerState, trigger_init, trigger_step
from tests.arm.harness import CTX_BASE, Batch, edge_ints
from tests.firmware_core.make_golden import GOLDEN_DIR, PD_FIELDS

Cases = tuple[np.ndarray, np.ndarray]  # (inputs, Python outputs), one row per case

N = 100_000
P_MIN, P_MAX = 300 << 20, 1200 << 20
KNOTS = [(300 + k) << 20 for k in range(0, 901, 50)]


def _golden(name: str) -> dict:
    return json.loads((GOLDEN_DIR / name).read_text())


def _same(what: str, cases: np.ndarray, got: np.ndarray, expected: np.ndarray) -> None:
    """Every row of the C results equals the Python row; else name the first that differs."""
    bad = np.flatnonzero((got.reshape(len(cases), -1) != expected.reshape(len(cases), -1)).any(1))
    assert bad.size == 0, (
        f"{what}: {bad.size} cases differ, first {bad[0]}: {cases[bad[0]].tolist()}: "
        f"C {got[bad[0]].tolist()}, Python {expected[bad[0]].tolist()}"
    )


# ------------------------------------------------------------------ baro


@functools.cache
def _baro_lookup_cases() -> Cases:
    rng = np.random.default_rng(1)
    sweep = _golden("baro.json")["inputs"]["sweep"]
    knots = [(300 + k) << 20 for k in range(901)]
    p = np.concatenate([
        np.array(sweep + knots, dtype=np.int64),
        np.array(knots, dtype=np.int64) + 1, np.array(knots, dtype=np.int64) - 1,
        rng.integers(P_MIN, P_MAX, N, endpoint=True),  # inside the table
        edge_ints(rng, N, extra=[P_MIN, P_MAX, 0]),  # anywhere, ends and beyond
    ])  # fmt: skip
    exp = [(altitude_from_pressure(x), int(pressure_in_range(x))) for x in p.tolist()]
    return p[:, None], np.array(exp, dtype=np.int64)


def test_baro_lookup_golden_and_200k_pressures(batch: Batch) -> None:
    cases, expected = _baro_lookup_cases()
    got = batch.run("b2_t_baro_lookup", cases, 2)
    _same("baro lookup", cases, got, expected)
    golden = _golden("baro.json")["outputs"]["sweep_alt"]
    assert got[: len(golden), 0].tolist() == golden


def _baro_run(batch: Batch, cfg: BaroConfig, pressures: list[int], actions: list[int]) -> None:
    """One sequence from baro_init: per-step outputs and the final state, C vs Python."""
    ctx = struct.pack("<2i", cfg.window, cfg.zero_samples)
    st_addr = CTX_BASE + 8
    batch.write(CTX_BASE, ctx)
    batch.call("b2_baro_init", st_addr)
    recs = np.array([pressures, actions], dtype=np.int64).T
    got = batch.run("b2_t_baro_seq", recs, 12, CTX_BASE, st_addr).tolist()
    st = baro_init(cfg)
    for k, (p, act) in enumerate(zip(pressures, actions, strict=True)):
        if act & 2:
            st = baro_init(cfg)
        if act & 1:
            st = baro_start_zeroing(cfg, st)
        st, alt = baro_step(cfg, st, p)
        flags = int(st.in_range) | int(st.zeroing) << 1 | int(st.zeroed) << 2
        exp = [
            alt,
            st.h_filt,
            st.h0,
            st.h_abs,
            st.head,
            st.count,
            st.zero_n,
            flags,
            fp.wrap32(st.total),
            st.total >> 32,
            fp.wrap32(st.zero_sum),
            st.zero_sum >> 32,
        ]
        assert got[k] == exp, f"window {cfg.window} step {k} (p={p}, action={act})"
    c_state = unpack_baro(BARO_STATE.unpack(batch.read(st_addr, BARO_STATE.size)), cfg.window)
    assert repr(c_state) == repr(st)


def test_baro_filter_golden(batch: Batch) -> None:
    f = _golden("baro.json")["inputs"]["filter"]
    acts = [1 if k == f["zero_at"] else 0 for k in range(len(f["pressures"]))]
    _baro_run(batch, BaroConfig(f["window"], f["zero_samples"]), f["pressures"], acts)


def test_baro_filter_100k_steps_random_windows_and_restarts(batch: Batch) -> None:
    rng = np.random.default_rng(2)
    total = 0
    windows = [1, 2, 7, 8, 63, 64, *rng.integers(1, 65, 6).tolist()]
    per = -(-N // len(windows))
    for w in windows:
        cfg = BaroConfig(window=int(w), zero_samples=int(rng.integers(1, 40)))
        walk = (1005.0 + np.cumsum(rng.normal(0, 0.05, per))) * 2**20
        p = np.where(rng.random(per) < 0.9, walk.astype(np.int64), edge_ints(rng, per,
                     extra=[P_MIN, P_MAX]))  # fmt: skip
        acts = (rng.random(per) < 0.02).astype(np.int64) | 2 * (rng.random(per) < 0.002)
        _baro_run(batch, cfg, p.tolist(), acts.tolist())
        total += per
    assert total >= N


# ------------------------------------------------------------------ trigger


def _trigger_run(
    batch: Batch, cfg: TriggerConfig, acc: list[int], resets: list[int], times: list[int]
) -> list[list[int]]:
    batch.write(CTX_BASE, struct.pack("<2i", cfg.threshold, cfg.count))
    st_addr = CTX_BASE + 8
    batch.call("b2_trigger_init", st_addr)
    t = np.array(times, dtype=np.uint64)
    recs = np.stack([np.array(acc), np.array(resets), (t & 0xFFFFFFFF).astype(np.int64),
                     (t >> np.uint64(32)).astype(np.int64)], 1)  # fmt: skip
    recs = np.where(recs > fp.INT32_MAX, recs - 2**32, recs)
    got = batch.run("b2_t_trigger_seq", recs, 6, CTX_BASE, st_addr).tolist()
    st = trigger_init(cfg)
    for k in range(len(acc)):
        if resets[k]:
            st = trigger_init(cfg)
        st, fired = trigger_step(cfg, st, acc[k], times[k])
        exp = [int(fired), st.above, int(st.fired), st.fire_time_us & 0xFFFFFFFF,
               st.fire_time_us >> 32, 0]  # fmt: skip
        assert [g & 0xFFFFFFFF if i in (3, 4) else g for i, g in enumerate(got[k])] == exp, k
    fire_us, above, fired = TRIGGER_STATE.unpack(batch.read(st_addr, TRIGGER_STATE.size))
    assert TriggerState(above, fired, fire_us) == st
    return got


def test_trigger_golden(batch: Batch) -> None:
    g = _golden("trigger.json")
    inp, out = g["inputs"], g["outputs"]
    n = len(inp["acc_x"])
    got = _trigger_run(batch, TriggerConfig(inp["threshold"], inp["count"]), inp["acc_x"],
                       [0] * n, [k * 10_000 for k in range(n)])  # fmt: skip
    assert [r[0] for r in got] == out["fired"]
    assert [r[1] for r in got] == out["above"]


def test_trigger_100k_samples_random_thresholds(batch: Batch) -> None:
    rng = np.random.default_rng(3)
    total = 0
    for thr, count in [(15 << 16, 3), (fp.INT32_MAX, 1), (fp.INT32_MIN, 1), (0, 1), (-1, 5),
                       (983040, 2), (1, 50)]:  # fmt: skip
        n = N // 7 + 1
        around = thr + rng.integers(-2, 3, n)
        acc = np.where(rng.random(n) < 0.5, np.clip(around, fp.INT32_MIN, fp.INT32_MAX),
                       edge_ints(rng, n, extra=[thr]))  # fmt: skip
        resets = (rng.random(n) < 0.03).astype(np.int64)
        times = rng.integers(0, 2**64 - 1, n, dtype=np.uint64, endpoint=True).tolist()
        _trigger_run(batch, TriggerConfig(thr, count), acc.tolist(), resets.tolist(), times)
        total += n
    assert total >= N


# ------------------------------------------------------------------ pd, mix, servo


def _random_pd_cfgs(rng: np.random.Generator, n: int) -> np.ndarray:
    gains = np.stack([edge_ints(rng, n, extra=[65536, 3277, 13107, 6554]) for _ in range(4)], 1)
    sign = rng.choice([1, -1], (n, 1))
    tl = edge_ints(rng, n, extra=[-34315, 34315])
    th = edge_ints(rng, n, extra=[-34315, 34315])
    lo, hi = np.minimum(tl, th), np.maximum(tl, th)
    rot = np.abs(edge_ints(rng, n, lo=-fp.INT32_MAX, extra=[17157]))
    trims = np.where(rng.random((n, 2)) < 0.7, rng.integers(-600, 601, (n, 2)),
                     np.stack([edge_ints(rng, n), edge_ints(rng, n)], 1))  # fmt: skip
    dirs = rng.choice([1, -1], (n, 2))
    s1 = np.where(rng.random(n) < 0.7, 1000, edge_ints(rng, n, extra=[1000, 2000]))
    s2 = np.where(rng.random(n) < 0.7, 2000, edge_ints(rng, n, extra=[1000, 2000]))
    smin, smax = np.minimum(s1, s2), np.maximum(s1, s2)
    rate = np.where(rng.random(n) < 0.7, 100, edge_ints(rng, n, lo=1))
    return np.concatenate([gains, sign, lo[:, None], hi[:, None], rot[:, None], trims, dirs,
                           smin[:, None], smax[:, None], rate[:, None]], 1)  # fmt: skip


def _pd_cfg(row: list[int]) -> PdConfig:
    return PdConfig(*row)


@functools.cache
def _pd_cases() -> Cases:
    rng = np.random.default_rng(4)
    g = _golden("pd.json")
    gcfg = np.array([pd_cfg_words(PdConfig(**g["inputs"]["config"]))] * 300, dtype=np.int64)
    grows = np.array(g["inputs"]["rows"], dtype=np.int64)
    gcases = np.concatenate([gcfg, grows[:, 9:10], np.ones((300, 1), np.int64), grows[:, :9]], 1)
    cfgs = _random_pd_cfgs(rng, N)
    sig = np.stack([edge_ints(rng, N, extra=[34315, -34315]) for _ in range(9)], 1)
    small = rng.integers(-(2**18), 2**18, (N, 9))
    sig = np.where(rng.random((N, 1)) < 0.4, small, sig)
    state = np.stack([edge_ints(rng, N), rng.integers(0, 2, N)], 1)
    cases = np.concatenate([gcases, np.concatenate([cfgs, state, sig], 1)])
    exp = []
    for row in cases.tolist():
        cfg = _pd_cfg(row[:15])
        st, o = pd_step(cfg, PdState(row[15], bool(row[16])), PdInputs(*row[17:26]))
        m = o.mix
        exp.append([st.alt_prev, int(st.primed), o.pitch_err, o.alt_err, o.climb, m.tail_cmd,
                    m.tail_rot_cmd, m.servo_left_us, m.servo_right_us, m.ccr_left, m.ccr_right,
                    int(m.saturated)])  # fmt: skip
    return cases, np.array(exp, dtype=np.int64)


def test_pd_golden_and_100k_random_cases(batch: Batch) -> None:
    cases, expected = _pd_cases()
    got_array = batch.run("b2_t_pd", cases, 12)
    _same("pd_step", cases, got_array, expected)
    got = got_array[:300].tolist()
    gout = _golden("pd.json")["outputs"]
    assert [r[2] for r in got] == gout["pitch_err"]
    assert [r[7] for r in got] == gout["left_us"]
    assert [r[11] for r in got] == gout["saturated"]
    assert len(PD_FIELDS) == 9


@functools.cache
def _mix_cases() -> Cases:
    rng = np.random.default_rng(5)
    cases = np.concatenate([_random_pd_cfgs(rng, N), edge_ints(rng, N, extra=[34315])[:, None],
                            edge_ints(rng, N, extra=[17157])[:, None]], 1)  # fmt: skip
    exp = []
    for row in cases.tolist():
        m = mix(_pd_cfg(row[:15]), row[15], row[16])
        exp.append([m.tail_cmd, m.tail_rot_cmd, m.servo_left_us, m.servo_right_us, m.ccr_left,
                    m.ccr_right, int(m.saturated)])  # fmt: skip
    return cases, np.array(exp, dtype=np.int64)


def test_mix_100k_random_cases(batch: Batch) -> None:
    cases, expected = _mix_cases()
    _same("mix", cases, batch.run("b2_t_mix", cases, 7), expected)


def test_servo_mapping_100k_cases_each(batch: Batch) -> None:
    rng = np.random.default_rng(6)
    a = edge_ints(rng, N, extra=[34315, 1 << 16, 65536 * 3])
    d = rng.choice([1, -1], N)
    trim = np.where(rng.random(N) < 0.5, rng.integers(-600, 601, N), edge_ints(rng, N))
    s1 = np.where(rng.random(N) < 0.6, 1000, edge_ints(rng, N, extra=[1000, 2000]))
    s2 = np.where(rng.random(N) < 0.6, 2000, edge_ints(rng, N, extra=[1000, 2000]))
    cases = np.stack([a, d, trim, np.minimum(s1, s2), np.maximum(s1, s2)], 1)
    got = batch.run("b2_t_servo", cases, 2, 0).tolist()
    exp = [list(map(int, angle_to_pulse_us(*r))) for r in cases.tolist()]
    assert got == exp
    tmax = rng.integers(1000, 2001, N)
    cases = np.stack([a, tmax, d, d, d], 1)
    got = batch.run("b2_t_servo", cases, 2, 1)[:, 0].tolist()
    assert got == [throttle_to_pulse_us(x, m) for x, m in zip(a.tolist(), tmax.tolist(),
                                                               strict=True)]  # fmt: skip
    got = batch.run("b2_t_servo", cases, 2, 2)[:, 0].tolist()
    assert got == [pulse_to_ccr(x) for x in a.tolist()]
    got = batch.run("b2_t_servo", cases, 2, 3)[:, 0].tolist()
    assert got == [fold_to_pulse_us(x) for x in a.tolist()]


# ------------------------------------------------------------------ state machine, prearm


@functools.cache
def _state_machine_cases() -> Cases:
    s, m = np.meshgrid(np.arange(7), np.arange(1 << 16), indexing="ij")
    cases = np.stack([s.ravel(), m.ravel()], 1)
    return cases, np.array([list(map(int, next_state_mask(a, b))) for a, b in cases.tolist()])


def test_state_machine_every_state_and_16_bit_mask(batch: Batch) -> None:
    """7 states x 65 536 masks (the 11 condition bits and 5 unused ones): 458 752 cases."""
    cases, expected = _state_machine_cases()
    got = batch.run("b2_t_next_state", cases, 2, chunk=1 << 16)
    _same("next_state", cases, got, expected)
    golden = _golden("state_machine.json")["outputs"]
    for state, name in enumerate(("BOOT", "IDLE", "REFERENCE_LOADED", "ARMED", "FLYING",
                                  "DONE", "ABORT")):  # fmt: skip
        assert got[state << 16 : (state << 16) + 1024].tolist() == golden[name]


@functools.cache
def _prearm_cases() -> Cases:
    rng = np.random.default_rng(7)
    flags = rng.integers(0, 64, N)  # incl. a lateral reference and the bank loop's enable
    vals = np.stack([edge_ints(rng, N, extra=[983040]) for _ in range(6)], 1)
    window = np.where(rng.random(N) < 0.3, 0, vals[:, 4])
    roll_limit = np.where(rng.random(N) < 0.3, 0, vals[:, 5])
    cases = np.concatenate([flags[:, None], vals[:, :4], window[:, None], roll_limit[:, None]], 1)
    exp = []
    for f, acc, thr, pitch, launch, win, roll_lim in cases.tolist():
        fails = prearm_checks(
            in_reference_loaded=bool(f & 1), reference_valid=bool(f & 2),
            sensors_ok=bool(f & 4), baro_in_range=bool(f & 8), acc_x=acc,
            trigger_threshold=thr, pitch=pitch, launch_pitch=launch, pitch_window=win,
            reference_lateral=bool(f & 16), lateral_enabled=bool(f & 32), roll_limit=roll_lim,
        )  # fmt: skip
        exp.append(sum(1 << (int(x) - 1) for x in fails))
    return cases, np.array(exp, dtype=np.int64)[:, None]


def test_prearm_100k_cases(batch: Batch) -> None:
    cases, expected = _prearm_cases()
    _same("prearm_checks", cases, batch.run("b2_t_prearm", cases, 1), expected)
