"""Pitch and altitude flown against the reference, like Fig. 6 of the paper.

Blue: the reference (from the ``.b2r`` when given, else the ``pitch_ref``/``alt_ref`` the
flight computer logged). Red: the flight; with several flights (several logs, or a log of
several flights), the red line is their mean and the shading spans their minimum and maximum.
Time is time since each flight's launch trigger (B2_CONTROL ``t_ref_ms``); the ticks in
FLYING are used, each flight on its own (:mod:`groundstation.telemetry.flights`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # Agg canvas; no pyplot, no GUI backend

from groundstation.errors import B2Error, InputError, OutputError
from groundstation.fileio import atomic_path, check_output, read_input, shown
from groundstation.telemetry.flights import split_flights
from protocols import b2r
from protocols.errors import ReferenceFormatError

#: Figure formats by file suffix (what Agg and its siblings write without a GUI).
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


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


def load_flights(path: str | Path) -> list[FlightTrace]:
    """Every flight of the log (:func:`groundstation.telemetry.flights.split_flights`), each on
    its own time since its trigger: two flights are two traces, never one merged sawtooth."""
    flights = [
        FlightTrace(f.t, f.pitch, f.alt, f.pitch_ref, f.alt_ref)
        for f in split_flights(path)
        if f.t.size
    ]
    if not flights:
        raise NoFlightDataError(
            f"{shown(path)} has no B2_CONTROL after a launch trigger: was the flight recorded?"
        )
    return flights


def load_flight(path: str | Path) -> FlightTrace:
    """The log's first flight (:func:`load_flights` for all of them)."""
    return load_flights(path)[0]


def load_reference(path: str | Path) -> ReferenceTrace:
    """Pitch and altitude of a ``.b2r`` (InputError naming the file if it has neither)."""
    name = f"reference {shown(path)}"
    try:
        table = b2r.decode(read_input(path, what="reference"))
    except ReferenceFormatError as exc:
        raise InputError(f"{name} is not a valid .b2r: {exc}") from None
    names = [c.name for c in table.channels]
    missing = [c for c in ("pitch", "alt") if c not in names]
    if missing:
        raise InputError(
            f"{name} has no {' or '.join(missing)} channel to plot (it has {', '.join(names)})"
        )
    if "time" in names:
        t = np.asarray(table.column("time"))
    else:
        t = np.arange(table.n_samples) * table.sample_period_us / 1e6
    return ReferenceTrace(t, np.asarray(table.column("pitch")), np.asarray(table.column("alt")))


def check_figure(
    out: str | Path, *, force: bool = False, inputs: Sequence[str | Path] = ()
) -> Path:
    """Check a figure's output name before any work: a known suffix, and the output policy
    of :func:`groundstation.fileio.check_output` (OutputError otherwise)."""
    target = check_output(out, force=force, inputs=inputs, what="figure")
    if target.suffix.lower() not in FORMATS:
        raise OutputError(
            f"figure {shown(target)}: name it with one of {', '.join(FORMATS)} "
            "(the suffix chooses the format)"
        )
    return target


def plot_flights(
    logs: Sequence[str | Path],
    out: str | Path,
    *,
    reference: str | Path | None = None,
    force: bool = False,
) -> Path:
    """Write the figure to ``out`` (PNG, PDF or SVG by suffix), atomically; an existing
    ``out`` is replaced only with ``force``, and never when it is one of the inputs."""
    inputs = [*logs, *([] if reference is None else [reference])]
    target = check_figure(out, force=force, inputs=inputs)
    flights = [f for p in logs for f in load_flights(p)]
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
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=120, format=FORMATS[target.suffix.lower()])
    return target
