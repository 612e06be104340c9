"""Time from the unsigned HIL link never moves the signing timestamp further than the HIL time
it plausibly covers (issue 14, item 5): a pair jumping more than 1 s ahead is refused and
counted, in lockstep and in real time, and the first pair's clock origin is not elapsed time."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from firmware_emulator.board.clock import MAX_HIL_STEP_US, HilTimebase
from tests.firmware.inproc import MAV, Bench

KEY = bytes(range(100, 132))
TS0 = 300_000_000_000  # signing timestamp at setup, 10 us units
HUGE = 1 << 62  # what the attacker stamped


def _actuator_times(bench: Bench) -> list[int]:
    return [m.time_usec for m in bench.hil_seen if m.get_type() == "HIL_ACTUATOR_CONTROLS"]


def _sign(bench: Bench, ts: int) -> None:
    s = bench.ground.signing
    s.secret_key, s.timestamp, s.link_id, s.sign_outgoing = KEY, ts, 0, True


def _stored_timestamp(path: Path) -> int:
    ts: int = struct.unpack_from("<Q", (path / "signing.bin").read_bytes(), 32)[0]
    return ts


def test_timebase_refuses_a_pair_more_than_the_bound_ahead() -> None:
    tb = HilTimebase()
    assert tb.admit(10**15, 0)  # the first pair: anything (the plant's clock origin)
    assert tb.on_pair(10**15, 100) == 10**15
    assert [tb.elapsed_us(t) for t in (50, 100, 10**9, 10**15, 10**15 + 7)] == [
        50,
        100,
        100,
        100,
        107,
    ]
    t = 10**15 + MAX_HIL_STEP_US + 500
    assert not tb.admit(t + 1, 10**15 + 500) and tb.refused == 1  # 1 s + the 500 us waited
    assert tb.admit(t, 10**15 + 500)
    assert tb.admit(5, 10**15 + 600)  # back in time: a new run of the plant, admitted
    assert tb.on_pair(5, 10**15 + 600) == 10**15 + 600 and tb.rebases == 1
    assert tb.elapsed_us(10**15 + 600) == 700  # only the first pair's jump is left out


def test_a_pair_jumping_ahead_is_refused_counted_and_unanswered_in_lockstep(
    tmp_path: Path,
) -> None:
    bench = Bench(tmp_path, lockstep=True)
    for _ in range(5):
        bench.pair()
        bench.step(0)
    now = bench.fw.clock.now_us
    good = bench.t_hil
    bench.pair(good + HUGE)
    bench.step(0)
    assert bench.fw.timebase.refused == 1 and bench.fw.clock.now_us < now + 2_000
    assert _actuator_times(bench)[-1] == good  # no tick, no answer for the refused pair
    bench.pair(good + 1_000_000)  # 1 s ahead: a plausible pair, answered
    bench.step(0)
    assert _actuator_times(bench)[-1] == good + 1_000_000
    bench.run(0)
    assert "HIL pair refused (1 so far)" in bench.texts()


def test_hil_time_cannot_drive_the_signing_timestamp_in_lockstep(tmp_path: Path) -> None:
    """The issue's attack: with signing on, one pair stamped 2^62 us (the first one, or one
    after others) drove the signing timestamp to 2^48-1, saved; every signed ground frame was
    a replay from then on, across reboots."""
    bench = Bench(tmp_path, lockstep=True)
    bench.send(MAV.MAVLink_setup_signing_message(1, 1, KEY, TS0))
    bench.pair(HUGE)  # the first pair: board time jumps to 2^62 us, signing time does not
    bench.step(0)
    assert bench.fw.signing.config is not None and bench.fw.clock.now_us >= HUGE
    for _ in range(20):
        bench.pair()
        bench.step(0)
    good = bench.t_hil
    bench.pair(good + HUGE)  # and a later one: refused
    bench.step(0)
    bench.t_hil = good  # the plant goes on from its own time
    assert bench.fw.timebase.refused == 1
    elapsed_units = (bench.t_hil - HUGE) // 10 + 1_000  # 200 ms of pairs (+ wire time)
    ts = bench.fw.signing.config.timestamp  # type: ignore[union-attr]
    assert TS0 <= ts <= TS0 + elapsed_units
    # the ground, signing with timestamps near its own clock, is still heard; a reboot
    # (which saves the timestamp first) changes nothing
    _sign(bench, TS0 + 30_000)
    bench.send(MAV.MAVLink_command_long_message(1, 1, 246, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(10):
        bench.pair()
        bench.step(0)
    assert bench.fw.boots == 2 and bench.fw.telem_parser.counters.replayed == 0
    assert TS0 <= _stored_timestamp(tmp_path) <= TS0 + 30_000 + elapsed_units
    bench.send(MAV.MAVLink_command_long_message(1, 1, 31_000, 0, 0, 0, 0, 0, 0, 0, 0))
    for _ in range(10):
        bench.pair()
        bench.step(0)
    acks: list[Any] = bench.of("COMMAND_ACK")
    assert [a.command for a in acks] == [246, 31_000]
    assert bench.fw.telem_parser.counters.replayed == 0


def test_a_pair_jumping_ahead_is_refused_in_real_time_too(tmp_path: Path) -> None:
    bench = Bench(tmp_path)
    bench.pair(5_000_000)
    bench.step()
    bench.pair(5_000_000 + HUGE)
    bench.step()
    assert bench.fw.timebase.refused == 1
    bench.run(3_000_000)  # host time passes: a pair 3 s later is plausible
    bench.pair(8_000_000)
    bench.step()
    assert bench.fw.timebase.refused == 1 and bench.fw.latest is not None
    assert bench.fw.latest.time_usec == 8_000_000
