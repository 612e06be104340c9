"""Parameter files as MAVProxy and QGroundControl write and read them.

* MAVProxy's ``.parm`` (``param save`` / ``param load`` / ``param diff``, pymavlink's
  ``mavparm``): one ``NAME VALUE`` per line; ``#`` starts a comment anywhere on a line; a comma
  may stand for the space; a value may be ``0x`` hexadecimal.
* QGroundControl's ``.params``: ``#`` comment lines (``# Onboard parameters for Vehicle 1``,
  ``# Vehicle-Id Component-Id Name Value Type``), then one tab-separated
  ``SYSID COMPID NAME VALUE TYPE`` per parameter, ``TYPE`` the ``MAV_PARAM_TYPE``.

The format is chosen by the suffix when writing (``.params``: QGroundControl's; else
MAVProxy's) and recognised by the content when reading, so a file from either tool loads
whatever its name. Values are written with 9 significant digits, enough for a REAL32 to read
back as the same float (MAVProxy's ``%f`` would round small gains to 6 decimals).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from groundstation.errors import InputError
from groundstation.fileio import check_output, read_input, shown, write_atomic
from protocols.wire import FC_COMPID, FC_SYSID

MAV_PARAM_TYPE_REAL32 = 9  # common.xml MAV_PARAM_TYPE: every parameter of b2fc is REAL32
QGC_HEADER = "# Vehicle-Id Component-Id Name Value Type"
MAX_BYTES = 1 << 20
NAME_MAX = 16  # PARAM_VALUE.param_id


def _number(text: str, where: str) -> float:
    try:
        value = int(text[2:], 16) if text.lower().startswith("0x") else float(text)
    except ValueError:
        raise InputError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {text!r} is not a finite number")
    return float(value)


def _name(text: str, where: str) -> str:
    if not 0 < len(text) <= NAME_MAX or not text.isascii() or not text.isprintable():
        raise InputError(f"{where}: {text!r} is not a parameter name (1-16 ASCII characters)")
    return text


def parse(text: str, source: str = "parameter file") -> dict[str, float]:
    """The values of a ``.parm`` or ``.params`` text (InputError naming the line if bad)."""
    out: dict[str, float] = {}
    qgc = QGC_HEADER.lower() in text.lower() or any(
        len(line.split("\t")) == 5 for line in text.splitlines() if not line.startswith("#")
    )
    for k, raw in enumerate(text.splitlines(), 1):
        where = f"{source} line {k}"
        if qgc:
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            fields = line.split("\t")
            if len(fields) != 5:
                raise InputError(f"{where}: expected SYSID COMPID NAME VALUE TYPE, got {raw!r}")
            out[_name(fields[2], where)] = _number(fields[3], where)
        else:
            line = raw.split("#")[0].strip().replace(",", " ")
            if not line:
                continue
            fields = line.split()
            if len(fields) != 2:
                raise InputError(f"{where}: expected NAME VALUE, got {raw!r}")
            out[_name(fields[0], where)] = _number(fields[1], where)
    return out


def read(path: Path) -> dict[str, float]:
    data = read_input(path, what="parameter file", max_bytes=MAX_BYTES)
    source = f"parameter file {shown(path)}"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{source} is not text (UTF-8)") from None
    values = parse(text, source)
    if not values:
        raise InputError(f"{source} holds no parameters")
    return values


def _value(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.9g}"


def format_parm(values: Mapping[str, float]) -> str:
    return "".join(f"{name:<16s} {_value(values[name])}\n" for name in sorted(values))


def format_params(
    values: Mapping[str, float], sysid: int = FC_SYSID, compid: int = FC_COMPID
) -> str:
    lines = [f"# Onboard parameters for Vehicle {sysid}", "#", QGC_HEADER]
    lines += [
        f"{sysid}\t{compid}\t{name}\t{_value(values[name])}\t{MAV_PARAM_TYPE_REAL32}"
        for name in sorted(values)
    ]
    return "\n".join(lines) + "\n"


def write(path: Path, values: Mapping[str, float], *, force: bool = False) -> Path:
    """Write ``values`` in the format ``path``'s suffix names; an existing file is replaced
    only with ``force`` (OutputError otherwise)."""
    target = check_output(path, force=force, what="parameter file")
    text = format_params(values) if target.suffix == ".params" else format_parm(values)
    return write_atomic(target, text)


def diff(
    ours: Mapping[str, float], theirs: Mapping[str, float]
) -> list[tuple[str, float | None, float | None]]:
    """``(name, ours, theirs)`` for every name whose values differ beyond REAL32 rounding
    and the 1e-6 a MAVProxy file's ``%f`` keeps (mavparm's own ``mindelta``), or that only
    one side has; sorted by name (``param diff``)."""
    out: list[tuple[str, float | None, float | None]] = []
    for name in sorted(set(ours) | set(theirs)):
        a, b = ours.get(name), theirs.get(name)
        if a is None or b is None or not math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6):
            out.append((name, a, b))
    return out
