"""The parameter table and service in-process: engineering units, the driver-edge conversion,
refusals with their reason and PARAM_ERROR code, and a failing flash write.

The conversions are checked against numbers worked out by hand from the C expressions in
``services/param_table.py`` (``lroundf(x * 65536.0f)``: 0.05 -> 3277), not against the code.
"""

from __future__ import annotations

import errno
import math
import random
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pytest

from firmware_emulator.board.flash import FaultPlan, FlashOp, FlashStore
from firmware_emulator.core import CoreConfig
from firmware_emulator.mavlink import Frame
from firmware_emulator.services.param_table import INDEX, PARAMS, Q16, TICKS, ValueRefused
from firmware_emulator.services.params import ParamService, ParamTable, config_from

REAL32, INT32 = 9, 6  # MAV_PARAM_TYPE (common.xml), written out
DOES_NOT_EXIST, OUT_OF_RANGE, PERMISSION_DENIED = 1, 2, 3  # MAV_PARAM_ERROR
IDLE, ARMED, FLYING = 1, 3, 4  # B2_FC_STATE


def f32(x: float) -> float:
    return float(np.float32(x))


# --- the conversion ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("value", "raw"),
    [
        (1.0, 65536),
        (0.05, 3277),  # 3276.8 -> nearest
        (-0.05, -3277),
        (0.2, 13107),  # 13107.2
        (1.5 / 65536, 2),  # a half: away from zero
        (-1.5 / 65536, -2),
        (2.5 / 65536, 3),
        (0.4 / 65536, 0),
        (15.0, 983040),
        (math.pi, 205887),  # 205887.416
    ],
)
def test_q16_is_nearest_with_halves_away_from_zero(value: float, raw: int) -> None:
    assert Q16.to_raw(value) == raw


def test_q16_stores_within_half_a_step_and_reads_back_exactly() -> None:
    rng = random.Random(7)
    for _ in range(5000):
        x = f32(rng.uniform(-16, 16))
        raw = Q16.to_raw(x)
        assert abs(raw / 65536 - x) <= 2**-17  # what a stock GCS compares within 1e-5
        assert Q16.to_si(raw) == raw / 65536  # exact as a REAL32
        assert Q16.to_raw(Q16.to_si(raw)) == raw  # setting what was read changes nothing


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e10, 32768.0, -1e30])
def test_q16_refuses_what_has_no_q16_16_form(value: float) -> None:
    with pytest.raises(ValueRefused):
        Q16.to_raw(value)


def test_ticks_take_whole_control_ticks_only() -> None:
    assert TICKS.to_raw(0.1) == 10
    assert TICKS.to_raw(0.07) == 7
    assert TICKS.to_si(10) == f32(0.1)
    with pytest.raises(ValueRefused, match="whole number"):
        TICKS.to_raw(0.105)


def test_every_stored_value_survives_the_wire() -> None:
    """For each parameter, its bounds, default and samples between: stored -> REAL32 -> stored."""
    rng = random.Random(3)
    for p in PARAMS:
        raws = {
            p.minimum,
            p.maximum,
            p.default,
            *(rng.randint(p.minimum, p.maximum) for _ in range(200)),
        }
        for raw in raws:
            wire = f32(p.si(raw))
            assert p.encoding.to_raw(wire) == raw, (p.name, raw)


def test_defaults_are_the_core_defaults_in_si() -> None:
    assert config_from({p.name: p.default for p in PARAMS}) == CoreConfig()
    si = {p.name: p.si(p.default) for p in PARAMS}
    assert si["PD_KP_PITCH"] == 1.0  # not 65536
    assert si["TRIG_ACC"] == 15.0
    assert si["SENS_TO"] == f32(0.1)  # 10 ticks of 10 ms
    assert abs(si["PITCH_ABORT"] - math.radians(60)) < 2**-16
    assert si["SRV_MAX"] == 2000.0 and si["TRIG_COUNT"] == 3.0


def test_params_documented_in_firmware_md() -> None:
    doc = (Path(__file__).parents[2] / "docs" / "firmware.md").read_text()
    for p in PARAMS:
        assert f"`{p.name}`" in doc, p.name


# --- the table: RAM, flash -----------------------------------------------------------------
def test_accepted_value_is_stored_as_its_integer_and_survives_a_reboot(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path)
    table = ParamTable(flash)
    assert table.set("PD_KD_PITCH", f32(0.07)) is None
    assert table.values["PD_KD_PITCH"] == 4588  # 0.07 * 65536 = 4587.52
    assert table.set("SENS_TO", f32(0.25)) is None
    assert table.values["SENS_TO"] == 25
    again = ParamTable(flash)
    assert again.load() == []
    assert again.values == table.values


def test_corrupt_params_file_falls_back_to_defaults(tmp_path: Path) -> None:
    flash = FlashStore(tmp_path)
    assert ParamTable(flash).set("TRIG_COUNT", 7.0) is None
    raw = bytearray((tmp_path / "params.bin").read_bytes())
    raw[10] ^= 0xFF
    (tmp_path / "params.bin").write_bytes(bytes(raw))
    fresh = ParamTable(flash)
    problems = fresh.load()
    assert problems and "CRC" in problems[0]
    assert fresh.values["TRIG_COUNT"] == 3


@pytest.mark.parametrize(
    ("name", "value", "why"),
    [
        ("TRIG_COUNT", 0.0, "range 1..50"),
        ("TRIG_COUNT", 2.5, "whole number"),
        ("PD_KP_PITCH", 16.5, "range 0..16"),
        ("PD_KP_PITCH", math.nan, "not a finite number"),
        ("SRV_DIR_L", 0.0, "allowed -1, 1"),
        ("SENS_TO", 0.105, "whole number"),
        ("THR_MAX", 2001.0, "range 1000..2000"),
    ],
)
def test_refusals_name_the_cause_and_change_nothing(
    tmp_path: Path, name: str, value: float, why: str
) -> None:
    table = ParamTable(FlashStore(tmp_path))
    before = dict(table.values)
    refusal = table.set(name, value)
    assert refusal is not None and why in refusal.text and name in refusal.text
    assert refusal.error == OUT_OF_RANGE
    assert table.values == before and table.version == 0
    assert not (tmp_path / "params.bin").exists()


def test_cross_parameter_check_uses_the_core_validation(tmp_path: Path) -> None:
    table = ParamTable(FlashStore(tmp_path))
    assert table.set("SRV_MAX", 1600.0) is None
    refusal = table.set("SRV_MIN", 1700.0)  # in its own range, above SRV_MAX
    assert refusal is not None and "SRV_MIN" in refusal.text
    assert table.values["SRV_MIN"] == 1000


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EIO])
@pytest.mark.parametrize("op", [FlashOp.OPEN, FlashOp.WRITE, FlashOp.SYNC, FlashOp.RENAME])
def test_failed_flash_write_refuses_and_keeps_ram_and_flash(
    tmp_path: Path, code: int, op: FlashOp
) -> None:
    """Each step of the atomic write failing (the flash layer's fault seam): refused, the
    cause named, the old value in RAM and in flash, counted."""
    faults = FaultPlan()
    flash = FlashStore(tmp_path, faults=faults)
    table = ParamTable(flash)
    assert table.set("TRIG_COUNT", 5.0) is None
    stored = (tmp_path / "params.bin").read_bytes()
    faults.add(code, ops=[op])  # the one write of this set
    svc = ParamService(table)
    outs = svc.handle(_set("TRIG_COUNT", 9.0), IDLE)
    assert faults.log and faults.log[0][0] is op  # the fault did fire
    assert [o.name for o in outs] == ["STATUSTEXT", "PARAM_VALUE"]
    assert (
        outs[0].fields["text"]
        == f"TRIG_COUNT not set: flash write {errno.errorcode[code]}".encode()
    )
    assert outs[-1].fields["param_value"] == 5.0  # the old value answered
    assert table.values["TRIG_COUNT"] == 5 and table.version == 1
    assert table.flash_failures == 1 and svc.refused == 1
    assert (tmp_path / "params.bin").read_bytes() == stored
    fresh = ParamTable(FlashStore(tmp_path))
    assert fresh.load() == [] and fresh.values["TRIG_COUNT"] == 5


# --- the service: PARAM_VALUE, PARAM_ERROR -----------------------------------------------
def _frame(name: str, fields: dict[str, Any]) -> Frame:
    msgid = {"PARAM_SET": 23, "PARAM_REQUEST_READ": 20, "PARAM_REQUEST_LIST": 21}[name]
    fields = {"target_system": 1, "target_component": 1, **fields}
    return Frame(msgid, name, 42, 7, 0, MappingProxyType(fields), False, None, None, b"")


def _set(name: str, value: float, ptype: int = REAL32) -> Frame:
    return _frame(
        "PARAM_SET", {"param_id": name.encode(), "param_value": value, "param_type": ptype}
    )


def _service(tmp_path: Path) -> ParamService:
    return ParamService(ParamTable(FlashStore(tmp_path)))


def test_every_value_goes_out_as_real32_in_si(tmp_path: Path) -> None:
    outs = _service(tmp_path).handle(_frame("PARAM_REQUEST_LIST", {}), IDLE)
    assert [o.fields["param_index"] for o in outs] == list(range(len(PARAMS)))
    assert {o.fields["param_type"] for o in outs} == {REAL32}
    by_name = {o.fields["param_id"].decode(): o.fields["param_value"] for o in outs}
    assert by_name["PD_KP_PITCH"] == 1.0 and by_name["BARO_WIN"] == 8.0


def test_set_answers_the_stored_value(tmp_path: Path) -> None:
    svc = _service(tmp_path)
    (out,) = svc.handle(_set("PD_KD_PITCH", f32(0.05)), IDLE)
    assert out.name == "PARAM_VALUE" and out.fields["param_type"] == REAL32
    assert out.fields["param_value"] == 3277 / 65536  # within 2^-17 of 0.05


def test_refused_set_gets_text_param_error_and_the_old_value(tmp_path: Path) -> None:
    svc = _service(tmp_path)
    outs = svc.handle(_set("BARO_WIN", 65.0), IDLE)
    assert [o.name for o in outs] == ["STATUSTEXT", "PARAM_ERROR", "PARAM_VALUE"]
    assert b"BARO_WIN=65 refused: range 1..64" in outs[0].fields["text"]
    err = outs[1].fields
    assert (err["target_system"], err["target_component"]) == (42, 7)  # to the sender
    assert err["param_id"] == b"BARO_WIN" and err["error"] == OUT_OF_RANGE
    assert outs[2].fields["param_value"] == 8.0
    assert svc.refused == 1


@pytest.mark.parametrize("state", [ARMED, FLYING])
def test_set_while_armed_is_permission_denied(tmp_path: Path, state: int) -> None:
    svc = _service(tmp_path)
    outs = svc.handle(_set("TRIG_COUNT", 4.0), state)
    assert [o.name for o in outs] == ["STATUSTEXT", "PARAM_ERROR", "PARAM_VALUE"]
    assert outs[1].fields["error"] == PERMISSION_DENIED
    assert svc.table.values["TRIG_COUNT"] == 3


def test_int32_set_is_refused_not_reinterpreted(tmp_path: Path) -> None:
    """A byte-wise INT32 of 3 is the float 4.2e-45: read C-cast it would set PD_KP_PITCH to 0."""
    svc = _service(tmp_path)
    outs = svc.handle(_set("PD_KP_PITCH", 4.2e-45, INT32), IDLE)
    assert [o.name for o in outs] == ["STATUSTEXT", "PARAM_VALUE"]
    assert b"PD_KP_PITCH: type INT32 refused, REAL32 only" in outs[0].fields["text"]
    assert svc.table.values["PD_KP_PITCH"] == 65536


def test_unknown_names_and_indexes_get_does_not_exist(tmp_path: Path) -> None:
    svc = _service(tmp_path)
    for frame in (
        _set("NO_SUCH", 1.0),
        _frame("PARAM_REQUEST_READ", {"param_id": b"NO_SUCH", "param_index": -1}),
        _frame("PARAM_REQUEST_READ", {"param_id": b"", "param_index": len(PARAMS)}),
    ):
        outs = svc.handle(frame, IDLE)
        assert [o.name for o in outs] == ["STATUSTEXT", "PARAM_ERROR"]
        assert outs[1].fields["error"] == DOES_NOT_EXIST
    assert svc.refused == 1  # the PARAM_SET


def test_index_order_is_the_table_order() -> None:
    assert [INDEX[p.name] for p in PARAMS] == list(range(len(PARAMS)))


def test_the_planners_flight_computer_limits_are_the_flight_computers_defaults() -> None:
    """The planner states the flight computer's aborts (``[flight_computer]``) without
    importing the firmware; this holds the two in step."""
    from groundstation.planning.params import B2Params  # noqa: PLC0415

    fc = B2Params().flight_computer
    si = {p.name: p.si(p.default) for p in PARAMS}
    assert math.degrees(si["PITCH_ABORT"]) == pytest.approx(fc.pitch_abort_deg, abs=1e-3)
    assert math.degrees(si["ROLL_ABORT"]) == pytest.approx(fc.roll_abort_deg, abs=1e-3)
