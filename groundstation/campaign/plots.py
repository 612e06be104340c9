"""The campaign's figures: maps over the sweep's two main axes, Fig. 6 bands for chosen points.

* :func:`maps`: success rate (the flight computer reached DONE with the vehicle airborne to
  the reference's end) and RMS pitch and altitude errors (median over the point's flights
  that triggered), one cell per grid point, each cell labelled; one main axis gives curves
  instead, none gives no map;
* :func:`bands`: the paper's Fig. 6 (planned, mean and min-max of the flown pitch and
  altitude) for each chosen point, from the traces table.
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
from groundstation.hil.plots import figure6
from groundstation.hil.reference import Reference


@dataclass(frozen=True)
class Flown:
    """A trace as Fig. 6 takes a flight (time from the trigger, which is at 0)."""

    t: np.ndarray
    pitch: np.ndarray
    alt: np.ndarray
    trigger_s: float = 0.0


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


def bands(ref: Reference, traces: Sequence[Trace], path: str | Path, title: str) -> Path:
    """Fig. 6 for the flights of one point (their traces)."""
    return figure6(ref, [Flown(tr.t, tr.pitch, tr.alt) for tr in traces], path, title=title)


def _save(fig: Any, plt: Any, path: str | Path) -> Path:
    out = Path(path)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip(".") or "png")
    plt.close(fig)
    return out
