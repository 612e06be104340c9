"""Parameter protocol against a running b2fc: list, get, set, refusals, persistence."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

from firmware_emulator.services.params import PARAMS
from tests.firmware.ground import FC_COMPID, FC_SYSID, Peer, running

INT32 = 6  # MAV_PARAM_TYPE_INT32


def as_int(value: float) -> int:
    """Byte-wise decoding, written independently of the firmware: float bytes -> int32."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def as_float(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", value))[0]


def _set(tel: Peer, name: str, value: int) -> Any:
    tel.send(tel.mav.param_set_encode(FC_SYSID, FC_COMPID, name.encode(), as_float(value), INT32))
    return tel.wait_type("PARAM_VALUE", param_id=name)


def _get(tel: Peer, name: str = "", index: int = -1) -> Any:
    tel.send(tel.mav.param_request_read_encode(FC_SYSID, FC_COMPID, name.encode(), index))
    if name:
        return tel.wait_type("PARAM_VALUE", param_id=name)
    return tel.wait_type("PARAM_VALUE", param_index=index)


def test_list_get_set_refuse_and_persist(tmp_path: Path) -> None:
    flash = tmp_path / "flash"
    with running(flash) as (_, tel, _hil):
        tel.send(tel.mav.param_request_list_encode(FC_SYSID, FC_COMPID))
        got: dict[int, Any] = {}
        while len(got) < len(PARAMS):
            m = tel.wait_type("PARAM_VALUE")
            got[m.param_index] = m
        assert {m.param_count for m in got.values()} == {len(PARAMS)}
        assert {m.param_type for m in got.values()} == {INT32}
        names = {m.param_id: as_int(m.param_value) for m in got.values()}
        assert names["TRIG_COUNT"] == 3 and names["TRIG_ACC"] == 15 << 16
        assert names["SRV_TRIM_L"] == 0 and names["BARO_WIN"] == 8

        by_index = _get(tel, index=got_index(got, "PD_KP_PITCH"))
        assert by_index.param_id == "PD_KP_PITCH" and as_int(by_index.param_value) == 65536

        # negative values survive the byte-wise float field (they are NaN patterns)
        assert as_int(_set(tel, "SRV_TRIM_L", -37).param_value) == -37
        assert as_int(_get(tel, "SRV_TRIM_L").param_value) == -37
        assert as_int(_set(tel, "TRIG_ACC", 20 << 16).param_value) == 20 << 16

        tel.seen.clear()
        refused = _set(tel, "BARO_WIN", 65)
        assert as_int(refused.param_value) == 8  # unchanged value answered
        text = tel.texts()
        assert "BARO_WIN" in text and "1..64" in text

        tel.seen.clear()
        refused = _set(tel, "SRV_DIR_L", 0)
        assert as_int(refused.param_value) == 1
        assert "allowed" in tel.texts()

    with running(flash) as (_, tel, _hil):
        assert as_int(_get(tel, "SRV_TRIM_L").param_value) == -37
        assert as_int(_get(tel, "TRIG_ACC").param_value) == 20 << 16
        assert as_int(_get(tel, "BARO_WIN").param_value) == 8


def got_index(got: dict[int, Any], name: str) -> int:
    return next(i for i, m in got.items() if m.param_id == name)
