"""Pitch and altitude flown against the reference, like Fig. 6 of the paper.

Blue: the reference (from the ``.b2r`` when given, else the ``pitch_ref``/``alt_ref`` the
flight computer logged). Red: the flight; with several logs, the red line is their mean
and the shading spans their minimum and maximum. Time is time since the launch trigger
(B2_CONTROL ``t_ref_ms``); only ticks in FLYING, DONE or ABORT after the trigger are used.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # Agg canvas; no pyplot, no GUI backend

from groundstation.errors import B2Error
from groundstation.link.messages import B2Control
from groundstation.telemetry.tlog import read_frames
from protocols import b2r

B2_FC_STATE_FLYING = 4


@dataclass(frozen=True)
class FlightTrace:
    """One flight's B2_CONTROL after the trigger, SI units."""

    t_s: np.ndarray
    pitch: np.ndarray
    alt: np.ndarray
    pitch_ref: np.ndarray
    alt_ref: np.ndarray


@dataclass(frozen=True)
class ReferenceTrace:
    t_s: np.ndarray
    pitch: np.ndarray
    alt: np.ndarray


class NoFlightDataError(B2Error, ValueError):
    """The log has no B2_CONTROL after a launch trigger."""


def load_flight(path: str | Path) -> FlightTrace:
    rows: list[tuple[float, float, float, float, float]] = []
    for _rec, frame in read_frames(path):
        m = frame.message
        if isinstance(m, B2Control) and m.state >= B2_FC_STATE_FLYING and m.t_ref_ms > 0:
            si = m.si
            rows.append((si.t_ref_s, si.pitch_meas, si.alt_meas, si.pitch_ref, si.alt_ref))
    if not rows:
        raise NoFlightDataError(
            f"{path} has no B2_CONTROL after a launch trigger: was the flight recorded?"
        )
    rows.sort()
    a = np.asarray(rows)
    return FlightTrace(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])


def load_reference(path: str | Path) -> ReferenceTrace:
    table = b2r.decode(Path(path).read_bytes())
    n = table.n_samples
    if "time" in {c.name for c in table.channels}:
        t = np.asarray(table.column("time"))
    else:
        t = np.arange(n) * table.sample_period_us / 1e6
    return ReferenceTrace(t, np.asarray(table.column("pitch")), np.asarray(table.column("alt")))


def plot_flights(
    logs: Sequence[str | Path],
    out: str | Path,
    *,
    reference: str | Path | None = None,
) -> Path:
    """Write the figure to ``out`` (PNG, PDF or SVG by suffix), atomically."""
    flights = [load_flight(p) for p in logs]
    if reference is not None:
        ref = load_reference(reference)
    else:
        f0 = flights[0]
        ref = ReferenceTrace(f0.t_s, f0.pitch_ref, f0.alt_ref)
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax_p, ax_z = fig.subplots(2, 1, sharex=True)
    ax_p.plot(ref.t_s, np.degrees(ref.pitch), color="tab:blue", label="reference")
    ax_z.plot(ref.t_s, ref.alt, color="tab:blue", label="reference")
    if len(flights) == 1:
        f = flights[0]
        ax_p.plot(f.t_s, np.degrees(f.pitch), color="tab:red", label="flight")
        ax_z.plot(f.t_s, f.alt, color="tab:red", label="flight")
    else:
        t_end = min(f.t_s[-1] for f in flights)
        grid = np.linspace(0.0, t_end, 400)
        pitch = np.array([np.interp(grid, f.t_s, np.degrees(f.pitch)) for f in flights])
        alt = np.array([np.interp(grid, f.t_s, f.alt) for f in flights])
        for ax, data in ((ax_p, pitch), (ax_z, alt)):
            ax.fill_between(
                grid,
                data.min(0),
                data.max(0),
                color="tab:red",
                alpha=0.25,
                label=f"min-max of {len(flights)} flights",
            )
            ax.plot(grid, data.mean(0), color="tab:red", label="mean")
    ax_p.set_ylabel("pitch (deg)")
    ax_z.set_ylabel("altitude (m)")
    ax_z.set_xlabel("time since launch trigger (s)")
    ax_p.legend(loc="best", fontsize="small")
    ax_p.grid(alpha=0.3)
    ax_z.grid(alpha=0.3)
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
