"""The campaign's table: one Parquet row per flight, written as parts, compacted at the end.

``DIR/flights.parquet``: inputs (the sweep point, the seed, the launch drawn from it, the
reference's identity), outcome (the flight computer's final state, how the flight ended and
why, success), trigger timing, tracking errors, actuator saturation, link health and cost.
``DIR/traces.parquet``: per flight that triggered, time since the trigger, true pitch and
altitude (float32), for Fig. 6 bands. Both keyed by ``key``, the hash of every input of the
flight (:class:`~groundstation.campaign.space.FlightSpec`).

While a campaign runs, rows arrive in ``DIR/parts/`` (each part written atomically, so a
campaign killed at any moment leaves whole parts); :func:`compact` merges the table and the
parts into new files (atomically), each key once, and only then removes the parts.
:func:`recorded` is the set of keys already in the table or its parts: what a rerun skips.
"""

from __future__ import annotations

import itertools
import os
import secrets
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from groundstation.fileio import atomic_path

FLIGHTS, TRACES, PARTS = "flights.parquet", "traces.parquet", "parts"

#: the fixed columns, in order (the sweep's fc.* / plant.* columns follow the inputs)
INPUTS: tuple[tuple[str, pa.DataType], ...] = (
    ("key", pa.string()),
    ("reference", pa.int64()),
    ("seed", pa.int64()),
    ("speed_ms", pa.float64()),
    ("angle_offset_deg", pa.float64()),
    ("throw_duration_s", pa.float64()),
    ("delay_s", pa.float64()),
)
RESULTS: tuple[tuple[str, pa.DataType], ...] = (
    ("launch_speed_ms", pa.float64()),  # as drawn around the nominal
    ("launch_angle_deg", pa.float64()),
    ("launch_throw_s", pa.float64()),
    ("launch_delay_s", pa.float64()),
    ("outcome", pa.string()),  # DONE, ABORT, ARMED, FLYING; REFUSED, FAILED
    ("end", pa.string()),  # landed, time limit, trigger never fired ("" when none)
    ("reason", pa.string()),  # the flight computer's last word, or the error
    ("success", pa.bool_()),  # DONE, and airborne to the reference's end
    ("trigger_s", pa.float64()),  # from the flight epoch; NaN: none
    ("release_s", pa.float64()),
    ("trigger_delay_s", pa.float64()),  # release - trigger
    ("landed_s", pa.float64()),
    ("window_s", pa.float64()),
    ("rms_pitch_deg", pa.float64()),
    ("max_pitch_deg", pa.float64()),
    ("rms_alt_m", pa.float64()),
    ("max_alt_m", pa.float64()),
    ("rms_pitch_avg_deg", pa.float64()),
    ("rms_alt_avg_m", pa.float64()),
    ("rms_roll_deg", pa.float64()),  # the banked turn's (NaN for a launch)
    ("rms_roll_avg_deg", pa.float64()),
    ("max_abs_roll_deg", pa.float64()),
    ("rms_yaw_deg", pa.float64()),
    ("final_yaw_deg", pa.float64()),
    ("final_yaw_ref_deg", pa.float64()),
    ("final_yaw_error_deg", pa.float64()),
    ("fc_faults", pa.int64()),  # B2_FAULT bits latched when the verdict reached the ground
    ("servo_end_stop_s", pa.float64()),
    ("servo_rate_limit_s", pa.float64()),
    ("throttle_max", pa.float64()),
    ("telemetry_frames", pa.int64()),
    ("telemetry_lost", pa.int64()),
    ("fc_tx_dropped", pa.int64()),
    ("sim_s", pa.float64()),
    ("wall_s", pa.float64()),  # the lockstep loop of the flight
    ("total_wall_s", pa.float64()),  # with its setup (reboot or start)
    ("cpu_s", pa.float64()),  # CPU of the worker thread and its b2fc over the flight
    ("attempts", pa.int64()),
    ("worker", pa.string()),  # host:pid
)
TRACE_COLUMNS: tuple[tuple[str, pa.DataType], ...] = (
    ("key", pa.string()),
    ("t", pa.list_(pa.float32())),  # s since the trigger
    ("pitch", pa.list_(pa.float32())),  # rad, true
    ("alt", pa.list_(pa.float32())),  # m above the barometer's zero
    # a banked turn's (null for a launch): true roll, yaw (rad), CoM position (m)
    ("roll", pa.list_(pa.float32())),
    ("yaw", pa.list_(pa.float32())),
    ("px", pa.list_(pa.float32())),
    ("py", pa.list_(pa.float32())),
    ("pz", pa.list_(pa.float32())),
)
LATERAL_TRACE = ("roll", "yaw", "px", "py", "pz")
#: columns that describe the run rather than the flight (they differ between executors and
#: between a kept and a fresh b2fc: link health, cost, who flew it)
RUN_COLUMNS = ("telemetry_frames", "telemetry_lost", "fc_tx_dropped", "wall_s",
               "total_wall_s", "cpu_s", "attempts", "worker")  # fmt: skip


@dataclass(frozen=True)
class Trace:
    """A flight from its trigger (``t`` = 0), float32; ``lateral`` (roll, yaw, px, py, pz)
    for a banked turn."""

    t: np.ndarray
    pitch: np.ndarray
    alt: np.ndarray
    lateral: dict[str, np.ndarray] | None = None

    def record(self, key: str) -> dict[str, Any]:
        rec: dict[str, Any] = {"key": key, "t": self.t, "pitch": self.pitch, "alt": self.alt}
        rec.update(self.lateral or {})
        return rec


@dataclass(frozen=True)
class Row:
    """One flight as the table holds it (``values``: column -> value; NaN/"" when none)."""

    values: dict[str, Any]
    trace: Trace | None = None

    @property
    def key(self) -> str:
        return str(self.values["key"])


def schema(params: Sequence[str]) -> pa.Schema:
    """The flights table's schema for the parameter columns ``params`` (``fc.X``, ...)."""
    return pa.schema([*INPUTS, *((p, pa.float64()) for p in params), *RESULTS])


@dataclass
class PartWriter:
    """Rows buffered and written to ``DIR/parts`` every ``every`` rows (and on flush)."""

    directory: Path
    params: Sequence[str]
    every: int = 64
    _rows: list[Row] = field(default_factory=list)
    _n: itertools.count[int] = field(default_factory=itertools.count)

    def add(self, row: Row) -> None:
        self._rows.append(row)
        if len(self._rows) >= self.every:
            self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        parts = self.directory / PARTS
        parts.mkdir(exist_ok=True)
        name = f"{os.getpid()}-{next(self._n):06d}-{secrets.token_hex(3)}"
        rows, self._rows = self._rows, []
        flights = pa.Table.from_pylist([r.values for r in rows], schema=schema(self.params))
        traces = [r.trace.record(r.key) for r in rows if r.trace is not None]
        # the traces first: a part's flights are only recorded once its traces are there
        if traces:
            _write(pa.Table.from_pylist(traces, schema=pa.schema(TRACE_COLUMNS)),
                   parts / f"traces-{name}.parquet")  # fmt: skip
        _write(flights, parts / f"flights-{name}.parquet")


def _write(table: pa.Table, path: Path) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def _read_all(directory: Path, stem: str) -> list[pa.Table]:
    main = directory / f"{stem}.parquet"
    files = [main] if main.exists() else []
    files += sorted((directory / PARTS).glob(f"{stem}-*.parquet"))
    return [pq.read_table(f) for f in files]


def recorded(directory: Path) -> set[str]:
    """Keys of the flights already in the table or its parts."""
    keys: set[str] = set()
    main = directory / FLIGHTS
    files = ([main] if main.exists() else []) + sorted((directory / PARTS).glob("flights-*"))
    for f in files:
        keys.update(pq.read_table(f, columns=["key"]).column("key").to_pylist())
    return keys


def _dedupe(table: pa.Table, order: Mapping[str, int]) -> pa.Table:
    """Each key once (the first), sorted by ``order`` (then by key)."""
    keys = table.column("key").to_pylist()
    first: dict[str, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    late = len(order)
    picked = sorted(first.items(), key=lambda kv: (order.get(kv[0], late), kv[0]))
    return table.take(pa.array([i for _, i in picked], type=pa.int64()))


def compact(directory: Path, order: Mapping[str, int] | None = None) -> pa.Table:
    """Merge ``flights.parquet``, ``traces.parquet`` and the parts into the two files (each
    key once, rows in ``order`` of keys), then remove the parts; returns the flights."""
    order = order or {}
    flights_parts = _read_all(directory, "flights")
    trace_parts = _read_all(directory, "traces")
    if not flights_parts:
        return pa.table({name: pa.array([], type=t) for name, t in INPUTS + RESULTS})
    flights = _dedupe(pa.concat_tables(flights_parts, promote_options="default"), order)
    _write(flights, directory / FLIGHTS)
    if trace_parts:
        traces = _dedupe(pa.concat_tables(trace_parts, promote_options="default"), order)
        _write(traces, directory / TRACES)
    for f in (directory / PARTS).glob("*.parquet"):
        f.unlink()
    return flights


def read_traces(directory: Path, keys: Iterable[str]) -> dict[str, Trace]:
    """The traces of ``keys`` (those that have one) from the compacted table."""
    path = directory / TRACES
    if not path.exists():
        return {}
    wanted = pa.array(sorted(set(keys)), type=pa.string())
    table = pq.read_table(path)
    table = table.filter(pc.is_in(table.column("key"), value_set=wanted))
    return {rec["key"]: _trace(rec) for rec in table.to_pylist()}


def _trace(rec: dict[str, Any]) -> Trace:
    def arr(name: str) -> np.ndarray:
        return np.asarray(rec[name], dtype=float)

    lateral = None
    if rec.get("roll") is not None:
        lateral = {name: arr(name) for name in LATERAL_TRACE}
    return Trace(arr("t"), arr("pitch"), arr("alt"), lateral)
