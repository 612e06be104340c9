"""Seeded random flights for the whole-core comparison: configs, references and tick inputs
that walk through every state (arm, refused arms, launch, abort, clear, reference loss, stale
bursts, sensor extremes)."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from firmware_emulator.core import CoreConfig, RefView, TickInputs, ref_view
from firmware_emulator.core.baro import BaroConfig
from firmware_emulator.core.fixedpoint import INT32_MAX, INT32_MIN, f32_to_q
from firmware_emulator.core.lateral import LateralConfig
from firmware_emulator.core.pd import PdConfig
from firmware_emulator.core.trigger import TriggerConfig
from protocols import b2r


@dataclass(frozen=True)
class Flight:
    cfg: CoreConfig
    ref: RefView
    ticks: tuple[TickInputs, ...]
    ref_present: tuple[bool, ...]


def _edge(rng: random.Random) -> int:
    return rng.choice([INT32_MIN, INT32_MIN + 1, -1, 0, 1, INT32_MAX - 1, INT32_MAX])


def random_lateral(rng: random.Random) -> LateralConfig:
    if rng.random() < 0.4:
        return LateralConfig(enable=rng.choice([1, 1, 0]))
    return LateralConfig(
        enable=rng.choice([1, 1, 0]),
        kp_roll=rng.choice([65536, 0, rng.randint(0, 1 << 20), _edge(rng)]),
        kd_roll=rng.choice([3277, 0, rng.randint(0, 1 << 18), _edge(rng)]),
        kp_yaw=rng.choice([32768, 0, rng.randint(0, 1 << 20), _edge(rng)]),
        bank_corr_max=rng.choice([22877, 0, 102944, INT32_MAX]),
        rot_gain=rng.choice([0, 65536, -65536, rng.randint(-(1 << 20), 1 << 20), _edge(rng)]),
        fold_gain=rng.choice([6554, 0, 65536, rng.randint(0, 1 << 16)]),
        fold_min=rng.choice([8651, 1, 14418, rng.randint(1, 14418)]),
    )


def random_config(rng: random.Random) -> CoreConfig:
    if rng.random() < 0.3:
        return CoreConfig()
    lo, hi = sorted(rng.choice([-34315, 34315, rng.randint(-200_000, 200_000)]) for _ in "ab")
    pd = PdConfig(
        kp_pitch=rng.choice([65536, rng.randint(0, 1 << 20), _edge(rng)]),
        kd_pitch=rng.choice([3277, rng.randint(-(1 << 18), 1 << 18), _edge(rng)]),
        kp_alt=rng.choice([13107, rng.randint(0, 1 << 20), _edge(rng)]),
        kd_alt=rng.choice([6554, rng.randint(0, 1 << 20), _edge(rng)]),
        tail_sign=rng.choice([1, -1]),
        tail_min=lo,
        tail_max=hi,
        tail_rot_max=rng.choice([17157, 0, rng.randint(0, 200_000)]),
        trim_left_us=rng.randint(-300, 300),
        trim_right_us=rng.randint(-300, 300),
        servo_dir_left=rng.choice([1, -1]),
        servo_dir_right=rng.choice([1, -1]),
        servo_min_us=rng.choice([1000, 900, 1200]),
        servo_max_us=rng.choice([2000, 2100, 1800]),
        rate_hz=rng.choice([100, 50, 1, 400]),
    )
    return CoreConfig(
        pd=pd,
        trigger=TriggerConfig(rng.choice([15 << 16, 5 << 16, 30 << 16]), rng.randint(1, 6)),
        baro=BaroConfig(rng.choice([1, 4, 8, 64, rng.randint(1, 64)]), rng.randint(1, 30)),
        pitch_abort_limit=rng.choice([68629, 20000, INT32_MAX]),
        sensor_timeout_ticks=rng.choice([10, 1, 3, 50]),
        prearm_pitch_window=rng.choice([0, 0, 10000, 1]),
        throttle_max_us=rng.choice([2000, 1500, 1000]),
        tick_us=rng.choice([10_000, 10_000, 3_333, 20_000, 1]),
        lateral=random_lateral(rng),
        roll_abort_limit=rng.choice([68629, 68629, 0, 20000, INT32_MAX]),
    )


def random_reference(rng: random.Random, *, lateral: bool = False) -> RefView:
    n = rng.choice([1, 2, 17, 120, rng.randint(1, 600)])
    period = rng.choice([10_000, 10_000, 5_000, 20_000, 7_777])
    cols: dict[str, list[float]] = {
        "pitch": [math.radians(20 - 10 * k / n) for k in range(n)],
        "alt": [0.5 * (1 - math.cos(math.pi * k / n)) for k in range(n)],
        "tail": [math.radians(15) * k / n for k in range(n)],
        "throttle": [rng.choice([1.0, 0.7, 1.5, -0.2]) for _ in range(n)],
    }
    if rng.random() < 0.6:
        cols["pitch_rate"] = [rng.uniform(-2, 2) for _ in range(n)]
        cols["climb"] = [rng.uniform(-3, 3) for _ in range(n)]
    if rng.random() < 0.5:
        cols["tail_rot"] = [rng.uniform(-0.5, 0.5) for _ in range(n)]
    if rng.random() < 0.3:
        cols["tail"] = [rng.choice([0.0, 30.0, -30.0, 1000.0]) for _ in range(n)]
    if lateral or rng.random() < 0.5:  # a banked turn: roll, yaw (past +-pi too), folds
        turn = rng.choice([math.pi / 2, -math.pi / 2, 4.0, -7.0])
        cols["roll"] = [math.radians(20 + 20 * k / n) * (1 if turn > 0 else -1) for k in range(n)]
        cols["yaw"] = [turn * k / n for k in range(n)]
        if rng.random() < 0.7:
            cols["fold_r"] = [rng.choice([0.22, 0.2, rng.uniform(0.1, 0.25)]) for _ in range(n)]
            cols["fold_l"] = [rng.choice([0.22, 0.21, rng.uniform(0.1, 0.25)]) for _ in range(n)]
    return ref_view(b2r.from_columns(cols, period))


def random_flight(seed: int, n_ticks: int, *, turn: bool = False) -> Flight:
    """``turn``: a banked turn's reference, flown with the bank loop on and a roll limit."""
    rng = random.Random(seed)
    cfg = random_config(rng)
    ref = random_reference(rng, lateral=turn)
    if turn:
        lat = cfg.lateral
        cfg = replace(cfg, lateral=replace(lat, enable=1), roll_abort_limit=68629,
                      pitch_abort_limit=INT32_MAX)  # fmt: skip
    t = rng.choice([0, 1_000_000, 2**40, 2**64 - 1 - n_ticks * (cfg.tick_us + 501)])
    ticks, present = [], []
    stale_left = spike_left = launch_left = 0
    lost_left = rng.choice([0, 0, rng.randint(1, 30)])  # some boots without a reference
    alt = 0.0
    yaw = rng.uniform(-math.pi, math.pi)
    for _ in range(n_ticks):
        t += cfg.tick_us + rng.choice([0, 0, 0, 1, -1, 500])
        if rng.random() < 0.01:
            stale_left = rng.choice([1, 5, cfg.sensor_timeout_ticks, 30])
        if rng.random() < 0.02:
            launch_left = rng.randint(1, 25)
        if rng.random() < 0.005:
            spike_left = rng.randint(1, 10)
        if rng.random() < 0.003:
            lost_left = rng.randint(1, 20)
        acc = rng.gauss(0, 1.0) + (25.0 if launch_left > 0 else 0.0)
        pitch = math.radians(20) + rng.gauss(0, 0.05) + (1.5 if spike_left > 0 else 0.0)
        alt = min(3.0, max(-3.0, alt + rng.gauss(0, 0.01)))
        p_hpa = 1001.3 * (1 - alt / 44330) ** (1 / 0.1903) + rng.gauss(0, 0.003)
        sample = [f32_to_q(pitch, 16), f32_to_q(rng.gauss(0, 0.5), 16), f32_to_q(acc, 16),
                  f32_to_q(p_hpa, 20)]  # fmt: skip
        if rng.random() < 0.01:
            sample[rng.randrange(4)] = _edge(rng)
        if rng.random() < 0.005:
            sample[3] = rng.choice([0, 250 << 20, 1300 << 20, 300 << 20, 1200 << 20])
        yaw = (yaw + rng.gauss(0.01, 0.05) + math.pi) % (2 * math.pi) - math.pi
        roll = math.radians(25) + rng.gauss(0, 0.1) + (1.4 if spike_left > 0 else 0.0)
        lat = [f32_to_q(roll, 16), f32_to_q(rng.gauss(0, 1.0), 16), f32_to_q(yaw, 16),
               f32_to_q(rng.gauss(0, 1.0), 16)]  # fmt: skip
        if rng.random() < 0.01:
            lat[rng.randrange(4)] = _edge(rng)
        ticks.append(
            TickInputs(
                time_us=t,
                sensor_fresh=stale_left == 0 and rng.random() < 0.97,
                pitch=sample[0],
                pitch_rate=sample[1],
                acc_x=sample[2],
                pressure=sample[3],
                arm_request=rng.random() < 0.04,
                disarm_request=rng.random() < 0.004,
                clear_request=rng.random() < 0.02,
                boot_done=rng.random() < 0.995,
                roll=lat[0],
                roll_rate=lat[1],
                yaw=lat[2],
                yaw_rate=lat[3],
            )
        )
        present.append(lost_left == 0)
        stale_left = max(0, stale_left - 1)
        launch_left = max(0, launch_left - 1)
        spike_left = max(0, spike_left - 1)
        lost_left = max(0, lost_left - 1)
    return Flight(cfg, ref, tuple(ticks), tuple(present))
