"""COMMAND_LONG / COMMAND_ACK, telemetry rates and signing against a running b2fc."""

from __future__ import annotations

import struct
from pathlib import Path

from tests.firmware.ground import FC_COMPID, FC_SYSID, FcHandles, Peer, running

ARM, REBOOT, SET_INTERVAL, REQUEST_MESSAGE, CLEAR = 400, 246, 511, 512, 45301
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


def test_arm_refused_without_reference_with_reasons(fc: FcHandles) -> None:
    _, tel, _ = fc
    tel.wait_type("HEARTBEAT")
    ack = tel.command_ack(ARM, 1.0)
    assert ack.result == DENIED
    assert "PreArm: no valid reference table" in tel.texts()
    hb = tel.wait_type("HEARTBEAT")
    assert hb.type == 16 and hb.custom_mode == 1  # FLAPPING_WING, IDLE
    assert not hb.base_mode & 128  # not armed
    assert tel.command_ack(ARM, 0.0).result == ACCEPTED  # disarm when disarmed: nothing to do


def test_unknown_command_unsupported_and_wrong_target_ignored(fc: FcHandles) -> None:
    _, tel, _ = fc
    tel.command(CLEAR, target=42)  # not for us: ignored
    assert tel.command_ack(31_000).result == UNSUPPORTED
    assert tel.command_ack(CLEAR).result == ACCEPTED
    acks = [m for m in tel.seen if m.get_type() == "COMMAND_ACK" and m.command == CLEAR]
    assert len(acks) == 1  # only the correctly addressed one


def test_message_interval_and_request_message(fc: FcHandles) -> None:
    _, tel, _ = fc
    tel.wait_type("ATTITUDE")
    assert tel.command_ack(SET_INTERVAL, 30, -1).result == ACCEPTED  # ATTITUDE off
    tel.wait_type("B2_CONTROL")
    tel.seen.clear()
    for _ in range(40):  # 400 ms of board time; ATTITUDE would have come 4 times at 10 Hz
        tel.wait_type("B2_CONTROL")
    assert not any(m.get_type() == "ATTITUDE" for m in tel.seen)
    assert tel.command_ack(SET_INTERVAL, 30, 0).result == ACCEPTED  # back to default
    tel.wait_type("ATTITUDE")
    assert tel.command_ack(SET_INTERVAL, 99_999, 1000).result == DENIED  # not a stream
    assert tel.command_ack(REQUEST_MESSAGE, 148).result == ACCEPTED
    av = tel.wait_type("AUTOPILOT_VERSION")
    # PARAM_ENCODE_C_CAST (131072), FTP (32), MAVLINK2 (8192); not BYTEWISE (16)
    assert av.capabilities & 131072 and av.capabilities & 32 and av.capabilities & 8192
    assert not av.capabilities & 16


def test_reboot_reinitializes_from_flash(fc: FcHandles) -> None:
    _, tel, _ = fc
    before = tel.wait_type("B2_FC_STATUS")
    tel.wait(lambda m: m.get_type() == "B2_FC_STATUS" and m.time_boot_ms > before.time_boot_ms)
    tel.seen.clear()
    assert tel.command_ack(REBOOT, 1.0).result == ACCEPTED
    tel.wait(lambda m: m.get_type() == "STATUSTEXT" and m.text == "boot done, no reference")
    after = tel.wait_type("B2_FC_STATUS")
    assert after.time_boot_ms < 500
    assert tel.command_ack(REBOOT, 3.0).result == UNSUPPORTED


def _signed_peer(path: str, key: bytes) -> Peer:
    peer = Peer(path)
    peer.mav.signing.secret_key = key
    peer.mav.signing.link_id = 1
    peer.mav.signing.timestamp = 1
    peer.mav.signing.sign_outgoing = True
    return peer


def test_signing_setup_then_unsigned_refused_and_persisted(tmp_path: Path) -> None:
    key = bytes(range(32))
    flash = tmp_path / "flash"
    with running(flash) as (fc, tel, _):
        tel.wait_type("HEARTBEAT")
        tel.send(tel.mav.setup_signing_encode(FC_SYSID, FC_COMPID, key, 5_000_000))
        tel.wait(lambda m: m.get_type() == "STATUSTEXT" and "signing enabled" in m.text)
        tel.command(CLEAR)  # unsigned: refused
        st = tel.wait(lambda m: m.get_type() == "B2_FC_STATUS" and m.rx_bad_signature >= 1)
        assert st.signing == 1
        assert not any(m.get_type() == "COMMAND_ACK" for m in tel.seen)
        tel.close()
        signed = _signed_peer(fc.paths["telemetry"], key)
        try:
            assert signed.command_ack(CLEAR).result == ACCEPTED
            assert any(m.get_signed() for m in signed.seen)  # the FC signs what it sends
        finally:
            signed.close()
    with running(flash) as (fc, tel, _):
        tel.command(CLEAR)
        tel.wait(lambda m: m.get_type() == "B2_FC_STATUS" and m.rx_bad_signature >= 1)
        assert not any(m.get_type() == "COMMAND_ACK" for m in tel.seen)
        data = (flash / "signing.bin").read_bytes()
        assert data[:32] == key and struct.unpack_from("<Q", data, 32)[0] >= 5_000_000
