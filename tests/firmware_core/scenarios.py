"""Deterministic sensor scenarios for the core tests and the golden vectors (seeded RNG)."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from firmware_emulator.core import RefView, TickInputs, convert_sensors, ref_view
from protocols import b2r
from protocols.hil import TICK_US

N_REF = 120  # 1.2 s reference


def launch_table(n: int = N_REF, *, period_us: int = TICK_US, with_rates: bool = True) -> RefView:
    """A launch-like reference: pitch 20 deg easing to 10, climb to 1 m, tail ramps up."""
    dt = period_us / 1e6
    t = [k * dt for k in range(n)]
    T = n * dt
    cols: dict[str, list[float]] = {
        "time": t,
        "pitch": [math.radians(20 - 10 * (tk / T)) for tk in t],
        "alt": [1.0 * (1 - math.cos(math.pi * tk / T)) / 2 for tk in t],
        "tail": [math.radians(15) * tk / T for tk in t],
        "throttle": [1.0] * n,
    }
    if with_rates:
        cols["pitch_rate"] = [math.radians(-10) / T] * n
        cols["climb"] = [math.pi / (2 * T) * math.sin(math.pi * tk / T) for tk in t]
        cols["tail_rot"] = [0.05 * math.sin(2 * math.pi * tk / T) for tk in t]
    return ref_view(b2r.from_columns(cols, period_us))


@dataclass(frozen=True)
class Event:
    arm_at: int | None = 5
    launch_at: int = 40
    pitch_spike_at: int | None = None  # pitch jumps to 80 deg from here
    disarm_at: int | None = None
    stale_from: int | None = None
    stale_ticks: int = 0
    clear_at: int | None = None


def sensor_ticks(n_ticks: int, ev: Event, seed: int = 1) -> list[TickInputs]:
    """Hand held, arm, throw (25 m/s^2 for 0.2 s), then a noisy climb of about 1 m."""
    rng = random.Random(seed)
    out = []
    alt = 0.0
    for k in range(n_ticks):
        flying = k >= ev.launch_at
        acc = rng.gauss(0, 0.8) + (25.0 if ev.launch_at <= k < ev.launch_at + 20 else 0.0)
        pitch = math.radians(20) + rng.gauss(0, 0.01)
        if ev.pitch_spike_at is not None and k >= ev.pitch_spike_at:
            pitch = math.radians(80)
        if flying:
            alt = min(1.0, alt + 0.01)
        p_hpa = 1001.3 * (1 - alt / 44330) ** (1 / 0.1903) + rng.gauss(0, 0.003)
        s = convert_sensors(pitch, rng.gauss(0, 0.05), acc, p_hpa)
        fresh = s.fresh and not (
            ev.stale_from is not None and ev.stale_from <= k < ev.stale_from + ev.stale_ticks
        )
        out.append(
            TickInputs(
                time_us=1_000_000 + k * TICK_US,
                sensor_fresh=fresh,
                pitch=s.pitch,
                pitch_rate=s.pitch_rate,
                acc_x=s.acc_x,
                pressure=s.pressure,
                arm_request=k == ev.arm_at,
                disarm_request=k == ev.disarm_at,
                clear_request=k == ev.clear_at,
            )
        )
    return out


def turn_table(n: int = N_REF, *, period_us: int = TICK_US) -> RefView:
    """A turn-like lateral reference: the launch table's channels plus a bank from 20 to
    35 deg, yaw 0 to 90 deg, the right wing folding in by up to 2 cm, a little tail rotation."""
    dt = period_us / 1e6
    T = n * dt
    t = [k * dt for k in range(n)]
    base = launch_table(n, period_us=period_us)
    cols: dict[str, list[float]] = {
        "time": t,
        "pitch": [v / 65536 for v in base.pitch],
        "alt": [v / 65536 for v in base.alt],
        "tail": [v / 65536 for v in base.tail],
        "throttle": [1.0] * n,
        "roll": [math.radians(20 + 15 * tk / T) for tk in t],
        "yaw": [math.radians(90) * (tk / T) ** 2 for tk in t],
        "fold_r": [0.22 - 0.02 * math.sin(math.pi * tk / T) for tk in t],
        "fold_l": [0.22] * n,
        "tail_rot": [0.02 * math.sin(2 * math.pi * tk / T) for tk in t],
    }
    return ref_view(b2r.from_columns(cols, period_us))


def turn_ticks(n_ticks: int, ev: Event, seed: int = 1, *, roll_spike_at: int | None = None
               ) -> list[TickInputs]:  # fmt: skip
    """:func:`sensor_ticks` with a banked turn's roll and yaw (heading 170 deg at the launch,
    so it wraps through +-180), gyro noise, and a roll of 80 deg from ``roll_spike_at``."""
    rng = random.Random(seed + 1000)
    out = []
    for k, tick in enumerate(sensor_ticks(n_ticks, ev, seed)):
        flying = k >= ev.launch_at
        roll = math.radians(20 + (15 * (k - ev.launch_at) / N_REF if flying else 0))
        roll += rng.gauss(0, 0.02)
        if roll_spike_at is not None and k >= roll_spike_at:
            roll = math.radians(80)
        heading = math.radians(170 + (90 * ((k - ev.launch_at) / N_REF) ** 2 if flying else 0))
        yaw = (heading + rng.gauss(0, 0.01) + math.pi) % (2 * math.pi) - math.pi
        s = convert_sensors(0.0, 0.0, 0.0, 1000.0, roll, rng.gauss(0, 0.1), yaw,
                            rng.gauss(0, 0.1))  # fmt: skip
        out.append(
            replace(tick, roll=s.roll, roll_rate=s.roll_rate, yaw=s.yaw, yaw_rate=s.yaw_rate)
        )
    return out
