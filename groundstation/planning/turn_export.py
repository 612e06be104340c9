"""A solved turn as files: the ``.b2r`` reference table, a CSV beside it, a Fig. 5-style plot,
and the JSON summary with the re-simulation check.

The table samples the plan's Hermite-Simpson cubic at 100 Hz (the flight computer's loop) from
the launch to the end of the turn, with the launch channels (``time, pitch, pitch_rate, alt,
climb, tail, throttle``) and the turn's (``roll, yaw, fold_r, fold_l, tail_rot``); angles in
radians, lengths in metres, all Q16.16 (:data:`protocols.b2r.KNOWN_CHANNELS`). Throttle is 1
(full throttle, as flown in the paper). Every file is written to a temporary name beside the
target and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.planning.pfl3d import STATE_NAMES
from groundstation.planning.turn import TurnPlan
from groundstation.trajopt.verify import Verification, verify
from protocols import b2r

SAMPLE_PERIOD_US = 10_000
CHANNELS: tuple[tuple[str, str], ...] = (
    ("time", ""),
    ("pitch", "q_y"),
    ("pitch_rate", "dq_y"),
    ("alt", "p_z"),
    ("climb", "dp_z"),
    ("tail", "q_DV"),
    ("throttle", ""),
    ("roll", "q_x"),
    ("yaw", "q_z"),
    ("fold_r", "q_FO_r"),
    ("fold_l", "q_FO_l"),
    ("tail_rot", "q_RO"),
)


def sample_columns(
    plan: TurnPlan, period_s: float = SAMPLE_PERIOD_US / 1e6
) -> dict[str, np.ndarray]:
    """The reference channels sampled every ``period_s`` from the launch to the end."""
    r = plan.result
    n = math.floor((r.tf - r.t0) / period_s + 1e-9) + 1
    t = r.t0 + period_s * np.arange(n)
    x = np.atleast_2d(r.state(t))
    cols: dict[str, np.ndarray] = {}
    for name, state in CHANNELS:
        if name == "time":
            cols[name] = t - r.t0
        elif name == "throttle":
            cols[name] = np.ones(n)
        else:
            cols[name] = x[:, STATE_NAMES.index(state)]
    return cols


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def reference_table(cols: Mapping[str, np.ndarray]) -> b2r.ReferenceTable:
    """Quantize the columns (the table's identity is its content's CRC, protocols.b2r)."""
    return b2r.from_columns({k: v.tolist() for k, v in cols.items()}, SAMPLE_PERIOD_US)


def write_reference(plan: TurnPlan, out: str | Path) -> tuple[Path, Path, b2r.ReferenceTable]:
    """Write ``out`` (.b2r) and ``out`` with suffix ``.csv``; returns both paths and the table."""
    target = Path(out)
    cols = sample_columns(plan)
    table = reference_table(cols)
    _atomic_write(target, b2r.encode(table))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(cols))
    for row in zip(*cols.values(), strict=True):
        writer.writerow([f"{v:.9g}" for v in row])
    csv_path = target.with_suffix(".csv")
    _atomic_write(csv_path, buf.getvalue().encode("ascii"))
    return target, csv_path, table


def plot_turn(plan: TurnPlan, out: str | Path) -> Path:
    """Fig. 5 of the paper: the CoM trajectory in 3D and its projection on the xy plane."""
    import matplotlib  # noqa: PLC0415 (only this function needs matplotlib)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    r = plan.result
    t = np.linspace(r.t0, r.tf, 800)
    x = np.atleast_2d(r.state(t))
    px, py, pz = (x[:, STATE_NAMES.index(n)] for n in ("p_x", "p_y", "p_z"))
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    floor = float(min(pz.min(), 0.0))
    ax.plot(px, py, np.full_like(pz, floor), color="0.6", label="xy projection")
    ax.plot(px, py, pz, color="tab:blue", label="body CoM")
    ax.scatter([px[0]], [py[0]], [pz[0]], color="tab:green", label="launch")
    ax.set_xlabel("p_x (m)")
    ax.set_ylabel("p_y (m, left)")
    ax.set_zlabel("p_z (m)")
    ax.set_title(
        f"banked turn: yaw {plan.yaw_deg:g} deg, roll0 {plan.roll0_deg:g} deg, "
        f"launch {plan.launch_pitch_deg:.1f} deg, {plan.duration_s:.2f} s"
    )
    ax.legend(loc="upper left")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    target = Path(out)
    _atomic_write(target, buf.getvalue())
    return target


def resimulate(plan: TurnPlan) -> Verification:
    """Re-simulate the plan with DOP853 (explicit dynamics, the plan's controls)."""
    return verify(plan.result, plan.problem, rtol=1e-8, atol=1e-9, samples=5)


def summary(plan: TurnPlan, check: Verification | None = None) -> dict[str, Any]:
    """The JSON summary (the launch's fields plus the turn's)."""
    r, f = plan.result, plan.feasibility
    x = r.x

    def col(name: str) -> np.ndarray:
        return np.asarray(x[:, STATE_NAMES.index(name)])

    out: dict[str, Any] = {
        "maneuver": "turn",
        "yaw_deg": plan.yaw_deg,
        "roll0_deg": plan.roll0_deg,
        "launch_pitch_deg": plan.launch_pitch_deg,
        "launch_speed_ms": plan.params.turn.launch_speed_ms,
        "duration_s": plan.duration_s,
        "final_yaw_deg": float(col("q_z")[-1] * 180 / math.pi),
        "max_roll_deg": float(np.max(np.abs(col("q_x"))) * 180 / math.pi),
        "min_fold_m": {"right": float(col("q_FO_r").min()), "left": float(col("q_FO_l").min())},
        "tail_rot_range_deg": [
            float(v * 180 / math.pi) for v in (col("q_RO").min(), col("q_RO").max())
        ],
        "final_position_m": [float(col(n)[-1]) for n in ("p_x", "p_y", "p_z")],
        "feasibility": f.to_dict(),
        "result": r.to_dict(),
    }
    if check is not None:
        out["resimulation"] = check.to_dict()
    return out
