"""Lockstep HIL against a running b2fc: one actuator frame per sensor pair, launch, end."""

from __future__ import annotations

from typing import Any

import pytest

from protocols import b2r
from tests.firmware.ground import FC_COMPID, FC_SYSID, FcHandles, Hil, Peer, reference_bytes, upload

ARM, ACTIVATE = 400, 45300
IDLE, LOADED, ARMED, FLYING, DONE = 1, 2, 3, 4, 5
N_SAMPLES = 50


def _step_until(hil: Hil, tel: Peer, pred: Any, limit: int = 200, **sensors: float) -> Any:
    """Step the plant until a telemetry message matches (telemetry only flows with HIL time)."""
    for _ in range(limit):
        hil.step(**sensors)
        for m in tel.poll():
            if pred(m):
                return m
    raise AssertionError("condition not reached within the step limit")


def _state_is(state: int) -> Any:
    return lambda m: m.get_type() in ("B2_FC_STATUS", "B2_CONTROL") and m.state == state


def test_lockstep_clock_stands_still_until_the_plant_steps(fc_lockstep: FcHandles) -> None:
    _, tel, hil_peer = fc_lockstep
    tel.send(tel.mav.param_request_read_encode(FC_SYSID, FC_COMPID, b"TRIG_COUNT", -1))
    # no HIL pair yet: board time does not move, so nothing is sent, not even a heartbeat
    with pytest.raises(TimeoutError):
        tel.wait(lambda m: True, timeout=0.5)
    hil = Hil(hil_peer)
    tel.idle = hil.step
    value = tel.wait_type("PARAM_VALUE", param_id="TRIG_COUNT")
    assert value.param_value == 3.0 and value.param_type == 9  # REAL32
    # the first tick runs at board time = the first pair's time_usec (the clock was near 0,
    # receiving the pair, until then), and each tick then at its own pair's time
    times = [tel.wait_type("B2_CONTROL").time_boot_ms for _ in range(3)]
    assert times == [1_010, 1_020, 1_030]


def test_lockstep_launch_to_done(fc_lockstep: FcHandles) -> None:
    _, tel, hil_peer = fc_lockstep
    hil = Hil(hil_peer)
    tel.idle = hil.step  # in lockstep the link moves only while the plant steps
    ref = reference_bytes(n=N_SAMPLES)
    upload(tel, "/ref/staged.b2r", ref)
    crc = b2r.identity(ref)
    assert tel.command_ack(ACTIVATE, crc & 0xFFFF, crc >> 16).result == 0
    tel.wait(_state_is(LOADED))
    tel.idle = None

    for _ in range(5):
        a = hil.step()
        assert a.time_usec == hil.t_us and a.flags == 1  # lockstep flag
        assert a.controls[2] == 0.0 and not a.mode & 128

    tel.command(ARM, 1.0)
    ack = _step_until(hil, tel, lambda m: m.get_type() == "COMMAND_ACK" and m.command == ARM)
    assert ack.result == 0, tel.texts()
    hb = _step_until(hil, tel, lambda m: m.get_type() == "HEARTBEAT")
    assert hb.base_mode & 128 and hb.custom_mode == ARMED

    # params are refused while armed, with the reason
    tel.seen.clear()
    tel.send(tel.mav.param_set_encode(FC_SYSID, FC_COMPID, b"TRIG_COUNT", 1.0, 9))
    _step_until(hil, tel, lambda m: m.get_type() == "PARAM_VALUE")
    assert "refused while ARMED" in tel.texts()

    for _ in range(15):  # the baro zero (10 samples) is taken
        hil.step()
    # a spike above TRIG_ACC (15 m/s^2) for TRIG_COUNT - 1 = 2 samples does not fire ...
    for _ in range(2):
        a = hil.step(xacc=30.0)
        assert a.controls[2] == 0.0
    # ... the third consecutive one does: FLYING, throttle full from the reference
    a = hil.step(xacc=30.0)
    assert a.controls[2] == 1.0 and a.mode & 128
    full = 1
    while True:
        a = hil.step(xacc=2.0, pitch=0.2)
        if a.controls[2] == 0.0:
            break
        full += 1
        assert full <= N_SAMPLES, "throttle not cut at the end of the reference"
    # each of the 50 samples was flown for one tick, then DONE cut the throttle
    assert full == N_SAMPLES
    _step_until(hil, tel, _state_is(DONE))
    assert "launch detected, following reference" in tel.texts()
    assert "reference finished, throttle cut" in tel.texts()

    # exactly one actuator frame per sensor pair, each with its pair's time_usec
    times = [m.time_usec for m in hil_peer.seen if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert len(times) == hil.steps
    assert times == [1_000_000 + 10_000 * k for k in range(1, hil.steps + 1)]
