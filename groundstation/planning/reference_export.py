"""A launch plan as the flight computer's reference table (``.b2r``) and a readable CSV.

The table is sampled at the 100 Hz control rate (``10_000`` us period) from the plan's own
Hermite-Simpson splines (:meth:`Result.state`), from ``t = 0`` to the last whole period
inside ``[0, t_f]``. Channels (all Q16.16, see :data:`protocols.b2r.KNOWN_CHANNELS`):
``time`` (s), ``pitch`` (rad, q_y), ``pitch_rate`` (rad/s), ``alt`` (m, p_z), ``climb``
(m/s), ``tail`` (rad, q_DV feed-forward) and ``throttle`` (1.0: full flapping during the
plan). ``ref_id`` is the CRC-32 of the quantized samples, so the same plan always gets the
same id. Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from groundstation.trajopt.result import Result
from protocols import b2r

PERIOD_US = 10_000
CHANNELS: tuple[tuple[str, str, str], ...] = (
    # (channel, state name or "", CSV header)
    ("time", "", "time_s"),
    ("pitch", "q_y", "pitch_rad"),
    ("pitch_rate", "dq_y", "pitch_rate_rads"),
    ("alt", "p_z", "alt_m"),
    ("climb", "dp_z", "climb_ms"),
    ("tail", "q_DV", "tail_rad"),
    ("throttle", "", "throttle"),
)


def _result(plan: object) -> Result:
    res = getattr(plan, "result", plan)
    if not isinstance(res, Result):
        raise TypeError(f"expected a LaunchPlan or a Result, got {type(plan).__name__}")
    return res


def reference_columns(plan: object, period_us: int = PERIOD_US) -> dict[str, np.ndarray]:
    """The reference channels as SI float columns sampled every ``period_us``."""
    r = _result(plan)
    dt = period_us / 1e6
    n = int(np.floor((r.tf - r.t0) / dt + 1e-9)) + 1
    t = r.t0 + dt * np.arange(n)
    x = np.atleast_2d(r.state(t))
    cols: dict[str, np.ndarray] = {}
    for name, state, _ in CHANNELS:
        if name == "time":
            cols[name] = t - r.t0
        elif name == "throttle":
            cols[name] = np.ones(n)
        else:
            cols[name] = x[:, r.state_names.index(state)]
    return cols


def reference_table(plan: object, period_us: int = PERIOD_US) -> b2r.ReferenceTable:
    cols = reference_columns(plan, period_us)
    return b2r.from_columns({k: v.tolist() for k, v in cols.items()}, period_us)


def reference_bytes(plan: object, period_us: int = PERIOD_US) -> bytes:
    """The encoded ``.b2r`` file of ``plan`` (a LaunchPlan or a Result)."""
    return b2r.encode(reference_table(plan, period_us))


def csv_text(plan: object, period_us: int = PERIOD_US) -> str:
    """The same samples as the ``.b2r`` (before quantization) as CSV with units in the header."""
    cols = reference_columns(plan, period_us)
    lines = [",".join(h for _, _, h in CHANNELS)]
    for k in range(cols["time"].size):
        lines.append(",".join(f"{cols[name][k]:.6f}" for name, _, _ in CHANNELS))
    return "\n".join(lines) + "\n"


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_reference(plan: object, path: str | Path) -> tuple[Path, Path]:
    """Write ``path`` (``.b2r``) and the CSV beside it (same name, ``.csv``); both encoded
    before either is written, each written atomically."""
    target = Path(path)
    csv_path = target.with_suffix(".csv")
    blob = reference_bytes(plan)
    text = csv_text(plan).encode()
    _atomic_write(target, blob)
    _atomic_write(csv_path, text)
    return target, csv_path
