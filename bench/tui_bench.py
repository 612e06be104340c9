"""What the TUI's live screens cost (prints one JSON object).

The app runs headless (Textual's test driver) against a fake backend whose telemetry ring a
thread fills at 100 Hz, as the link's reader thread does with B2_CONTROL (and B2_LATERAL at
10 Hz), while a STATUSTEXT arrives every 0.5 s (so the message log and its pane change).
Measured per case (screen, terminal size, log pane shown or not) over ``--seconds``:

* ``redraw_hz``: the app's refresh timer ticks per second (goal >= 15 at 120x40 with the log
  pane open): each tick redraws the bar and the shown screen from the newest samples;
* ``cpu_share``: the process's CPU time (every thread: the event loop, the feeder) over the
  wall time, as a fraction of one core (the issue saw 0.55 on the Flight screen, 0.07 on
  Parameters, on a loaded machine);
* for the Flight screen: one :meth:`FlightPane.draw` (read the rings, rebuild the plots),
  one plot's render, and how far the plotted data lags the newest sample (in samples).

The load average is printed with the figures: on a shared machine they move with it.

Run: ``python bench/tui_bench.py [--seconds 4]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from groundstation.tui.app import make_app
from groundstation.tui.config import TuiConfig
from groundstation.tui.messages import BackendEvent
from groundstation.tui.model import LateralSample, StatusTextEvent
from groundstation.tui.widgets.plot import BraillePlot
from tests.tui.fakes import FakeBackend, flight_samples
from tests.tui.test_snapshots import STATUS

CASES = (
    ("flight", (80, 24), False),
    ("flight", (120, 40), False),
    ("flight", (120, 40), True),
    ("flight", (200, 60), True),
    ("params", (120, 40), True),
    ("messages", (120, 40), False),
)
TABS = {"flight": "f5", "params": "f4", "messages": "f7"}


def feeder(backend: FakeBackend, stop: threading.Event) -> None:
    """Append B2_CONTROL at 100 Hz and B2_LATERAL at 10 Hz on the host clock."""
    pool = flight_samples(2000)
    k = 0
    t0 = time.monotonic()
    while not stop.is_set():
        s = pool[k % len(pool)]
        backend.telemetry.append(s)
        if k % 10 == 0:
            roll = 0.3 * math.sin(s.t)
            backend.lateral.append(LateralSample(s.t, roll, roll, 0.1 * s.t, 0.1 * s.t, True))
        k += 1
        delay = t0 + k / 100.0 - time.monotonic()
        if delay > 0:
            stop.wait(delay)


async def measure(screen: str, size: tuple[int, int], log_pane: bool, seconds: float) -> dict:
    backend = FakeBackend(STATUS, samples=1500)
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
    try:
        async with app.run_test(size=size) as pilot:
            await pilot.press(TABS[screen])
            if screen == "params":
                await pilot.press("ctrl+f")
            if log_pane:
                await pilot.press("ctrl+l")
            await pilot.pause(0.5)
            pane = app.flight_pane
            original = pane.draw

            def timed(status: object = None) -> None:
                start = time.perf_counter()
                original(status)  # type: ignore[arg-type]
                draws.append(time.perf_counter() - start)
                lags.append(backend.telemetry.seq - pane.drawn_seq)

            pane.draw = timed  # type: ignore[method-assign,assignment]
            stop = threading.Event()
            thread = threading.Thread(target=feeder, args=(backend, stop), daemon=True)
            count0 = app.refresh_count
            renders.clear()
            thread.start()
            wall0, cpu0 = time.monotonic(), time.process_time()
            n_text = 0
            while time.monotonic() - wall0 < seconds:
                app.post_message(BackendEvent(StatusTextEvent(6, f"status text {n_text}")))
                n_text += 1
                await pilot.pause(0.5)
            wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
            stop.set()
            thread.join()
            ticks = app.refresh_count - count0
    finally:
        BraillePlot.render = render  # type: ignore[method-assign]
    out: dict[str, float] = {"redraw_hz": ticks / wall, "cpu_share": cpu / wall}
    if screen == "flight" and draws:
        out |= {
            "draw_ms_median": 1e3 * statistics.median(draws),
            "draw_ms_max": 1e3 * max(draws),
            "plot_render_ms_median": 1e3 * statistics.median(renders),
            "lag_samples_max": float(max(lags)),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args()
    out: dict[str, object] = {
        "telemetry_hz": 100,
        "timer_hz": TuiConfig().refresh_hz,
        "load_average": os.getloadavg(),
        "cores": os.cpu_count(),
    }
    for screen, size, log_pane in CASES:
        key = f"{screen}-{size[0]}x{size[1]}{'-logpane' if log_pane else ''}"
        out[key] = asyncio.run(measure(screen, size, log_pane, args.seconds))
    out["load_average_after"] = os.getloadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
