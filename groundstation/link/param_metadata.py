"""Parameter metadata as the MAVLink component metadata protocol serves it: the loader.

A component describes its parameters in a JSON file of type ``COMP_METADATA_TYPE_PARAMETER``
(mavlink/mavlink ``component_metadata/parameter.schema.json``), usually ``.xz``-compressed,
named by its *general* metadata file (``general.schema.json``: ``metadataTypes[].uri``).
``b2fc`` hosts both on its MAVLink FTP server; the general file is at the well-known path
``protocols.wire.METADATA_GENERAL_PATH`` (the COMPONENT_METADATA message that would carry it
is not in the ``common.xml`` this project builds against).

* :func:`parse_parameters`: the parameter file (``.xz`` or plain JSON) -> ``{name: ParamMeta}``.
* :func:`parameter_file_path`: the general file -> the FTP path of the parameter file.
* :func:`fetch`: both steps, with a function that reads a file from the flight computer.
* :func:`load_path`: a parameter file on disk (``b2gs params --metadata FILE``).

Fields the schema names and this loader keeps: ``name``, ``type``, ``shortDesc``,
``longDesc``, ``units``, ``default``, ``min``, ``max``, ``decimalPlaces``, ``increment``,
``rebootRequired``, ``group``, ``readOnly``, ``values``. Fields it does not use
(``category``, ``volatile``, ``bitmask``, ``translation``) and fields of later versions are
ignored, as the protocol asks of a reader. A file that is not JSON, or whose entries have the
wrong types, raises :class:`MetadataError` naming the file and the entry.
"""

from __future__ import annotations

import json
import lzma
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.errors import B2Error, InputError
from protocols.wire import COMP_METADATA_TYPE_PARAMETER, METADATA_GENERAL_PATH

XZ_MAGIC = b"\xfd7zXZ\x00"
MFTP = "mftp://"


class MetadataError(B2Error, ValueError):
    """A component metadata file that cannot be used (not JSON, wrong types, no entry)."""


@dataclass(frozen=True, slots=True)
class ParamMeta:
    """One parameter's metadata (None: the file does not say)."""

    name: str
    short_desc: str = ""
    long_desc: str = ""
    units: str = ""
    default: float | None = None
    minimum: float | None = None
    maximum: float | None = None
    decimal_places: int | None = None
    increment: float | None = None
    type: str | None = None
    reboot_required: bool = False
    read_only: bool = False
    group: str = ""
    values: tuple[tuple[float, str], ...] = ()

    @property
    def is_integer(self) -> bool:
        """Whole numbers only: no decimal places and a whole increment (or an integer type)."""
        if self.type is not None and self.type != "Float":
            return True
        return self.decimal_places == 0 and (self.increment or 1.0).is_integer()

    def format(self, value: float) -> str:
        """``value`` with the file's decimal places (trailing zeros kept: they show the step)."""
        if self.decimal_places is None:
            return f"{value:g}"
        return f"{value:.{self.decimal_places}f}"

    def range_text(self) -> str:
        if self.values:
            return ", ".join(f"{v:g} {d}" for v, d in self.values)
        lo = "" if self.minimum is None else f"{self.minimum:g}"
        hi = "" if self.maximum is None else f"{self.maximum:g}"
        return f"{lo}..{hi}" if lo or hi else ""


def decompress(data: bytes, source: str) -> bytes:
    """The JSON bytes of a metadata file, ``.xz`` or plain (recognised by its magic)."""
    if not data.startswith(XZ_MAGIC):
        return data
    try:
        return lzma.decompress(data, format=lzma.FORMAT_XZ)
    except lzma.LZMAError as exc:
        raise MetadataError(f"{source}: not a valid .xz file ({exc})") from exc


def _document(data: bytes, source: str) -> dict[str, Any]:
    try:
        doc = json.loads(decompress(data, source))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetadataError(f"{source}: not JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise MetadataError(f"{source}: the top level is not a JSON object")
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise MetadataError(f"{source}: no integer 'version'")
    return doc


def _get(entry: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    """``entry[key]`` when present and of ``kind`` (bool is never a number), else None."""
    if key not in entry:
        return None
    value = entry[key]
    if (isinstance(value, bool) and kind is not bool) or not isinstance(value, kind):
        raise MetadataError(f"{where}: '{key}' is {value!r}, not {_kind_name(kind)}")
    return value


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "a string", bool: "true/false", int: "an integer", list: "a list"}
    return "a number" if isinstance(kind, tuple) else names.get(kind, kind.__name__)


_NUMBER = (int, float)


def _values(raw: list[Any] | None, where: str) -> tuple[tuple[float, str], ...]:
    out = []
    for item in raw or []:
        if not isinstance(item, dict):
            raise MetadataError(f"{where}: 'values' holds {item!r}, not an object")
        value = _get(item, "value", _NUMBER, where)
        if value is None:
            raise MetadataError(f"{where}: an entry of 'values' has no 'value'")
        out.append((float(value), _get(item, "description", str, where) or ""))
    return tuple(out)


def _entry(item: Any, source: str, k: int) -> ParamMeta:
    if not isinstance(item, dict):
        raise MetadataError(f"{source}: parameters[{k}] is not an object")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise MetadataError(f"{source}: parameters[{k}] has no 'name'")
    where = f"{source}: {name}"

    def num(key: str) -> float | None:
        v = _get(item, key, _NUMBER, where)
        return None if v is None else float(v)

    return ParamMeta(
        name=name,
        short_desc=_get(item, "shortDesc", str, where) or "",
        long_desc=_get(item, "longDesc", str, where) or "",
        units=_get(item, "units", str, where) or "",
        default=num("default"),
        minimum=num("min"),
        maximum=num("max"),
        decimal_places=_get(item, "decimalPlaces", int, where),
        increment=num("increment"),
        type=_get(item, "type", str, where),
        reboot_required=bool(_get(item, "rebootRequired", bool, where)),
        read_only=bool(_get(item, "readOnly", bool, where)),
        group=_get(item, "group", str, where) or "",
        values=_values(_get(item, "values", list, where), where),
    )


def parse_parameters(data: bytes, source: str = "parameter metadata") -> dict[str, ParamMeta]:
    """The parameter file's entries by name, in file order."""
    doc = _document(data, source)
    items = doc.get("parameters")
    if not isinstance(items, list):
        raise MetadataError(f"{source}: no 'parameters' list")
    out: dict[str, ParamMeta] = {}
    for k, item in enumerate(items):
        meta = _entry(item, source, k)
        out[meta.name] = meta
    return out


def parameter_file_path(general: bytes, source: str = METADATA_GENERAL_PATH) -> str:
    """The MAVLink FTP path of the parameter file a general metadata file names."""
    doc = _document(general, source)
    types = doc.get("metadataTypes")
    if not isinstance(types, list):
        raise MetadataError(f"{source}: no 'metadataTypes' list")
    for item in types:
        if isinstance(item, dict) and item.get("type") == COMP_METADATA_TYPE_PARAMETER:
            uri = item.get("uri")
            if not isinstance(uri, str) or not uri.startswith(MFTP):
                raise MetadataError(f"{source}: the parameter file is not on the vehicle: {uri!r}")
            return _mftp_path(uri)
    raise MetadataError(f"{source}: no parameter metadata (type {COMP_METADATA_TYPE_PARAMETER})")


def _mftp_path(uri: str) -> str:
    """``mftp://[;comp=N]/path`` -> ``/path`` (MAVLink FTP URL scheme; the component is the
    one asked, so a ``;comp=`` part is dropped)."""
    rest = uri[len(MFTP) :]
    if rest.startswith(";comp="):
        rest = rest[rest.index("/") :] if "/" in rest else ""
    if not rest.startswith("/"):
        rest = "/" + rest
    return rest


def fetch(read: Callable[[str], bytes]) -> dict[str, ParamMeta]:
    """Read the general file at its well-known path, then the parameter file it names;
    ``read(path)`` returns a file of the flight computer (by MAVLink FTP)."""
    path = parameter_file_path(read(METADATA_GENERAL_PATH))
    return parse_parameters(read(path), path)


def load_path(path: Path) -> dict[str, ParamMeta]:
    """A parameter metadata file on disk."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read parameter metadata {path}: {exc.strerror}") from exc
    return parse_parameters(data, str(path))
