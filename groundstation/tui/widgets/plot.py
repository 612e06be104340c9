"""A small line plot drawn with braille characters (2 x 4 dots per terminal cell).

:func:`raster` is the pure part (series in, cells out) and is tested on its own; the
:class:`BraillePlot` widget adds a title with a legend, y-axis labels and the x range, and
redraws only when :meth:`BraillePlot.set_series` gives it new data. Drawing 1000 points into
an 80 x 10 cell canvas takes well under a millisecond, so refreshing at 10-20 Hz is cheap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rich.text import Span, Text
from textual.widget import Widget

BRAILLE_BASE = 0x2800
# Dot bit for (column 0..1, row 0..3) inside a cell, per the Unicode braille layout.
_DOT = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))
LABEL_WIDTH = 7
#: Every reference line is drawn in this colour, every measured one in a colour of its own:
#: the two never look alike (the old grey reference was hard to see on a dark terminal).
REF_COLOR = "orange1"
MEAS_COLOR = "cyan"


@dataclass(frozen=True)
class Series:
    name: str
    x: Sequence[float]
    y: Sequence[float]
    color: str = "white"


@dataclass(frozen=True)
class Cell:
    char: str
    color: str | None


def _finite_range(values: Sequence[float]) -> tuple[float, float] | None:
    good = [v for v in values if math.isfinite(v)]
    if not good:
        return None
    return min(good), max(good)


def data_range(series: Sequence[Series], axis: str) -> tuple[float, float]:
    """The finite min/max over all series along ``"x"`` or ``"y"``, widened when flat."""
    lo, hi = math.inf, -math.inf
    for s in series:
        r = _finite_range(s.x if axis == "x" else s.y)
        if r is not None:
            lo, hi = min(lo, r[0]), max(hi, r[1])
    if lo > hi:
        return 0.0, 1.0
    if hi - lo < 1e-12:
        pad = max(abs(lo) * 0.1, 1e-3)
        return lo - pad, hi + pad
    return lo, hi


def _line(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Integer points from (x0, y0) to (x1, y1) inclusive (Bresenham)."""
    points = []
    dx, dy = abs(x1 - x0), -abs(y1 - y0)
    sx, sy = (1 if x0 < x1 else -1), (1 if y0 < y1 else -1)
    err = dx + dy
    while True:
        points.append((x0, y0))
        if x0 == x1 and y0 == y1:
            return points
        e2 = 2 * err
        if e2 >= dy:
            err += dy
            x0 += sx
        if e2 <= dx:
            err += dx
            y0 += sy


#: Dot weights by (dot row 0..3, dot column 0..1), for packing a pixel image into cells.
_WEIGHTS = np.array([[_DOT[c][r] for c in range(2)] for r in range(4)], dtype=np.int32)


def _series_pixels(
    s: Series, px_w: int, px_h: int, x_range: tuple[float, float], y_range: tuple[float, float]
) -> np.ndarray:
    """The dots ``s`` lights, as a boolean (px_h, px_w) image (row 0 at the top).

    Consecutive finite points are joined: a segment one dot column wide or less (dense data,
    the usual case at 100 Hz) fills the column between its ends, vectorised; a longer one is
    drawn with Bresenham (few: sparse data has few points). A point that is not finite breaks
    the line; points outside the ranges are clipped to the border."""
    image = np.zeros((px_h, px_w), dtype=bool)
    n = min(len(s.x), len(s.y))
    if n == 0:
        return image
    x_lo, x_hi = x_range
    y_lo, y_hi = y_range
    x_span = (x_hi - x_lo) or 1.0
    y_span = (y_hi - y_lo) or 1.0
    xs = np.asarray(s.x[:n], dtype=float)
    ys = np.asarray(s.y[:n], dtype=float)
    good = np.isfinite(xs) & np.isfinite(ys)
    with np.errstate(invalid="ignore"):
        px = np.clip(np.rint((xs - x_lo) / x_span * (px_w - 1)), 0, px_w - 1)
        py = np.clip(np.rint((y_hi - ys) / y_span * (px_h - 1)), 0, px_h - 1)
    px = np.where(good, px, 0).astype(np.int64)
    py = np.where(good, py, 0).astype(np.int64)
    image[py[good], px[good]] = True  # every point, joined or not
    joined = good[:-1] & good[1:]
    x0, x1, y0, y1 = px[:-1], px[1:], py[:-1], py[1:]
    dense = joined & (np.abs(x1 - x0) <= 1)
    # dense segments: each end's column from its end to the middle of the segment
    mid = (y0 + y1) // 2
    cols = np.concatenate([x0[dense], x1[dense]])
    lo = np.concatenate([np.minimum(y0, mid)[dense], np.minimum(y1, mid)[dense]])
    hi = np.concatenate([np.maximum(y0, mid)[dense], np.maximum(y1, mid)[dense]])
    if cols.size:
        fill = np.zeros((px_h + 1, px_w), dtype=np.int32)
        np.add.at(fill, (lo, cols), 1)
        np.add.at(fill, (hi + 1, cols), -1)
        image |= np.cumsum(fill, axis=0)[:px_h] > 0
    for i in np.flatnonzero(joined & ~dense):
        for qx, qy in _line(int(x0[i]), int(y0[i]), int(x1[i]), int(y1[i])):
            image[qy, qx] = True
    return image


def raster_arrays(
    series: Sequence[Series],
    width: int,
    height: int,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """``(bits, owner)``: each cell's braille dot bits and the index of the last series that
    touched it (-1: none), both (height, width)."""
    width, height = max(width, 1), max(height, 1)
    bits = np.zeros((height, width), dtype=np.int32)
    owner = np.full((height, width), -1, dtype=np.int32)
    for k, s in enumerate(series):
        image = _series_pixels(s, 2 * width, 4 * height, x_range, y_range)
        cell_bits = (image.reshape(height, 4, width, 2) * _WEIGHTS[None, :, None, :]).sum(
            axis=(1, 3)
        )
        bits |= cell_bits
        owner[cell_bits > 0] = k
    return bits, owner


def raster(
    series: Sequence[Series],
    width: int,
    height: int,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> list[list[Cell]]:
    """Draw ``series`` as connected lines into ``height`` rows of ``width`` braille cells.

    Row 0 is the top. A cell takes the colour of the last series that touched it. Points that
    are not finite break the line; points outside the ranges are clipped to the border.
    """
    bits, owner = raster_arrays(series, width, height, x_range, y_range)
    return [
        [
            Cell(chr(BRAILLE_BASE + b) if b else " ", series[o].color if o >= 0 else None)
            for b, o in zip(brow.tolist(), orow.tolist(), strict=True)
        ]
        for brow, orow in zip(bits, owner, strict=True)
    ]


def fmt(value: float) -> str:
    """A number in at most 6 characters, for axis labels and legends."""
    if not math.isfinite(value):
        return str(value)
    if abs(value) >= 1e5:
        return f"{value:.0e}"
    if abs(value) >= 100:
        return f"{value:.0f}"
    if abs(value) < 5e-4:
        return "0"
    return f"{value:.3g}"


def _label(value: float) -> str:
    text = fmt(value)
    return text.rjust(LABEL_WIDTH - 1)[: LABEL_WIDTH - 1] + "┤"


class BraillePlot(Widget):
    """A titled multi-series line plot. Give it data with :meth:`set_series`."""

    DEFAULT_CSS = """
    BraillePlot { height: 1fr; min-height: 5; }
    """

    def __init__(
        self,
        title: str,
        unit: str = "",
        *,
        y_range: tuple[float, float] | None = None,
        id: str | None = None,
        classes: str | None = None,
    ) -> None:
        super().__init__(id=id, classes=classes)
        self.title = title
        self.unit = unit
        self.fixed_y = y_range
        self.series: tuple[Series, ...] = ()
        self.x_range: tuple[float, float] | None = None

    def set_series(
        self, series: Sequence[Series], x_range: tuple[float, float] | None = None
    ) -> None:
        self.series = tuple(series)
        self.x_range = x_range
        self.refresh()

    def render(self) -> Text:
        width, height = self.size.width, self.size.height
        out = Text(no_wrap=True, overflow="crop")
        out.append(self.title, style="bold")
        if self.unit:
            out.append(f" [{self.unit}]", style="dim")
        for s in self.series:
            last = next((v for v in reversed(s.y) if math.isfinite(v)), math.nan)
            out.append("  ")
            out.append(f"━ {s.name} {fmt(last)}", style=s.color)
        out.truncate(max(width, 1))  # a long legend is cut, never wrapped onto the plot
        rows = height - 2
        cols = width - LABEL_WIDTH
        if rows < 1 or cols < 4:
            return out
        x_range = self.x_range or data_range(self.series, "x")
        y_range = self.fixed_y or data_range(self.series, "y")
        bits, owner = raster_arrays(self.series, cols, rows, x_range, y_range)
        colors = [s.color for s in self.series]
        y_mid = (y_range[0] + y_range[1]) / 2
        # one Text from a plain string and its spans (much cheaper than an append per cell);
        # a lit cell is a span of its own, so an SVG export places every braille glyph in its
        # own cell whatever the fallback font's width
        parts: list[str] = [out.plain]
        spans: list[Span] = list(out.spans)
        pos = len(out.plain)
        for r in range(rows):
            if r == 0:
                label = _label(y_range[1])
            elif r == rows - 1:
                label = _label(y_range[0])
            elif r == rows // 2 and rows > 2:
                label = _label(y_mid)
            else:
                label = " " * (LABEL_WIDTH - 1) + "│"
            parts.append("\n" + label)
            spans.append(Span(pos + 1, pos + 1 + len(label), "dim"))
            pos += 1 + len(label)
            orow = owner[r].tolist()
            row_chars = "".join(chr(BRAILLE_BASE + b) if b else " " for b in bits[r].tolist())
            parts.append(row_chars)
            for c in np.flatnonzero(bits[r]).tolist():
                spans.append(Span(pos + c, pos + c + 1, colors[orow[c]]))
            pos += len(row_chars)
        out = Text("".join(parts), spans=spans, no_wrap=True, overflow="crop")
        left = fmt(x_range[0])
        right = f"{fmt(x_range[1])} s"
        gap = max(cols - len(left) - len(right), 1)
        out.append("\n" + " " * LABEL_WIDTH + left + " " * gap + right, style="dim")
        return out
