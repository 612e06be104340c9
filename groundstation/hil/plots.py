"""Fig. 6 of the paper: planned against flown pitch and altitude.

The paper's Fig. 6 shows "the optimized trajectory from simulation" (blue), "the minimum and
maximum values of the experimental flight tests" (red shading) and "the mean of the tests"
(red line). Here the flights are HIL flights; time runs from the launch trigger (the time base
the flight computer follows the reference on), over the reference's duration. One flight is
drawn as a red line without a band.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from groundstation.hil.reference import Reference


class Flown(Protocol):
    """What Fig. 6 reads of a flight (a :class:`~groundstation.hil.flight_result.FlightResult`, or
    a campaign's trace): per-tick time, true pitch and altitude, and the trigger time."""

    @property
    def trigger_s(self) -> float | None: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def pitch(self) -> np.ndarray: ...
    @property
    def alt(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Band:
    """Flown trajectories resampled on the reference's time grid (time since trigger)."""

    t: np.ndarray
    pitch: np.ndarray  # (n_flights, n_samples), rad
    alt: np.ndarray  # (n_flights, n_samples), m

    @property
    def n(self) -> int:
        return int(self.pitch.shape[0])


def band(ref: Reference, flights: Sequence[Flown]) -> Band:
    """Flights whose trigger fired, resampled at the reference's samples."""
    t = ref.t
    rows_p, rows_a = [], []
    for f in flights:
        if f.trigger_s is None:
            continue
        tr = f.t - f.trigger_s
        end = tr[-1]
        p = np.interp(t, tr, f.pitch)
        a = np.interp(t, tr, f.alt)
        p[t > end] = np.nan  # landed before the reference's end: nothing flown there
        a[t > end] = np.nan
        rows_p.append(p)
        rows_a.append(a)
    if not rows_p:
        return Band(t=t, pitch=np.empty((0, t.size)), alt=np.empty((0, t.size)))
    pitch, alt = np.array(rows_p), np.array(rows_a)
    keep = ~np.all(np.isnan(pitch), axis=0)  # drop the tail no flight reached
    return Band(t=t[keep], pitch=pitch[:, keep], alt=alt[:, keep])


def figure6(
    ref: Reference, flights: Sequence[Flown], path: str | Path, *, title: str | None = None
) -> Path:
    """Draw planned vs flown pitch and altitude to ``path`` (PNG, or any matplotlib format)."""
    import matplotlib  # noqa: PLC0415 (plotting is optional at import time)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    b = band(ref, flights)
    fig, (ax_p, ax_a) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    ax_p.plot(ref.t, np.degrees(ref.pitch), color="tab:blue", lw=1.8, label="planned")
    ax_a.plot(ref.t, ref.alt, color="tab:blue", lw=1.8, label="planned")
    if b.n:
        for ax, rows, scale in ((ax_p, b.pitch, 180 / math.pi), (ax_a, b.alt, 1.0)):
            if b.n > 1:
                lo, hi = np.nanmin(rows, axis=0) * scale, np.nanmax(rows, axis=0) * scale
                ax.fill_between(
                    b.t,
                    lo,
                    hi,
                    color="tab:red",
                    alpha=0.25,
                    lw=0,
                    label=f"min-max of {b.n} HIL flights",
                )
                ax.plot(
                    b.t, np.nanmean(rows, axis=0) * scale, color="tab:red", lw=1.4, label="mean"
                )
            else:
                ax.plot(b.t, rows[0] * scale, color="tab:red", lw=1.4, label="HIL flight")
    ax_p.set_ylabel("pitch q_y (deg)")
    ax_a.set_ylabel("altitude (m, zero at the hand)")
    ax_a.set_xlabel("time since launch trigger (s)")
    for ax in (ax_p, ax_a):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    missing = len(flights) - b.n
    head = title or "Planned vs HIL-flown launch"
    if missing:
        head += f" ({missing} without trigger)"
    ax_p.set_title(head)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
