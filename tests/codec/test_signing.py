"""MAVLink 2 signing: our codec and pymavlink accept each other's signatures; refusals."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emulator.mavlink import (
    SPEC_ALLOWED_UNSIGNED,
    Parser,
    Serializer,
    SigningConfig,
    SigningConfigError,
    timestamp_from_unix_us,
)
from firmware_emulator.mavlink.signing import EPOCH_2015_UNIX_S, NEW_STREAM_MAX_LAG
from tests.codec.peer import DIALECT, MAV, pymav_pack, pymav_parse

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
T0 = timestamp_from_unix_us(1_700_000_000 * 1_000_000)


def pymav(key: bytes | None, link_id: int = 0, ts: int = T0, sysid: int = 255) -> Any:
    mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.link_id = link_id
        mav.signing.timestamp = ts
        mav.signing.sign_outgoing = True
    return mav


def cfg(key: bytes = KEY, ts: int = T0, **kw: object) -> SigningConfig:
    return SigningConfig(secret_key=key, link_id=kw.pop("link_id", 0), timestamp=ts, **kw)  # type: ignore[arg-type]


def hb(mav: Any) -> bytes:
    return pymav_pack(
        mav,
        "HEARTBEAT",
        {"type": 6, "autopilot": 8, "base_mode": 0, "custom_mode": 0, "system_status": 4},
    )


def test_timestamp_epoch_and_units() -> None:
    assert timestamp_from_unix_us(EPOCH_2015_UNIX_S * 1_000_000) == 0
    assert timestamp_from_unix_us(EPOCH_2015_UNIX_S * 1_000_000 + 25) == 2  # 10 us units


@settings(max_examples=30, deadline=None)
@given(link_id=st.integers(0, 255), ts=st.integers(0, (1 << 48) - 10), seq=st.integers(0, 255))
def test_pymavlink_signature_accepted_by_ours(link_id: int, ts: int, seq: int) -> None:
    mav = pymav(KEY, link_id, ts)
    mav.seq = seq
    raw = hb(mav)
    p = Parser(DIALECT, signing=cfg(ts=0))
    (f,) = p.feed(raw)
    assert f.signed and f.link_id == link_id and f.timestamp == ts and f.raw == raw
    assert p.signing is not None and p.signing.timestamp == ts  # local clock raised to it


@settings(max_examples=30, deadline=None)
@given(link_id=st.integers(0, 255), ts=st.integers(0, (1 << 48) - 10))
def test_our_signature_accepted_by_pymavlink(link_id: int, ts: int) -> None:
    signing = cfg(ts=ts, link_id=link_id)
    ser = Serializer(DIALECT, 1, 1, signing=signing)
    raw = ser.pack("B2_FC_STATUS", state=4, signing=1) + ser.pack("HEARTBEAT", type=1)
    assert signing.timestamp == ts + 2  # each signed frame uses the timestamp, then adds one
    peer = pymav(KEY, ts=0)
    a, b = pymav_parse(peer, raw)
    assert a.get_signed() and b.get_signed() and a.get_link_id() == link_id
    assert (a.state, a.signing, b.get_type()) == (4, 1, "HEARTBEAT")
    # byte-identical to pymavlink signing the same message with the same state
    twin = pymav(KEY, link_id, ts, sysid=1)
    twin.srcComponent = 1
    expected = pymav_pack(
        twin,
        "B2_FC_STATUS",
        {**{f.name: 0 for f in DIALECT.by_name["B2_FC_STATUS"].fields}, "state": 4, "signing": 1},
    )
    assert raw.startswith(expected)


def test_wrong_key_refused_both_ways() -> None:
    raw = hb(pymav(OTHER_KEY))
    p = Parser(DIALECT, signing=cfg())
    assert p.feed(raw) == []
    c = p.counters
    assert (c.bad_signature, c.frames_ok, c.dropped_bytes) == (1, 0, len(raw))
    ours = Serializer(DIALECT, signing=cfg(OTHER_KEY)).pack("HEARTBEAT")
    with pytest.raises(MAV.MAVError, match="signature"):
        pymav_parse(pymav(KEY), ours)


def test_replayed_frame_refused_both_ways() -> None:
    raw = hb(pymav(KEY))
    p = Parser(DIALECT, signing=cfg())
    assert len(p.feed(raw)) == 1
    assert p.feed(raw) == []
    assert (p.counters.replayed, p.counters.frames_ok) == (1, 1)
    ours = Serializer(DIALECT, signing=cfg()).pack("HEARTBEAT")
    peer = pymav(KEY)
    assert len(pymav_parse(peer, ours)) == 1
    with pytest.raises(MAV.MAVError, match="signature"):
        pymav_parse(peer, ours)


def test_timestamp_must_increase_per_stream_not_across_streams() -> None:
    p = Parser(DIALECT, signing=cfg(ts=0))
    late = hb(pymav(KEY, link_id=0, ts=T0 + 100))
    early_same_stream = hb(pymav(KEY, link_id=0, ts=T0 + 50))
    early_other_link = hb(pymav(KEY, link_id=1, ts=T0 + 50))
    early_other_sys = hb(pymav(KEY, link_id=0, ts=T0 + 50, sysid=254))
    frames = p.feed(late + early_same_stream + early_other_link + early_other_sys)
    assert [(f.sysid, f.link_id) for f in frames] == [(255, 0), (255, 1), (254, 0)]
    assert p.counters.replayed == 1


def test_new_stream_more_than_a_minute_old_refused() -> None:
    p = Parser(DIALECT, signing=cfg(ts=T0))
    ok = hb(pymav(KEY, link_id=1, ts=T0 - NEW_STREAM_MAX_LAG))
    stale = hb(pymav(KEY, link_id=2, ts=T0 - NEW_STREAM_MAX_LAG - 1))
    assert [f.link_id for f in p.feed(ok + stale)] == [1]
    assert p.counters.replayed == 1


def test_forged_frame_does_not_advance_the_stream() -> None:
    p = Parser(DIALECT, signing=cfg())
    forged = hb(pymav(OTHER_KEY, ts=T0 + 10_000))
    genuine = hb(pymav(KEY, ts=T0 + 1))
    assert len(p.feed(forged + genuine)) == 1
    assert p.counters.bad_signature == 1


def test_unsigned_refused_when_required_and_allow_hook() -> None:
    plain = MAV.MAVLink(None, 255, 190)
    unsigned_hb = hb(plain)
    radio = pymav_pack(
        plain,
        "RADIO_STATUS",
        {"rssi": 1, "remrssi": 2, "txbuf": 3, "noise": 4, "remnoise": 5, "rxerrors": 6, "fixed": 7},
    )
    strict = Parser(DIALECT, signing=cfg())
    assert strict.feed(unsigned_hb + radio) == []
    assert strict.counters.unsigned_refused == 2
    lenient = Parser(DIALECT, signing=cfg(allow_unsigned_ids=SPEC_ALLOWED_UNSIGNED))
    assert [f.name for f in lenient.feed(unsigned_hb + radio)] == ["RADIO_STATUS"]
    optional = Parser(DIALECT, signing=cfg(require_signed=False))
    assert [f.signed for f in optional.feed(unsigned_hb + hb(pymav(KEY)))] == [False, True]
    assert optional.feed(hb(pymav(OTHER_KEY))) == []  # signed frames are still checked


def test_signing_switched_on_at_run_time() -> None:
    """As after SETUP_SIGNING: the firmware replaces parser.signing."""
    p = Parser(DIALECT)
    unsigned = hb(MAV.MAVLink(None, 255, 190))
    assert len(p.feed(unsigned)) == 1
    setup = Serializer(DIALECT, 255, 190).pack(
        "SETUP_SIGNING", initial_timestamp=T0, target_system=1, target_component=1, secret_key=KEY
    )
    (f,) = p.feed(setup)
    p.signing = SigningConfig.from_setup_signing(f.fields)
    assert p.signing.secret_key == KEY and p.signing.timestamp == T0
    assert p.feed(unsigned) == [] and p.counters.unsigned_refused == 1
    assert len(p.feed(hb(pymav(KEY)))) == 1


def test_without_signing_signed_frames_pass_unchecked() -> None:
    raw = hb(pymav(OTHER_KEY, link_id=9, ts=77))
    (f,) = Parser(DIALECT).feed(raw)
    assert (f.signed, f.link_id, f.timestamp) == (True, 9, 77)


def test_board_clock_advances_timestamp_monotonically() -> None:
    s = cfg(ts=1000)
    assert s.advance_from_board_clock(5_000_000) == 1000  # anchors
    assert s.advance_from_board_clock(5_000_105) == 1010
    s.timestamp = 5000  # raised by a received frame
    assert s.advance_from_board_clock(5_000_205) == 5000
    assert s.advance_from_board_clock(5_050_000) == 1000 + 5_000


def test_config_validation() -> None:
    with pytest.raises(SigningConfigError, match="32 bytes"):
        SigningConfig(secret_key=b"short", link_id=0, timestamp=0)
    with pytest.raises(SigningConfigError, match="link_id"):
        SigningConfig(secret_key=KEY, link_id=256, timestamp=0)
    with pytest.raises(ValueError, match="timestamp"):
        dataclasses.replace(cfg(), timestamp=-1)
