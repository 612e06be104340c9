"""Fig. 5 of the paper, flown against planned: the banked turn's CoM path in 3D with its xy
projection, and roll and yaw against time.

The paper's Fig. 5 shows the planned body CoM trajectory (blue) and its projection on the xy
plane (gray). Here the HIL flights are drawn over it (red; several flights: each path, and the
min-max band and mean of roll and yaw). The planned path needs the plan's ``px``/``py``
channels, which the flight computer does not read (a table without them shows the flown paths
alone). Positions are the planner's frame from the release point: x forward, y left, z up.
Time runs from the launch trigger (the flight computer's time base).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from groundstation.fileio import atomic_path
from groundstation.hil.analysis import LateralTracking
from groundstation.hil.reference import Reference


class FlownTurn(Protocol):
    """What Fig. 5 reads of a flight (a :class:`~groundstation.hil.flight_result.FlightResult`, or
    a campaign's trace): per-tick time, CoM position, roll and yaw, the trigger time and the
    lateral tracking."""

    @property
    def trigger_s(self) -> float | None: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def px(self) -> np.ndarray: ...
    @property
    def py(self) -> np.ndarray: ...
    @property
    def pz(self) -> np.ndarray: ...
    @property
    def roll(self) -> np.ndarray: ...
    @property
    def yaw(self) -> np.ndarray: ...
    @property
    def lateral(self) -> LateralTracking | None: ...


def _resampled(ref: Reference, flights: Sequence[FlownTurn]) -> tuple[np.ndarray, np.ndarray]:
    """(roll, yaw) of the triggered flights on the reference's time grid, rad (NaN after a
    flight ended)."""
    rolls, yaws = [], []
    for f in flights:
        if f.trigger_s is None:
            continue
        tr = f.t - f.trigger_s
        r, y = np.interp(ref.t, tr, f.roll), np.interp(ref.t, tr, f.yaw)
        r[ref.t > tr[-1]] = y[ref.t > tr[-1]] = np.nan
        rolls.append(r)
        yaws.append(y)
    empty = np.empty((0, ref.t.size))
    return (np.array(rolls), np.array(yaws)) if rolls else (empty, empty)


def figure5(
    ref: Reference,
    flights: Sequence[FlownTurn],
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Draw the planned turn against the flown ones to ``path`` (PNG or any matplotlib
    format), written atomically."""
    import matplotlib  # noqa: PLC0415 (plotting is optional at import time)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    if ref.roll is None or ref.yaw is None:
        raise ValueError(f"{ref.path} is not a turn (no roll and yaw channels): use Fig. 6")
    fig = plt.figure(figsize=(11.0, 5.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    ax_r, ax_y = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1], sharex=None)
    triggered = [f for f in flights if f.trigger_s is not None]
    floor = min([0.0, float(np.min(ref.alt))] + [float(np.min(f.pz)) for f in triggered])
    if ref.px is not None and ref.py is not None:
        ax3.plot(ref.px, ref.py, ref.alt, color="tab:blue", lw=2.0, label="planned")
        ax3.plot(ref.px, ref.py, np.full(ref.t.size, floor), color="0.55", lw=1.2,
                 label="planned, xy projection")  # fmt: skip
    for k, f in enumerate(triggered):
        assert f.trigger_s is not None
        sel = (f.t >= f.trigger_s) & (f.t <= f.trigger_s + ref.duration_s)
        lab = "HIL flight" if len(triggered) == 1 else ("HIL flights" if k == 0 else None)
        ax3.plot(f.px[sel], f.py[sel], f.pz[sel], color="tab:red", lw=1.0, alpha=0.8, label=lab)
        ax3.plot(f.px[sel], f.py[sel], np.full(int(sel.sum()), floor), color="tab:red",
                 lw=0.6, alpha=0.35)  # fmt: skip
    ax3.set_xlabel("p_x (m)")
    ax3.set_ylabel("p_y (m, left)")
    ax3.set_zlabel("p_z (m)")
    ax3.legend(loc="upper left", fontsize=8)
    rolls, yaws = _resampled(ref, flights)
    for ax, planned, rows, name in ((ax_r, ref.roll, rolls, "roll q_x"),
                                    (ax_y, ref.yaw, yaws, "yaw q_z")):  # fmt: skip
        ax.plot(ref.t, np.degrees(planned), color="tab:blue", lw=1.8, label="planned")
        if len(rows) > 1:
            lo, hi = np.nanmin(rows, axis=0), np.nanmax(rows, axis=0)
            ax.fill_between(ref.t, np.degrees(lo), np.degrees(hi), color="tab:red", alpha=0.25,
                            lw=0, label=f"min-max of {len(rows)} HIL flights")  # fmt: skip
            ax.plot(ref.t, np.degrees(np.nanmean(rows, axis=0)), color="tab:red", lw=1.3,
                    label="mean")  # fmt: skip
        elif len(rows) == 1:
            ax.plot(ref.t, np.degrees(rows[0]), color="tab:red", lw=1.3, label="HIL flight")
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    ax_y.set_xlabel("time since launch trigger (s)")
    lat = [f.lateral for f in triggered if f.lateral is not None]
    head = title or "Planned vs HIL-flown banked turn"
    if lat:
        errs = [x.final_yaw_error_deg for x in lat if math.isfinite(x.final_yaw_error_deg)]
        if len(errs) == 1:
            head += f" (final yaw error {errs[0]:+.1f} deg)"
        elif errs:
            head += f" (final yaw error {min(errs):+.1f}..{max(errs):+.1f} deg)"
    fig.suptitle(head)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
