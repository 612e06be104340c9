"""Launch trigger: K consecutive samples above threshold fire once; spikes do not."""

from __future__ import annotations

import random

import pytest

from firmware_emulator.core.fixedpoint import f32_to_q
from firmware_emulator.core.trigger import (
    TriggerConfig,
    TriggerState,
    trigger_init,
    trigger_reset,
    trigger_step,
)

CFG = TriggerConfig(threshold=15 << 16, count=3)


def run(cfg: TriggerConfig, trace: list[int]) -> tuple[list[int], TriggerState]:
    st = trigger_init(cfg)
    fired_at = []
    for k, a in enumerate(trace):
        st, fired = trigger_step(cfg, st, a, 1000 + k * 10_000)
        if fired:
            fired_at.append(k)
    return fired_at, st


def noisy_trace(seed: int, launch_at: int | None, spikes: tuple[int, ...] = ()) -> list[int]:
    """Held in hand (noise 1 m/s^2, sigma), single-sample knocks, then a 25 m/s^2 throw."""
    rng = random.Random(seed)
    out = []
    for k in range(400):
        a = rng.gauss(0.0, 1.0)
        if k in spikes:
            a = 40.0
        if launch_at is not None and launch_at <= k < launch_at + 25:
            a = 25.0 + rng.gauss(0.0, 3.0)
        out.append(f32_to_q(a, 16))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_noisy_hand_launch_fires_once_at_the_kth_sample(seed: int) -> None:
    trace = noisy_trace(seed, launch_at=200, spikes=(50, 51, 120, 300))
    fired_at, st = run(CFG, trace)
    # the launch samples are 25 +- 3 m/s^2 (> 15 with 8 sigma margin): fires at the third
    assert fired_at == [202]
    assert st.fired
    assert st.fire_time_us == 1000 + 202 * 10_000


def test_spikes_shorter_than_k_never_fire() -> None:
    trace = noisy_trace(11, launch_at=None, spikes=(30, 31, 100, 200, 201, 350))
    fired_at, st = run(CFG, trace)
    assert fired_at == []
    assert not st.fired
    assert st.fire_time_us == 0


def test_single_sample_spike_does_not_trigger_but_k_do() -> None:
    hi, lo = 16 << 16, 0
    assert run(CFG, [lo, hi, lo, hi, hi, lo, hi])[0] == []
    assert run(CFG, [lo, hi, hi, hi, hi])[0] == [3]
    assert run(TriggerConfig(threshold=15 << 16, count=1), [lo, hi, hi])[0] == [1]


def test_threshold_is_strict() -> None:
    at = 15 << 16
    assert run(CFG, [at] * 10)[0] == []
    assert run(CFG, [at + 1] * 10)[0] == [2]


def test_reset_rearms() -> None:
    _, st = run(CFG, [16 << 16] * 5)
    assert st.fired
    st2, fired = trigger_step(CFG, st, 16 << 16, 0)
    assert not fired and st2 is st
    assert trigger_reset(CFG) == TriggerState()
    with pytest.raises(ValueError, match="count"):
        trigger_init(TriggerConfig(count=0))
