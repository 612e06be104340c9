"""The sans-I/O codec and the dataclass boundary, with pymavlink as the independent peer."""

from __future__ import annotations

import hashlib
import random
from typing import Any

import pytest

from groundstation.link.b2_messages import B2Control
from groundstation.link.codec import MavCodec
from groundstation.link.messages import (
    CommandLong,
    FileTransferProtocol,
    Heartbeat,
    HilActuatorControls,
    OtherMessage,
    ParamSet,
    ParamValue,
    ServoOutputRaw,
    SetupSigning,
    StatusText,
)
from groundstation.link.translate import from_mavlink
from tests.link.peer import pym


def fc_mav() -> Any:
    m = pym()
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    return mav


def fc_frames() -> list[bytes]:
    """A stream of frames packed by pymavlink as the flight computer would send them."""
    m = pym()
    mav = fc_mav()
    msgs = [
        m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3),
        m.MAVLink_b2_control_message(
            1234,
            500,
            50,
            16384,
            -32768,
            3 * 65536,
            65536 * 5 // 2,
            100,
            -7,
            1000,
            -1000,
            1500,
            1490,
            1800,
            4,
            1,
        ),
        m.MAVLink_statustext_message(4, b"pitch limit", 0, 0),
        m.MAVLink_param_value_message(b"PITCH_KP", 1.25, 9, 12, 3),
        m.MAVLink_servo_output_raw_message(99, 0, *range(1000, 1016)),
        m.MAVLink_file_transfer_protocol_message(0, 255, 190, list(range(251))),
        m.MAVLink_system_time_message(5, 6),
    ]
    out = []
    for msg in msgs:
        out.append(bytes(msg.pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    return out


def test_every_chunk_size_gives_the_same_messages() -> None:
    stream = b"".join(fc_frames())
    reference = [f.message for f in MavCodec().feed(stream)]
    assert len(reference) == 7
    for size in range(1, 80):
        codec = MavCodec()
        got: list[Any] = []
        for i in range(0, len(stream), size):
            got.extend(f.message for f in codec.feed(stream[i : i + size]))
        assert got == reference, size


def test_dataclasses_carry_the_values_and_si_view() -> None:
    frames = MavCodec().feed(b"".join(fc_frames()))
    hb, ctl, text, param, servo, ftp, other = (f.message for f in frames)
    assert isinstance(hb, Heartbeat) and hb.type == 1 and hb.autopilot == 3
    assert isinstance(ctl, B2Control) and ctl.pitch_meas == 16384
    si = ctl.si
    assert si.pitch_meas == 0.25 and si.pitch_ref == -0.5 and si.alt_meas == 3.0
    assert si.alt_ref == 2.5 and si.t_ref_s == 0.5 and si.time_boot_s == 1.234
    assert si.saturated is True and si.servo_right == 1490
    assert isinstance(text, StatusText) and text.text == "pitch limit"
    assert isinstance(param, ParamValue) and param.param_id == "PITCH_KP"
    assert param.param_value == 1.25 and param.param_type == 9
    assert isinstance(servo, ServoOutputRaw) and servo.servo == tuple(range(1000, 1016))
    assert isinstance(ftp, FileTransferProtocol) and ftp.payload == bytes(range(251))
    assert isinstance(other, OtherMessage) and other.name == "SYSTEM_TIME"
    assert other.get("time_boot_ms") == 6
    assert frames[0].sysid == 1 and [f.seq for f in frames] == list(range(7))
    with pytest.raises(AttributeError):
        ctl.pitch_meas = 0  # type: ignore[misc]


def test_reserved_sequence_numbers_are_skipped_by_the_encoder_across_the_wrap() -> None:
    """Frames packed outside the codec (the HIL fast path) take their numbers from
    ``reserve_seq``; the codec's own frames continue after them, as pymavlink sees it."""
    codec = MavCodec(sysid=1, compid=26)
    for _ in range(253):
        codec.encode(Heartbeat(6, 8, 0, 0, 4))
    assert codec.reserve_seq(2) == 253  # 253, 254 go to frames packed elsewhere
    assert codec.reserve_seq(1) == 255
    decoded = fc_mav().parse_buffer(codec.encode(Heartbeat(6, 8, 0, 0, 4)))
    assert [d.get_seq() for d in decoded] == [0]
    assert codec.stats.sent == 253 + 3 + 1
    with pytest.raises(ValueError, match=r"1\.\.256"):
        codec.reserve_seq(0)


def test_sent_messages_decode_in_pymavlink() -> None:
    codec = MavCodec()
    msgs = [
        CommandLong(1, 1, 400, 0, 1.0),
        ParamSet(1, 1, "ALT_KP", 0.199951171875, 9),
        FileTransferProtocol(0, 1, 1, b"\x01\x02\x03"),
        HilActuatorControls(10, (0.5, -0.25, 1.0), 129, 1),
        SetupSigning(1, 1, bytes(range(32)), 77),
    ]
    peer = fc_mav()
    decoded = peer.parse_buffer(b"".join(codec.encode(m) for m in msgs))
    assert [d.get_type() for d in decoded] == [
        "COMMAND_LONG",
        "PARAM_SET",
        "FILE_TRANSFER_PROTOCOL",
        "HIL_ACTUATOR_CONTROLS",
        "SETUP_SIGNING",
    ]
    assert [d.get_seq() for d in decoded] == [0, 1, 2, 3, 4]
    assert decoded[0].get_srcSystem() == 255 and decoded[0].get_srcComponent() == 190
    assert decoded[1].param_value == 0.199951171875 and decoded[1].param_type == 9
    assert bytes(decoded[2].payload[:3]) == b"\x01\x02\x03"
    assert list(decoded[3].controls[:3]) == [0.5, -0.25, 1.0]
    assert bytes(decoded[4].secret_key) == bytes(range(32))
    # and back through the boundary unchanged (fixed-size arrays come back padded)
    back = [from_mavlink(d) for d in decoded]
    assert back[:2] == msgs[:2] and back[4] == msgs[4]
    assert back[2] == FileTransferProtocol(0, 1, 1, b"\x01\x02\x03".ljust(251, b"\0"))
    assert back[3] == HilActuatorControls(10, (0.5, -0.25, 1.0) + (0.0,) * 13, 129, 1)
    assert "secret_key=<hidden>" in repr(msgs[4]) and "\\x1f" not in repr(msgs[4])


def test_resynchronises_after_dropped_and_flipped_bytes() -> None:
    frames = fc_frames() * 20
    rng = random.Random(5)
    damaged = []
    ruined = set()
    for i, f in enumerate(frames):
        b = bytearray(f)
        if i % 5 == 1:
            del b[rng.randrange(len(b))]
            ruined.add(i)
        elif i % 5 == 3:
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
            ruined.add(i)
        damaged.append(bytes(b))
    codec = MavCodec()
    got = codec.feed(b"garbage\xfd\x03" + b"".join(damaged))
    expected = [f for i, f in enumerate(frames) if i not in ruined]
    # every undamaged frame survives, even right after a damaged one
    assert [g.raw for g in got] == expected
    assert codec.stats.bad_crc + codec.stats.unknown_id > 0


def test_signing_both_ways_and_refusal_of_wrong_keys() -> None:
    key = hashlib.sha256(b"bat bot").digest()
    m = pym()
    gcs = MavCodec(signing_time_us=lambda: 1_700_000_000_000_000)
    gcs.enable_signing(key)
    peer = fc_mav()
    peer.signing.secret_key = key
    peer.signing.sign_outgoing = True
    peer.signing.timestamp = 1
    # ours verified by pymavlink with the key, with a fresh timestamp from the clock
    out = peer.parse_buffer(gcs.encode(CommandLong(1, 1, 400, 0, 1.0)))
    assert out[0].get_type() == "COMMAND_LONG" and out[0].get_signed()
    assert gcs.signing_timestamp > (1_700_000_000 - 1_420_070_400) * 100_000
    # theirs accepted by us
    signed = bytes(m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3).pack(peer))
    got = gcs.feed(signed)
    assert len(got) == 1 and got[0].signed
    # unsigned and wrongly signed frames are refused and counted
    plain = bytes(m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3).pack(fc_mav()))
    wrong = fc_mav()
    wrong.signing.secret_key = hashlib.sha256(b"other").digest()
    wrong.signing.sign_outgoing = True
    wrong.signing.timestamp = 10**12
    forged = bytes(m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3).pack(wrong))
    assert gcs.feed(plain + forged) == []
    assert gcs.stats.bad_signature == 2
    # a replay of the accepted frame is refused too (timestamp not newer)
    assert gcs.feed(signed) == []
