"""The lockstep loop's direct HIL frame packing/unpacking against the link codec."""

from __future__ import annotations

import math
from dataclasses import fields

import pytest

from groundstation.hil.hilframes import ActuatorReader, FrameWriter
from groundstation.hil.lockstep import PLANT_COMPID, PLANT_SYSID, Actuators, LockstepDriver
from groundstation.link.codec import MavCodec
from groundstation.link.messages import HilActuatorControls, HilSensor, HilStateQuaternion, Message


def _sensor(t: int, x: float) -> HilSensor:
    return HilSensor(t, x, 0.0, -9.81, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0, 1013.2, 0.0, 0.0, 20.0,
                     0x1FFF, 0)  # fmt: skip


def _state(t: int, pitch: float) -> HilStateQuaternion:
    q = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    return HilStateQuaternion(t, q, 0.0, 0.1, 0.0, 1, 2, 3, 4, 0, -5, 6, 7, 8, 0, -9)


def _act(t: int, c: tuple[float, ...], mode: int = 160, flags: int = 1) -> HilActuatorControls:
    return HilActuatorControls(t, c + (0.0,) * (16 - len(c)), mode, flags)


def _values(msg: Message) -> tuple[object, ...]:
    return tuple(getattr(msg, f.name) for f in fields(msg))


@pytest.mark.parametrize(
    "msg",
    [
        _sensor(10_000, 1.5),
        _sensor(0, 0.0),  # mostly zeros: the payload is truncated
        _state(20_000, 0.35),
        _act(30_000, (0.1, -0.2, 1.0)),  # wire order differs from the constructor's
        _act(40_000, (), mode=0, flags=0),  # all zero: one payload byte kept
    ],
)
def test_frame_writer_bytes_are_the_codecs(msg: Message) -> None:
    codec = MavCodec(sysid=PLANT_SYSID, compid=PLANT_COMPID)
    writer = FrameWriter(codec.module, _cls(codec, msg), PLANT_SYSID, PLANT_COMPID)
    for seq in (0, 1, 255):
        codec.mav.seq = seq
        assert writer.frame(seq, _values(msg)) == codec.encode(msg)


def _cls(codec: MavCodec, msg: Message) -> object:
    name = msg.NAME.lower()
    return getattr(codec.module, f"MAVLink_{name}_message")


def _fc_frames(*msgs: HilActuatorControls) -> bytes:
    fc = MavCodec(sysid=1, compid=1)
    return b"".join(fc.encode(m) for m in msgs)


def test_actuator_reader_decodes_runs_of_frames_like_the_codec() -> None:
    msgs = [_act(10_000 * k, (0.01 * k, -0.3, 0.5 * (k % 2))) for k in range(1, 6)]
    frames = [_fc_frames(m) for m in msgs]
    data = b"".join(frames)
    reader = ActuatorReader(MavCodec().module)
    split = reader.split(data)
    assert split is not None
    answers, used = split
    assert used == len(data)
    decoded = [m for f in MavCodec().feed(data) if isinstance(m := f.message, HilActuatorControls)]
    assert len(decoded) == len(msgs)
    assert answers == [(d.time_usec, d.controls, d.mode, d.flags) for d in decoded]
    # an incomplete last frame is left for the next read
    ends = [sum(len(f) for f in frames[: k + 1]) for k in range(len(frames))]
    for cut in (1, 3, 11, ends[0], ends[1] + 5, len(data) - 1):
        part = reader.split(data[:cut])
        assert part is not None
        whole = [e for e in ends if e <= cut]
        assert part == (answers[: len(whole)], whole[-1] if whole else 0)


def test_actuator_reader_refuses_anything_else() -> None:
    reader = ActuatorReader(MavCodec().module)
    good = _fc_frames(_act(10_000, (0.1, 0.2, 0.3)))
    bad_crc = good[:-1] + bytes([good[-1] ^ 0xFF])
    other = MavCodec(sysid=1, compid=1).encode(_sensor(1, 1.0))
    signed = good[:2] + b"\x01" + good[3:]
    for data in (bad_crc, other, b"\x00" + good, signed, good + b"\x55"):
        assert reader.split(data) is None


class _Port:
    path = "test"


def _driver() -> LockstepDriver:
    return LockstepDriver(_Port(), None, None)  # type: ignore[arg-type]


def test_driver_answers_across_reads_and_after_corruption() -> None:
    d = _driver()
    a, b, c = (_fc_frames(_act(10_000 * k, (0.1 * k,))) for k in (1, 2, 3))
    assert d._answers(a[:7]) == []  # fast path, incomplete
    got = d._answers(a[7:] + b)
    assert [x.time_usec for x in got] == [10_000, 20_000]
    assert isinstance(got[0], Actuators) and got[0].left == pytest.approx(0.1)
    # garbage on the link: from then on the codec decodes (and resynchronizes)
    got = d._answers(b"\x00\xfd\x07" + c)
    assert [x.time_usec for x in got] == [30_000]
    assert d.codec.stats.dropped_bytes >= 3
