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
from rich.text import Text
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
    width, height = max(width, 1), max(height, 1)
    px_w, px_h = 2 * width, 4 * height
    bits = [[0] * width for _ in range(height)]
    colors: list[list[str | None]] = [[None] * width for _ in range(height)]
    x_lo, x_hi = x_range
    y_lo, y_hi = y_range
    x_span = (x_hi - x_lo) or 1.0
    y_span = (y_hi - y_lo) or 1.0

    for s in series:
        n = min(len(s.x), len(s.y))
        if n == 0:
            continue
        xs = np.asarray(s.x[:n], dtype=float)
        ys = np.asarray(s.y[:n], dtype=float)
        good = np.isfinite(xs) & np.isfinite(ys)
        px_all = np.clip(np.rint((xs - x_lo) / x_span * (px_w - 1)), 0, px_w - 1)
        py_all = np.clip(np.rint((y_hi - ys) / y_span * (px_h - 1)), 0, px_h - 1)
        px_list = np.where(good, px_all, -1).astype(int).tolist()
        py_list = np.where(good, py_all, -1).astype(int).tolist()
        prev: tuple[int, int] | None = None
        for px, py in zip(px_list, py_list, strict=True):
            if px < 0:  # not finite: the line breaks here
                prev = None
                continue
            if prev is not None and prev == (px, py):
                continue  # many samples per dot column: draw each dot once
            if prev is None or (abs(px - prev[0]) <= 1 and abs(py - prev[1]) <= 1):
                points = [(px, py)]
            else:
                points = _line(prev[0], prev[1], px, py)
            for qx, qy in points:
                row, col = qy // 4, qx // 2
                bits[row][col] |= _DOT[qx % 2][qy % 4]
                colors[row][col] = s.color
            prev = (px, py)
    return [
        [
            Cell(chr(BRAILLE_BASE + bits[r][c]) if bits[r][c] else " ", colors[r][c])
            for c in range(width)
        ]
        for r in range(height)
    ]


def _runs(row: list[Cell]) -> list[tuple[str, str | None]]:
    """Blank cells joined into one span each; a lit cell is a span of its own (so an SVG
    export places every braille glyph in its own cell whatever the fallback font's width)."""
    runs: list[tuple[str, str | None]] = []
    blanks = 0
    for cell in row:
        if cell.char == " ":
            blanks += 1
            continue
        if blanks:
            runs.append((" " * blanks, None))
            blanks = 0
        runs.append((cell.char, cell.color))
    if blanks:
        runs.append((" " * blanks, None))
    return runs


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
        cells = raster(self.series, cols, rows, x_range, y_range)
        y_mid = (y_range[0] + y_range[1]) / 2
        for r, row in enumerate(cells):
            out.append("\n")
            if r == 0:
                out.append(_label(y_range[1]), style="dim")
            elif r == rows - 1:
                out.append(_label(y_range[0]), style="dim")
            elif r == rows // 2 and rows > 2:
                out.append(_label(y_mid), style="dim")
            else:
                out.append(" " * (LABEL_WIDTH - 1) + "│", style="dim")
            for chars, color in _runs(row):
                out.append(chars, style=color or "")
        left = fmt(x_range[0])
        right = f"{fmt(x_range[1])} s"
        gap = max(cols - len(left) - len(right), 1)
        out.append("\n" + " " * LABEL_WIDTH + left + " " * gap + right, style="dim")
        return out
