"""How much of the event loop the TUI's live Flight screen costs (prints one JSON object).

The app runs headless (Textual's test driver) against a fake backend whose telemetry ring a
thread fills at 100 Hz, as the link's reader thread does with B2_CONTROL. Measured per
terminal size: the time of one :meth:`FlightPane.draw` (read the ring, rebuild three plots),
of rendering one plot (the braille raster and its text), of one full screen update (with the
test driver's own overhead), the redraw rate achieved with the 15 Hz timer, and how far the
plotted data lags the newest sample when a redraw finishes (in samples).

Run: ``python bench/tui_bench.py``.
"""

from __future__ import annotations

import asyncio
import json
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from groundstation.tui.app import make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.model import ConnectionStatus
from groundstation.tui.widgets.plot import BraillePlot
from tests.tui.fakes import FakeBackend, flight_samples

DURATION_S = 4.0


def feeder(backend: FakeBackend, stop: threading.Event) -> None:
    """Append samples at 100 Hz on the host clock (the reader thread's rate)."""
    pool = flight_samples(2000)
    k = 0
    t0 = time.monotonic()
    while not stop.is_set():
        backend.telemetry.append(pool[k % len(pool)])
        k += 1
        delay = t0 + k / 100.0 - time.monotonic()
        if delay > 0:
            stop.wait(delay)


async def measure(size: tuple[int, int]) -> dict[str, float]:
    backend = FakeBackend(ConnectionStatus(port="/dev/pts/7", link="connected"), samples=1500)
    app = make_app(TuiConfig(plan_dir=Path("."), autoconnect=False), backend)
    draws: list[float] = []
    renders: list[float] = []
    lags: list[int] = []
    render = BraillePlot.render

    def timed_render(self: BraillePlot) -> object:
        start = time.perf_counter()
        out = render(self)
        renders.append(time.perf_counter() - start)
        return out

    BraillePlot.render = timed_render  # type: ignore[method-assign,assignment]
    async with app.run_test(size=size) as pilot:
        await pilot.press("f5")
        await pilot.pause(0.2)
        pane = app.flight_pane
        original = pane.draw

        def timed() -> None:
            start = time.perf_counter()
            original()
            draws.append(time.perf_counter() - start)
            lags.append(backend.telemetry.seq - pane.drawn_seq)

        pane.draw = timed  # type: ignore[method-assign]
        stop = threading.Event()
        thread = threading.Thread(target=feeder, args=(backend, stop), daemon=True)
        count0 = app.refresh_count
        thread.start()
        start = time.monotonic()
        await pilot.pause(DURATION_S)
        elapsed = time.monotonic() - start
        stop.set()
        thread.join()
        ticks = app.refresh_count - count0
        frame_start = time.perf_counter()
        for _ in range(20):
            app.screen.refresh()
            await pilot.pause()
        frame = (time.perf_counter() - frame_start) / 20
    BraillePlot.render = render  # type: ignore[method-assign]
    return {
        "plot_render_ms_median": 1e3 * statistics.median(renders),
        "plot_render_ms_max": 1e3 * max(renders),
        "draw_ms_median": 1e3 * statistics.median(draws),
        "draw_ms_max": 1e3 * max(draws),
        "screen_update_ms": 1e3 * frame,
        "redraw_hz": ticks / elapsed,
        "lag_samples_max": float(max(lags)),
    }


def main() -> None:
    out: dict[str, object] = {"telemetry_hz": 100, "timer_hz": TuiConfig().refresh_hz}
    for size in ((80, 24), (120, 40), (200, 60)):
        out[f"{size[0]}x{size[1]}"] = asyncio.run(measure(size))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
