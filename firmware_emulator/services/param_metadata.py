"""The parameter table as component metadata: the files a ground station reads over FTP.

The MAVLink component metadata protocol (https://mavlink.io/en/services/component_metadata.html)
describes parameters in a JSON file of ``COMP_METADATA_TYPE_PARAMETER``
(``component_metadata/parameter.schema.json`` in mavlink/mavlink, version 3) that the
component hosts, usually ``.xz``-compressed, and names in its *general* metadata file
(``general.schema.json``); the general file's location is what the COMPONENT_METADATA
message carries. PX4 builds both files at compile time and serves them read-only over
MAVLink FTP; so does ``b2fc``, from :data:`~firmware_emulator.services.param_table.PARAMS`
(built once at import, so the bytes are the same on every boot of one build):

* ``/component_metadata/general.json.xz`` (``protocols.wire.METADATA_GENERAL_PATH``):
  vendor, model, firmware version, and one ``metadataTypes`` entry for the parameter file
  with its ``mftp://`` URI and ``fileCrc`` (the MAVLink CRC32, ``protocols.ftp.file_crc32``).
* ``/component_metadata/parameters.json.xz``: one entry per parameter with the fields the
  schema names: ``name``, ``type`` (``Float``: every parameter travels as REAL32),
  ``shortDesc``, ``longDesc``, ``units``, ``default``, ``min``, ``max``, ``decimalPlaces``,
  ``increment``, ``rebootRequired`` (false: a set takes effect at once), ``group``,
  ``volatile`` (false), ``readOnly`` (false) and, for the sign parameters, ``values``.

Numbers are written as the shortest decimal that reads back as the REAL32 on the wire
(``0.1``, not ``0.10000000149011612``). Discovery: the COMPONENT_METADATA message is not in
the ``common.xml`` this project builds against, so ``b2fc`` cannot send it; a ground station
reads the general file at its well-known path (ours does), and REQUEST_MESSAGE for id 397 is
answered DENIED, one of the answers the protocol gives a component without the service.
"""

from __future__ import annotations

import json
import lzma
from typing import Any

import numpy as np

from firmware_emulator.services.param_table import PARAMS, ParamDef
from protocols.ftp import file_crc32
from protocols.wire import (
    COMP_METADATA_TYPE_PARAMETER,
    METADATA_GENERAL_PATH,
    METADATA_PARAMETERS_PATH,
)

#: parameter.schema.json's file format version written here.
PARAMETER_FILE_VERSION = 3
GENERAL_FILE_VERSION = 1
FIRMWARE_VERSION = "0.1.0"  # as AUTOPILOT_VERSION.flight_sw_version says


def _number(x: float) -> float | int:
    """The shortest decimal that is the same REAL32 (an int when it is integral)."""
    f = np.float32(x)
    if float(f).is_integer():
        return int(f)
    return float(np.format_float_positional(f, unique=True, trim="-"))


def parameter_entry(p: ParamDef) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "name": p.name,
        "type": "Float",
        "shortDesc": p.short,
        "longDesc": p.long,
        "units": p.units,
        "default": _number(p.si(p.default)),
        "min": _number(p.si(p.minimum)),
        "max": _number(p.si(p.maximum)),
        "decimalPlaces": p.decimals,
        "increment": _number(p.increment),
        "rebootRequired": False,
        "group": p.group,
        "volatile": False,
        "readOnly": False,
    }
    if p.values:
        entry["values"] = [{"value": _number(p.si(v)), "description": d} for v, d in p.values]
    return entry


def parameters_json() -> bytes:
    doc = {"version": PARAMETER_FILE_VERSION, "parameters": [parameter_entry(p) for p in PARAMS]}
    return json.dumps(doc, indent=1).encode()


def _xz(data: bytes) -> bytes:
    # CRC32 integrity check: the one every xz decoder has (XZ Embedded's CRC64 is optional)
    return lzma.compress(data, format=lzma.FORMAT_XZ, check=lzma.CHECK_CRC32)


def general_json(parameters_file: bytes) -> bytes:
    doc = {
        "version": GENERAL_FILE_VERSION,
        "vendorName": "B2 ground station project",
        "modelName": "b2fc (emulated STM32F429 flight computer of Bat Bot B2)",
        "firmwareVersion": FIRMWARE_VERSION,
        "metadataTypes": [
            {
                "type": COMP_METADATA_TYPE_PARAMETER,
                "uri": f"mftp://{METADATA_PARAMETERS_PATH}",
                "fileCrc": file_crc32(parameters_file),
            }
        ],
    }
    return json.dumps(doc, indent=1).encode()


def _build() -> dict[str, bytes]:
    parameters = _xz(parameters_json())
    return {
        METADATA_GENERAL_PATH: _xz(general_json(parameters)),
        METADATA_PARAMETERS_PATH: parameters,
    }


#: Read-only files for the FTP server: path -> contents.
ROM_FILES: dict[str, bytes] = _build()
