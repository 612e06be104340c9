"""PD loop and servo mixing against a float implementation of the same law."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from firmware_emulator.core.pd import PdConfig, PdInputs, mix, pd_init, pd_reset, pd_step
from firmware_emulator.core.servo import (
    PWM_FRAME_HZ,
    SERVO_US_PER_RAD_Q16,
    TIMER_TICK_HZ,
    pulse_to_ccr,
    throttle_to_pulse_us,
)
from protocols import hil

Q = 65536.0
WIDE = PdConfig(tail_min=-(10 << 16), tail_max=10 << 16, tail_rot_max=10 << 16)


def float_pd(cfg: PdConfig, alt_prev: float, inp: PdInputs) -> tuple[float, float, float]:
    """The PD law in float64 on the same (integer) signals; returns (tail, left, right) us."""
    g = {k: getattr(cfg, k) / Q for k in ("kp_pitch", "kd_pitch", "kp_alt", "kd_alt")}
    e_p = (inp.pitch_ref - inp.pitch) / Q
    e_a = (inp.alt_ref - inp.alt) / Q
    climb = (inp.alt / Q - alt_prev) * cfg.rate_hz
    fb = (
        g["kp_pitch"] * e_p
        + g["kd_pitch"] * (inp.pitch_rate_ref - inp.pitch_rate) / Q
        + g["kp_alt"] * e_a
        + g["kd_alt"] * (inp.climb_ref / Q - climb)
    )
    tail = inp.tail_ff / Q + cfg.tail_sign * fb
    rot = inp.tail_rot_ref / Q
    left = 1500 + (tail + rot) * hil.SERVO_US_PER_RAD
    right = 1500 + (tail - rot) * hil.SERVO_US_PER_RAD
    return tail, left, right


def rand_inputs(rng: random.Random) -> PdInputs:
    def q(lo: float, hi: float) -> int:
        return round(rng.uniform(lo, hi) * Q)

    return PdInputs(
        pitch_ref=q(-0.6, 0.6),
        alt_ref=q(-2, 5),
        tail_ff=q(-0.3, 0.3),
        pitch=q(-0.6, 0.6),
        pitch_rate=q(-4, 4),
        alt=q(-2, 5),
        pitch_rate_ref=q(-2, 2),
        climb_ref=q(-2, 2),
        tail_rot_ref=q(-0.1, 0.1),
    )


@pytest.mark.parametrize("sign", [1, -1])
def test_pd_matches_float_law_within_lsbs(sign: int) -> None:
    rng = random.Random(5 + sign)
    cfg = replace(WIDE, tail_sign=sign, servo_min_us=0, servo_max_us=4000)
    for _ in range(3000):
        inp = rand_inputs(rng)
        alt_prev = inp.alt + round(rng.uniform(-0.02, 0.02) * Q)
        st = pd_reset(cfg, alt_prev)
        new, out = pd_step(cfg, st, inp)
        tail_f, left_f, right_f = float_pd(cfg, alt_prev / Q, inp)
        # four floor-rounded products: at most 4 LSB below the exact value
        assert abs(out.mix.tail_cmd - tail_f * Q) <= 4.0
        # pulses: SMMULR rounding (0.5 us) + 4 LSB of tail (4 * 477 / 65536 = 0.03 us)
        assert abs(out.mix.servo_left_us - left_f) <= 0.54
        assert abs(out.mix.servo_right_us - right_f) <= 0.54
        assert out.pitch_err == inp.pitch_ref - inp.pitch
        assert out.alt_err == inp.alt_ref - inp.alt
        assert out.climb == (inp.alt - alt_prev) * 100
        assert not out.mix.saturated
        assert new.alt_prev == inp.alt


def test_d_term_on_measurement_has_no_kick_at_reference_steps() -> None:
    cfg = PdConfig()
    base = PdInputs(pitch_ref=0, alt_ref=0, tail_ff=0, pitch=0, pitch_rate=0, alt=0)
    st = pd_reset(cfg, 0)
    st, o1 = pd_step(cfg, st, base)
    step = 6554  # 0.1 rad step of the pitch reference
    st, o2 = pd_step(cfg, st, replace(base, pitch_ref=step))
    # the tail moves by exactly Kp * step: the derivative of the error (0.1 rad in 10 ms,
    # 10 rad/s) does not reach the D term
    assert o2.mix.tail_cmd - o1.mix.tail_cmd == (cfg.kp_pitch * step) >> 16
    # the same for an altitude reference step
    st = pd_reset(cfg, 0)
    _, o3 = pd_step(cfg, st, replace(base, alt_ref=1 << 16))
    assert o3.mix.tail_cmd == cfg.kp_alt


def test_d_terms_without_reference_rates_are_minus_kd_measured() -> None:
    cfg = WIDE
    st = pd_reset(cfg, 0)
    inp = PdInputs(pitch_ref=0, alt_ref=0, tail_ff=0, pitch=0, pitch_rate=1 << 16, alt=0)
    _, out = pd_step(cfg, st, inp)
    assert out.mix.tail_cmd == -cfg.kd_pitch
    # climbing 1 cm per tick = 1 m/s: D on the measured climb
    st = pd_reset(cfg, 0)
    _, out = pd_step(cfg, st, replace(inp, pitch_rate=0, alt=655, alt_ref=655))
    assert out.climb == 65500
    assert out.mix.tail_cmd == (cfg.kd_alt * -65500) >> 16
    # not primed: the first climb is 0
    _, out = pd_step(cfg, pd_init(cfg), replace(inp, pitch_rate=0, alt=655, alt_ref=655))
    assert out.climb == 0


def test_signs_default_nose_up_demand_gives_positive_tail_and_pulses() -> None:
    cfg = PdConfig()
    inp = PdInputs(pitch_ref=6554, alt_ref=0, tail_ff=0, pitch=0, pitch_rate=0, alt=0)
    _, out = pd_step(cfg, pd_reset(cfg, 0), inp)
    assert out.mix.tail_cmd > 0
    assert out.mix.servo_left_us > 1500 and out.mix.servo_right_us > 1500
    _, out = pd_step(replace(cfg, tail_sign=-1), pd_reset(cfg, 0), inp)
    assert out.mix.tail_cmd < 0


def test_saturation_clamps_and_flags() -> None:
    cfg = PdConfig()
    inp = PdInputs(pitch_ref=3 << 16, alt_ref=0, tail_ff=0, pitch=0, pitch_rate=0, alt=0)
    _, out = pd_step(cfg, pd_reset(cfg, 0), inp)
    assert out.mix.tail_cmd == cfg.tail_max
    assert out.mix.saturated
    m = mix(cfg, 0, 1 << 16)
    assert m.tail_rot_cmd == cfg.tail_rot_max and m.saturated
    # a trim pushing a pulse past the servo limit clamps the pulse
    m = mix(replace(cfg, trim_left_us=400), cfg.tail_max, 0)
    assert m.servo_left_us == cfg.servo_max_us and m.saturated
    assert m.servo_right_us == 1500 + (cfg.tail_max * SERVO_US_PER_RAD_Q16 + 2**31 >> 32)
    assert not mix(cfg, 0, 0).saturated


def test_mix_round_trips_through_the_hil_contract() -> None:
    cfg = PdConfig()
    for tail, rot in [(6554, 0), (-13107, 3277), (20000, -10000)]:
        m = mix(cfg, tail, rot)
        q_dv, q_ro = hil.servo_angles(
            hil.servo_normalized(m.servo_left_us), hil.servo_normalized(m.servo_right_us)
        )
        assert abs(q_dv - tail / Q) <= 1.0 / hil.SERVO_US_PER_RAD
        assert abs(q_ro - rot / Q) <= 1.0 / hil.SERVO_US_PER_RAD
        assert (m.ccr_left, m.ccr_right) == (m.servo_left_us, m.servo_right_us)
    neutral = mix(replace(cfg, trim_left_us=-7, trim_right_us=12), 0, 0)
    assert (neutral.servo_left_us, neutral.servo_right_us) == (1493, 1512)
    flipped = mix(replace(cfg, servo_dir_right=-1), 6554, 0)
    assert flipped.servo_right_us - 1500 == -(flipped.servo_left_us - 1500)


def test_servo_and_timer_constants() -> None:
    assert round(hil.SERVO_US_PER_RAD * 65536) == SERVO_US_PER_RAD_Q16
    assert TIMER_TICK_HZ == 1_000_000
    assert PWM_FRAME_HZ == 50
    assert pulse_to_ccr(1500) == 1500
    assert pulse_to_ccr(30000) == 20000
    assert throttle_to_pulse_us(1 << 16, 2000) == 2000
    assert throttle_to_pulse_us(1 << 15, 2000) == 1500
    assert throttle_to_pulse_us(-5, 2000) == 1000
    assert throttle_to_pulse_us(2 << 16, 2000) == 2000
    assert throttle_to_pulse_us(1 << 16, 1800) == 1800


def test_config_validation() -> None:
    for bad, msg in [
        (PdConfig(tail_sign=0), "tail_sign"),
        (PdConfig(servo_dir_left=2), "servo directions"),
        (PdConfig(tail_min=1, tail_max=0), "tail_min"),
        (PdConfig(tail_rot_max=-1), "tail_rot_max"),
        (PdConfig(servo_min_us=2001), "servo_min_us"),
        (PdConfig(rate_hz=0), "rate_hz"),
    ]:
        with pytest.raises(ValueError, match=msg):
            pd_init(bad)
