"""The flight computer's codec behind a noisy paced line: what survives is intact and in order."""

from __future__ import annotations

from firmware_emulator.mavlink import Dialect, Parser, Serializer
from groundstation.hil.line import DuplexLink, FaultConfig, VirtualClock

DIALECT = Dialect.load()


def test_frames_through_a_noisy_line() -> None:
    clock = VirtualClock()
    faults = FaultConfig(
        drop=0.0005, bitflip=0.0005, duplicate=0.0002, burst_prob=1e-4, burst_len=20
    )
    link = DuplexLink(921600, clock, faults_ab=faults, seed=5)
    ser = Serializer(DIALECT, 1, 26)
    parser = Parser(DIALECT)
    sent = []
    received = []
    for tick in range(3000):  # 30 s of 100 Hz HIL sensor frames
        t_us = tick * 10_000
        sent.append(t_us)
        link.a.write(ser.pack("HIL_SENSOR", time_usec=t_us, zacc=-9.81, abs_pressure=1013.25))
        clock.advance(10_000)
        received += [f.fields["time_usec"] for f in parser.feed(link.b.read())]
    assert link.next_arrival_us() is None  # a 65-byte frame takes 0.8 ms of the 10 ms tick
    c = parser.counters
    lc = link.a_to_b.counters
    assert lc.dropped + lc.bitflips + lc.duplicated + lc.bursts > 0
    assert received == sorted(set(received))  # in order, never twice, none invented
    assert set(received) <= set(sent)
    lost = len(sent) - len(received)
    assert (
        0 < lost <= lc.dropped + lc.bitflips + lc.duplicated + 2 * lc.bursts
    )  # a burst may span two
    assert c.bad_crc + c.unknown_id + c.bad_incompat > 0 and c.frames_ok == len(received)
