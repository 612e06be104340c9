"""The campaign's figures: maps over the sweep's two main axes, Fig. 6 bands for chosen points.

* :func:`maps`: success rate (the flight computer reached DONE with the vehicle airborne to
  the reference's end) and RMS pitch and altitude errors (median over the point's flights
  that triggered), one cell per grid point, each cell labelled; one main axis gives curves
  instead, none gives no map;
* :func:`bands`: the paper's Fig. 6 (planned, mean and min-max of the flown pitch and
  altitude) for each chosen point, from the traces table; Fig. 5 (the path in 3D, roll and
  yaw) for a banked turn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.campaign.space import LAUNCH_AXES, Axis, Sweep
from groundstation.campaign.table import Trace
from groundstation.fileio import atomic_path
from groundstation.hil.analysis import LateralTracking
from groundstation.hil.plots import figure6
from groundstation.hil.reference import Reference
from groundstation.hil.turn_plots import figure5


@dataclass(frozen=True)
class Flown:
    """A trace as Fig. 6 and Fig. 5 take a flight (time from the trigger, which is at 0)."""

    t: np.ndarray
    pitch: np.ndarray
    alt: np.ndarray
    roll: np.ndarray
    yaw: np.ndarray
    px: np.ndarray
    py: np.ndarray
    pz: np.ndarray
    lateral: LateralTracking | None
    trigger_s: float = 0.0

    @classmethod
    def of(cls, trace: Trace, row: dict[str, Any]) -> Flown:
        empty = np.zeros(0)
        lat = trace.lateral or {}
        tracked = None
        if trace.lateral is not None:
            tracked = LateralTracking(*(row[n] for n in _LATERAL_COLUMNS))
        return cls(
            t=trace.t, pitch=trace.pitch, alt=trace.alt, roll=lat.get("roll", empty),
            yaw=lat.get("yaw", empty), px=lat.get("px", empty), py=lat.get("py", empty),
            pz=lat.get("pz", empty), lateral=tracked,
        )  # fmt: skip


_LATERAL_COLUMNS = ("rms_roll_deg", "rms_roll_avg_deg", "max_abs_roll_deg", "rms_yaw_deg",
                    "final_yaw_deg", "final_yaw_ref_deg")  # fmt: skip


def _pyplot() -> Any:
    import matplotlib  # noqa: PLC0415 (plotting is optional at import time)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _grid(
    rows: list[dict[str, Any]], axes: Sequence[Axis]
) -> dict[tuple[float, ...], list[dict[str, Any]]]:
    cells: dict[tuple[float, ...], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault(tuple(_value(r, a.name) for a in axes), []).append(r)
    return cells


def _value(row: dict[str, Any], axis: str) -> float:
    return float(row[LAUNCH_AXES[axis][0]] if axis in LAUNCH_AXES else row[axis])


def _stats(cell: list[dict[str, Any]]) -> tuple[float, float, float]:
    """(success rate, median RMS pitch error deg, median RMS altitude error m)."""
    ok = sum(bool(r["success"]) for r in cell) / len(cell)
    pitch = [r["rms_pitch_deg"] for r in cell if _finite(r.get("rms_pitch_deg"))]
    alt = [r["rms_alt_m"] for r in cell if _finite(r.get("rms_alt_m"))]
    return (
        ok,
        float(np.median(pitch)) if pitch else math.nan,
        float(np.median(alt)) if alt else math.nan,
    )


def _finite(x: Any) -> bool:
    return x is not None and math.isfinite(x)


def maps(rows: list[dict[str, Any]], sweep: Sweep, path: str | Path) -> Path | None:
    """Success rate and RMS errors over the main axes into one figure; None without one."""
    axes = sweep.main_axes
    if not axes:
        return None
    plt = _pyplot()
    cells = _grid(rows, axes)
    titles = ("success rate", "RMS pitch error (deg, median)", "RMS altitude error (m, median)")
    fig, panels = plt.subplots(1, 3, figsize=(15, 4.4))
    n = sum(len(c) for c in cells.values())
    if len(axes) == 1:
        xs = list(axes[0].values)
        for k, ax in enumerate(panels):
            ys = [_stats(cells[(x,)])[k] if (x,) in cells else math.nan for x in xs]
            ax.plot(xs, ys, "o-", color="tab:red")
            ax.set_xlabel(axes[0].label)
            ax.set_title(titles[k])
            ax.grid(True, alpha=0.3)
        panels[0].set_ylim(-0.05, 1.05)
    else:
        xa, ya = axes
        grid = np.full((3, len(ya.values), len(xa.values)), math.nan)
        for (x, y), cell in cells.items():
            if x in xa.values and y in ya.values:
                grid[:, ya.values.index(y), xa.values.index(x)] = _stats(cell)
        for k, ax in enumerate(panels):
            cmap = "RdYlGn" if k == 0 else "viridis_r"
            vmin, vmax = (0.0, 1.0) if k == 0 else (None, None)
            im = ax.imshow(grid[k], origin="lower", aspect="auto", cmap=cmap, vmin=vmin,
                           vmax=vmax, extent=_extent(xa.values, ya.values))  # fmt: skip
            fig.colorbar(im, ax=ax, shrink=0.85)
            ax.set_xlabel(xa.label)
            ax.set_ylabel(ya.label)
            ax.set_title(titles[k])
            if grid[k].size <= 150:
                for (j, i), v in np.ndenumerate(grid[k]):
                    if math.isfinite(v):
                        text = f"{v:.0%}" if k == 0 else f"{v:.2g}"
                        ax.text(xa.values[i], ya.values[j], text, ha="center", va="center",
                                fontsize=7)  # fmt: skip
    fig.suptitle(f"{n} HIL launches, {sweep.runs} per point")
    fig.tight_layout()
    return _save(fig, plt, path)


def _extent(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float, float, float]:
    def half(v: Sequence[float]) -> float:
        return (v[1] - v[0]) / 2 if len(v) > 1 else 0.5

    return (xs[0] - half(xs), xs[-1] + half(xs), ys[0] - half(ys), ys[-1] + half(ys))


def bands(ref: Reference, flights: Sequence[tuple[Trace, dict[str, Any]]], path: str | Path,
          title: str) -> Path:  # fmt: skip
    """Fig. 6 (a launch) or Fig. 5 (a banked turn) for the flights of one point (their
    traces and rows)."""
    flown = [Flown.of(trace, row) for trace, row in flights]
    if ref.lateral:
        return figure5(ref, flown, path, title=title)
    return figure6(ref, flown, path, title=title)


def _save(fig: Any, plt: Any, path: str | Path) -> Path:
    out = Path(path)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
