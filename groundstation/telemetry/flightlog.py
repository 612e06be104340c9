"""The flight computer's on-board logs (``.b2l``, :mod:`protocols.flightlog`) on the ground.

:func:`read_flight_log` reads and decodes a downloaded log (a user's file: refused by name
when it is not one); :func:`flight_log_tables` lays it out as ``b2gs export`` writes a
``.tlog``, in SI units, three tables:

* ``FLIGHT_LOG``: one row per control tick, ``time_s`` (since the log's first record) and
  every record field by its name (``protocols.flightlog.FIELDS``), Q formats divided out
  (rad, rad/s, m/s^2, hPa, m, m/s; pulse widths in us), ``state_name`` beside ``state``;
* ``FLIGHT_LOG_HEADER``: one row, the header (vehicle, firmware, flight number, flights
  dropped before it, reference identity, board time of the first record, read counts);
* ``FLIGHT_LOG_PARAMS``: the parameters the flight flew with (name, MAV_PARAM_TYPE, value).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from groundstation.errors import InputError
from groundstation.fileio import read_input, shown
from protocols import flightlog as fl
from protocols.wire import FcState

#: Largest log read (the flight computer's whole log partition is 512 KiB).
MAX_LOG_BYTES = 16 * 1024 * 1024
_SKIP = {"reserved0", "reserved1", "crc32"}


def is_flight_log(data: bytes) -> bool:
    return data[: len(fl.MAGIC)] == fl.MAGIC


def decode_flight_log(data: bytes, source: str) -> fl.FlightLog:
    """Decode a log's bytes; an unreadable header is an :class:`InputError` naming it."""
    try:
        return fl.decode(data)
    except fl.FlightLogError as exc:
        raise InputError(f"{source}: {exc}") from None


def read_flight_log(path: str | Path) -> fl.FlightLog:
    """A ``.b2l`` file, decoded (whole records kept, cut or corrupt ones counted)."""
    data = read_input(path, what="flight log", max_bytes=MAX_LOG_BYTES)
    return decode_flight_log(data, f"flight log {shown(path)}")


def flight_log_tables(log: fl.FlightLog) -> dict[str, dict[str, list[Any]]]:
    """The three tables of the module doc, as columns."""
    rec = log.records
    rows: dict[str, list[Any]] = {"time_s": log.si("t_us").tolist()}
    for name, _, _ in fl.FIELDS:
        if name in _SKIP or name == "t_us":
            continue
        values = log.si(name) if fl.UNITS.get(name) not in (None, "us") else rec[name]
        rows[name] = [v.item() if hasattr(v, "item") else v for v in values]
        if name == "state":
            rows["state_name"] = [FcState.name_of(int(s)) for s in rec["state"]]
    h = log.header
    header: dict[str, list[Any]] = {
        "vehicle": [h.vehicle],
        "firmware": [h.firmware],
        "sw_version": [h.sw_version],
        "sysid": [h.sysid],
        "compid": [h.compid],
        "flight": [h.flight],
        "flights_dropped": [h.flights_dropped],
        "start_us": [h.start_us],
        "tick_us": [h.tick_us],
        "ref_identity": [h.ref_identity],
        "ref_samples": [h.ref_samples],
        "ref_period_us": [h.ref_period_us],
        "records": [len(log)],
        "bad_records": [log.bad_records],
        "trailing_bytes": [log.trailing_bytes],
    }
    params: dict[str, list[Any]] = {
        "name": [p.name for p in h.params],
        "param_type": [p.type for p in h.params],
        "value": [p.value for p in h.params],
    }
    return {"FLIGHT_LOG": rows, "FLIGHT_LOG_HEADER": header, "FLIGHT_LOG_PARAMS": params}


def describe_flight_log(log: fl.FlightLog) -> str:
    """One line (``b2gs logs download``, the TUI's Logs screen): duration, states,
    reference, what could not be read."""
    h = log.header
    t = log.si("t_us")
    states = sorted({FcState.name_of(int(s)) for s in log.records["state"]}) if len(log) else []
    text = (
        f"flight {h.flight} of {h.vehicle} ({h.firmware}): {len(log)} records, "
        f"{t[-1] + h.tick_us / 1e6 if len(log) else 0.0:.2f} s, {'/'.join(states) or 'empty'}, "
        f"reference 0x{h.ref_identity:08x}"
    )
    if log.bad_records or log.trailing_bytes:
        text += f"; {log.bad_records} corrupt records, {log.trailing_bytes} bytes cut"
    return text
