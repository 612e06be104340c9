"""The component-metadata files ``b2fc`` serves, checked against the MAVLink documentation,
and read back by the ground's loader.

The reference is the documentation: the fields, JSON types, patterns and required keys that
mavlink/mavlink ``component_metadata/parameter.schema.json`` (version 3) and
``general.schema.json`` name, written out below by hand from those pages (no schema file is
vendored, and our writer is not consulted). The files are decompressed with ``lzma`` here,
not with the loader, so a loader bug cannot hide a file bug.
"""

from __future__ import annotations

import json
import lzma
import re
import zlib
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.mavftp import MAVFTP, FtpError

from firmware_emulator.board.flash import FlashStore
from firmware_emulator.mavlink import Frame
from firmware_emulator.services.param_metadata import ROM_FILES
from firmware_emulator.services.params import ParamService, ParamTable
from groundstation.link.client import FlightComputer
from groundstation.link.connection import Connection
from groundstation.link.param_metadata import (
    MetadataError,
    ParamMeta,
    fetch,
    load_path,
    parameter_file_path,
    parse_parameters,
)
from tests.firmware.ground import B2fc

GENERAL = "/component_metadata/general.json.xz"
PARAMETERS = "/component_metadata/parameters.json.xz"

# parameter.schema.json, "parameters" items: field -> JSON type(s)
NUM, STR, BOOL, INT, ARR = (int, float), (str,), (bool,), (int,), (list,)
PARAM_FIELDS: dict[str, tuple[type, ...]] = {
    "name": STR, "type": STR, "shortDesc": STR, "longDesc": STR, "units": STR,
    "default": NUM, "decimalPlaces": INT, "min": NUM, "max": NUM, "increment": NUM,
    "rebootRequired": BOOL, "group": STR, "category": STR, "volatile": BOOL, "values": ARR,
    "bitmask": ARR, "readOnly": BOOL,
}  # fmt: skip
PARAM_REQUIRED = {"name"}
PARAM_TYPES = {"Uint8", "Int8", "Uint16", "Int16", "Uint32", "Int32", "Float"}
NAME_PATTERN = re.compile(r"^[\.\-a-zA-Z0-9_\{\}]{1,16}$")
PARAMETER_TOP = {"version", "translation", "parameters"}
# general.schema.json
GENERAL_TOP = {"version", "vendorName", "modelName", "firmwareVersion", "hardwareVersion",
               "metadataTypes"}  # fmt: skip
METADATA_TYPE_FIELDS = {"type", "uri", "fileCrc", "uriFallback", "fileCrcFallback",
                        "translationUri", "translationUriFallback"}  # fmt: skip
VERSION_PATTERN = re.compile(r"^\d+\.\d+\.\d+(\.\d+)?$")
COMP_METADATA_TYPE_PARAMETER = 1


def is_a(value: Any, kinds: tuple[type, ...]) -> bool:
    """JSON typing: true/false is not a number."""
    return isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)


def raw_json(path: str) -> Any:
    data = ROM_FILES[path]
    assert data.startswith(b"\xfd7zXZ\x00")  # .xz, as the name says
    return json.loads(lzma.decompress(data))


def parameter_path() -> str:
    (entry,) = raw_json(GENERAL)["metadataTypes"]
    return entry["uri"].removeprefix("mftp://")


def test_general_file_has_the_documented_fields() -> None:
    doc = raw_json(GENERAL)
    assert set(doc) <= GENERAL_TOP and {"version", "metadataTypes"} <= set(doc)
    assert is_a(doc["version"], INT) and doc["version"] >= 1
    assert VERSION_PATTERN.match(doc["firmwareVersion"])
    (entry,) = doc["metadataTypes"]
    assert set(entry) <= METADATA_TYPE_FIELDS and {"type", "uri"} <= set(entry)
    assert entry["type"] == COMP_METADATA_TYPE_PARAMETER
    assert entry["uri"].startswith("mftp:///")  # on the vehicle, MAVLink FTP URL scheme


def test_parameter_file_has_only_the_documented_fields_and_types() -> None:
    doc = raw_json(parameter_path())
    assert set(doc) <= PARAMETER_TOP
    assert is_a(doc["version"], INT) and doc["version"] >= 3
    names = []
    for entry in doc["parameters"]:
        assert set(entry) >= PARAM_REQUIRED, entry
        assert set(entry) <= set(PARAM_FIELDS), set(entry) - set(PARAM_FIELDS)
        for key, value in entry.items():
            assert is_a(value, PARAM_FIELDS[key]), (entry["name"], key, value)
        assert NAME_PATTERN.match(entry["name"])
        assert entry["type"] in PARAM_TYPES
        assert entry["decimalPlaces"] >= 0
        assert entry["min"] <= entry["default"] <= entry["max"]
        for item in entry.get("values", []):
            assert set(item) <= {"value", "description"}
            assert is_a(item["value"], NUM) and is_a(item["description"], STR)
        names.append(entry["name"])
    assert len(names) == len(set(names)) == 30


def _fresh_values(flash: Path) -> dict[str, tuple[float, int]]:
    """(value, type) of every PARAM_VALUE a fresh flight computer sends (its table's service)."""
    svc = ParamService(ParamTable(FlashStore(flash)))
    fields = MappingProxyType({"target_system": 1, "target_component": 1})
    request = Frame(21, "PARAM_REQUEST_LIST", 255, 190, 0, fields, False, None, None, b"")
    outs = svc.handle(request, 1)
    return {o.fields["param_id"].decode(): (o.fields["param_value"], o.fields["param_type"])
            for o in outs}  # fmt: skip


def test_loader_reads_back_what_the_flight_computer_sends(tmp_path: Path) -> None:
    meta = fetch(ROM_FILES.__getitem__)
    wire = _fresh_values(tmp_path)
    assert list(meta) == list(wire)  # every parameter, in index order
    for name, (value, ptype) in wire.items():
        m = meta[name]
        assert ptype == 9 and m.type == "Float"  # REAL32 on the wire, as the file says
        assert m.default is not None and float(np.float32(m.default)) == value
        assert m.minimum is not None and m.maximum is not None
        assert m.minimum <= value <= m.maximum
    kp = meta["PD_KP_PITCH"]
    assert (kp.units, kp.minimum, kp.maximum, kp.default) == ("rad/rad", 0.0, 16.0, 1.0)
    assert kp.short_desc == "Pitch P gain" and kp.group == "PD controller"
    assert not kp.is_integer and kp.format(1.0) == "1.00000"
    assert meta["TRIG_COUNT"].is_integer and meta["TRIG_COUNT"].format(3.0) == "3"
    assert meta["SENS_TO"].units == "s" and meta["SENS_TO"].default == 0.1
    assert meta["SRV_DIR_L"].values == ((-1.0, "reversed"), (1.0, "normal"))
    assert meta["SRV_DIR_L"].range_text() == "-1 reversed, 1 normal"


def test_plain_json_and_unknown_fields_are_read(tmp_path: Path) -> None:
    doc = {"version": 4, "parameters": [{"name": "X", "units": "m", "min": 0, "future": [1]}],
           "somethingNew": True}  # fmt: skip
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    assert load_path(path) == {"X": ParamMeta("X", units="m", minimum=0.0)}


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"\xfd7zXZ\x00garbage", "not a valid .xz"),
        (b"{not json", "not JSON"),
        (b"\xff\xfe", "not JSON"),
        (b"[]", "not a JSON object"),
        (b'{"parameters": []}', "no integer 'version'"),
        (b'{"version": 3}', "no 'parameters' list"),
        (b'{"version": 3, "parameters": [{"units": "m"}]}', "parameters[0] has no 'name'"),
        (b'{"version": 3, "parameters": [{"name": "X", "min": "0"}]}', "X: 'min' is '0'"),
        (b'{"version": 3, "parameters": [{"name": "X", "max": true}]}', "'max' is True"),
        (b'{"version": 3, "parameters": [{"name": "X", "values": [{"x": 1}]}]}', "no 'value'"),
    ],
)
def test_bad_files_are_refused_naming_the_cause(data: bytes, why: str) -> None:
    with pytest.raises(MetadataError, match=re.escape(why)):
        parse_parameters(data, "p.json")


def test_general_file_uri_forms() -> None:
    def general(uri: str) -> bytes:
        return json.dumps({"version": 1, "metadataTypes": [{"type": 1, "uri": uri}]}).encode()

    assert parameter_file_path(general("mftp:///a/p.json.xz")) == "/a/p.json.xz"
    assert parameter_file_path(general("mftp://;comp=1/a/p.json")) == "/a/p.json"
    with pytest.raises(MetadataError, match="not on the vehicle"):
        parameter_file_path(general("https://example.invalid/p.json"))
    with pytest.raises(MetadataError, match="no parameter metadata"):
        parameter_file_path(b'{"version": 1, "metadataTypes": [{"type": 4, "uri": "mftp:///e"}]}')


def test_xz_compression_is_what_a_stock_decoder_reads() -> None:
    """CRC32 integrity check (XZ Embedded, which QGroundControl uses, always has it)."""
    for data in ROM_FILES.values():
        assert data[6:8] == b"\x00\x01"  # stream flags: check type 1 = CRC32
        assert lzma.decompress(data)  # and the check verifies


def mavlink_crc32(data: bytes) -> int:
    """The MAVLink CRC32 (mavlink.io guide/crc.md): the ISO 3309 polynomial started at 0 with no
    final XOR, i.e. zlib's CRC-32 with both inversions undone."""
    return ~zlib.crc32(data, 0xFFFFFFFF) & 0xFFFFFFFF


def test_general_file_crc_is_the_mavlink_crc32_of_the_parameter_file() -> None:
    (entry,) = raw_json(GENERAL)["metadataTypes"]
    assert entry["fileCrc"] == mavlink_crc32(ROM_FILES[parameter_path()])


@pytest.mark.slow
def test_a_stock_ftp_client_and_our_loader_read_the_files_from_b2fc(tmp_path: Path) -> None:
    """pymavlink's MAVFTP downloads the files from a real ``b2fc`` (the general file at its
    well-known path, then the URI it names); the documented checks hold for those bytes, and
    our loader over our FTP client reads the same metadata."""
    fc = B2fc(tmp_path / "flash")
    try:
        m = mavutil.mavlink_connection(fc.paths["telemetry"], baud=115200, source_system=255)
        try:
            m.wait_heartbeat(timeout=30)
            ftp = MAVFTP(m, 1, 1)

            def get(path: str) -> bytes:
                local = tmp_path / Path(path).name
                assert ftp.cmd_get([path, str(local)]).error_code == FtpError.Success
                assert ftp.process_ftp_reply("get", timeout=60).error_code == FtpError.Success
                return local.read_bytes()

            general = get(GENERAL)
            (entry,) = json.loads(lzma.decompress(general))["metadataTypes"]
            uri = entry["uri"].removeprefix("mftp://")
            got = {GENERAL: general, uri: get(uri)}
        finally:
            m.close()
        assert got == ROM_FILES  # what the checks above were made on
        conn = Connection(fc.paths["telemetry"], 115200, reconnect=False)
        conn.open()
        try:
            conn.wait_heartbeat(15.0)
            client = FlightComputer(conn)
            over_ftp = fetch(lambda p: client.download(p).data)
        finally:
            conn.close()
        assert over_ftp == parse_parameters(got[PARAMETERS], "stock download")
        assert over_ftp["TRIG_ACC"].units == "m/s^2" and over_ftp["TRIG_ACC"].maximum == 160.0
    finally:
        fc.kill()
