"""Launch trigger: body x-acceleration above a threshold for K consecutive samples.

The paper triggers the controller and the time-parameterized reference "by sensing the spike
in x-acceleration via the IMU" at the hand launch. One sample above the threshold (a knock,
a noise spike) must not fire, so the trigger counts consecutive fresh samples strictly above
``threshold`` and fires when the count reaches ``count``. It fires once: ``fired`` latches
until :func:`trigger_reset`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class TriggerConfig:
    #: Q16.16 m/s^2 (specific force along body x, FRD). Default 15 m/s^2 (about 1.5 g).
    threshold: int = 15 << 16
    #: consecutive samples above ``threshold`` needed (>= 1). Default 3 (30 ms at 100 Hz).
    count: int = 3


@dataclass(frozen=True, slots=True)
class TriggerState:
    above: int = 0  # consecutive samples above the threshold so far
    fired: bool = False  # latched once fired
    fire_time_us: int = 0  # board time of the sample that fired (0 before)


def trigger_init(cfg: TriggerConfig) -> TriggerState:
    if cfg.count < 1:
        raise ValueError(f"trigger count must be >= 1, got {cfg.count}")
    return TriggerState()


def trigger_reset(cfg: TriggerConfig) -> TriggerState:
    return trigger_init(cfg)


_IDLE = TriggerState()


def trigger_step(
    cfg: TriggerConfig, st: TriggerState, acc_x: int, time_us: int
) -> tuple[TriggerState, bool]:
    """Feed one fresh sample; returns (new state, fired on this sample)."""
    if st.fired:
        return st, False
    if acc_x > cfg.threshold:
        n = st.above + 1
        if n >= cfg.count:
            return TriggerState(n, True, time_us), True
        return TriggerState(n, False, 0), False
    return (_IDLE if st.above else st), False
