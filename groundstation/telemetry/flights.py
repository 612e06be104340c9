"""A recorded ``.tlog`` split into flights: each from the launch trigger to DONE or ABORT.

A log recorded for a whole session holds several flights; their samples must never be merged
(sorted by time since the trigger, two flights become one sawtooth). Frames are read in the
order they were recorded; a flight starts at the first B2_CONTROL in FLYING after one that was
not, and ends at the first B2_CONTROL (or B2_FC_STATUS) in DONE or ABORT after it, which is
its outcome. A log that ends while FLYING ends an ``unfinished`` flight. B2_LATERAL (the bank
loop, 10 Hz) of the same board times goes with the flight. Time is time since the trigger
(``t_ref_ms``, the flight computer's own); tracking errors are measured minus reference.

An on-board flight log (``.b2l``, recognized by its magic: :mod:`protocols.flightlog`) is
split the same way from its control-rate records: a flight is a run of FLYING ticks, its time
is time since the run's first tick, its outcome the state of the tick after the run, its
faults the records' latched faults. It logs no roll or yaw reference, so its flights have no
lateral trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from groundstation.link.b2_messages import B2Control, B2FcStatus, B2Lateral
from groundstation.telemetry.flightlog import is_flight_log, read_flight_log
from groundstation.telemetry.tlog import read_frames
from protocols.wire import FcState

OUTCOMES: dict[int, str] = {FcState.DONE: "DONE", FcState.ABORT: "ABORT"}
UNFINISHED = "unfinished"


@dataclass
class _Open:
    start_board_s: float
    t: list[float] = field(default_factory=list)
    pitch: list[float] = field(default_factory=list)
    pitch_ref: list[float] = field(default_factory=list)
    alt: list[float] = field(default_factory=list)
    alt_ref: list[float] = field(default_factory=list)
    t_lat: list[float] = field(default_factory=list)
    roll: list[float] = field(default_factory=list)
    roll_ref: list[float] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    yaw_ref: list[float] = field(default_factory=list)
    faults: int = 0


@dataclass(frozen=True)
class Flight:
    """One flight, SI units; ``t`` is time since the launch trigger."""

    index: int  # 1-based, in log order
    outcome: str  # "DONE", "ABORT" or "unfinished"
    start_board_s: float  # board time of the trigger
    duration_s: float  # trigger to the end state (to the last sample when unfinished)
    faults: int  # the latched faults B2_FC_STATUS reported during the flight (or 0)
    t: np.ndarray
    pitch: np.ndarray
    pitch_ref: np.ndarray
    alt: np.ndarray
    alt_ref: np.ndarray
    t_lat: np.ndarray
    roll: np.ndarray
    roll_ref: np.ndarray
    yaw: np.ndarray
    yaw_ref: np.ndarray

    @property
    def lateral(self) -> bool:
        return self.t_lat.size > 0

    @staticmethod
    def _rms_max(err: np.ndarray) -> tuple[float, float]:
        if err.size == 0:
            return math.nan, math.nan
        return float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))

    def pitch_error(self) -> tuple[float, float]:
        """RMS and largest absolute pitch error (rad)."""
        return self._rms_max(self.pitch - self.pitch_ref)

    def alt_error(self) -> tuple[float, float]:
        """RMS and largest absolute altitude error (m)."""
        return self._rms_max(self.alt - self.alt_ref)


def _close(f: _Open, index: int, outcome: str, end_board_s: float | None) -> Flight:
    arr = {k: np.asarray(getattr(f, k), dtype=float) for k in (
        "t", "pitch", "pitch_ref", "alt", "alt_ref", "t_lat", "roll", "roll_ref", "yaw",
        "yaw_ref")}  # fmt: skip
    last = f.t[-1] if f.t else 0.0
    duration = last if end_board_s is None else max(end_board_s - f.start_board_s, last)
    return Flight(index, outcome, f.start_board_s, duration, f.faults, **arr)


def _flight_log_flights(path: str | Path) -> list[Flight]:
    """The flights of an on-board ``.b2l`` (one per file as the flight computer writes it)."""
    log = read_flight_log(path)
    rec = log.records
    t = log.si("t_us")  # since the first record, board time log.header.start_us
    board0 = log.header.start_us / 1e6
    flying = rec["state"] == FcState.FLYING
    # the runs of FLYING ticks: [start, stop) index pairs
    edges = np.flatnonzero(np.diff(np.concatenate(([0], flying.astype(np.int8), [0]))))
    pitch, pitch_ref, alt, alt_ref = (log.si(k) for k in ("pitch", "pitch_ref", "alt", "alt_ref"))
    empty = np.zeros(0)
    flights: list[Flight] = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        after = int(rec["state"][stop]) if stop < len(rec) else None
        outcome = UNFINISHED if after is None else OUTCOMES.get(after, UNFINISHED)
        end = t[stop] if after is not None else t[stop - 1]
        flights.append(Flight(
            len(flights) + 1, outcome, board0 + float(t[start]), float(end - t[start]),
            int(np.bitwise_or.reduce(rec["faults"][start : stop + 1])),
            t[start:stop] - t[start], pitch[start:stop], pitch_ref[start:stop],
            alt[start:stop], alt_ref[start:stop],
            empty, empty, empty, empty, empty,
        ))  # fmt: skip
    return flights


def split_flights(path: str | Path) -> list[Flight]:
    """The flights of ``path`` in log order (an empty list for a log without a launch)."""
    try:
        with Path(path).open("rb") as f:
            head = f.read(4)
    except OSError:
        head = b""  # not readable: read_frames' InputError names the file and why
    if is_flight_log(head):
        return _flight_log_flights(path)
    flights: list[Flight] = []
    cur: _Open | None = None
    for _rec, frame in read_frames(path):
        m = frame.message
        if isinstance(m, B2Control):
            si = m.si
            if si.state == FcState.FLYING:
                if cur is None:
                    cur = _Open(si.time_boot_s - si.t_ref_s)
                cur.t.append(si.t_ref_s)
                cur.pitch.append(si.pitch_meas)
                cur.pitch_ref.append(si.pitch_ref)
                cur.alt.append(si.alt_meas)
                cur.alt_ref.append(si.alt_ref)
            elif cur is not None:
                outcome = OUTCOMES.get(si.state, UNFINISHED)  # IDLE, BOOT: it ended otherwise
                flights.append(_close(cur, len(flights) + 1, outcome, si.time_boot_s))
                cur = None
        elif isinstance(m, B2Lateral) and cur is not None:
            si_l = m.si
            cur.t_lat.append(si_l.time_boot_s - cur.start_board_s)
            cur.roll.append(si_l.roll_meas)
            cur.roll_ref.append(si_l.roll_ref)
            cur.yaw.append(si_l.yaw_meas)
            cur.yaw_ref.append(si_l.yaw_ref)
        elif isinstance(m, B2FcStatus) and cur is not None:
            cur.faults |= m.faults
            if m.state in OUTCOMES:
                end = m.time_boot_ms / 1000.0
                flights.append(_close(cur, len(flights) + 1, OUTCOMES[m.state], end))
                cur = None
    if cur is not None:
        flights.append(_close(cur, len(flights) + 1, UNFINISHED, None))
    return flights
