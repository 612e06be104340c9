"""Logs: the recorded ``.tlog`` files and the downloaded on-board logs (``.b2l``) and, for the
chosen one, its flights (launch trigger to
DONE or ABORT) with outcome, duration and tracking errors; plot one flight or overlay several
against the reference (each on its own time since its trigger); export to CSV / Parquet / MAT
and a PNG plot beside the log.

The flight computer's own flight logs (``/log``, listed by MAVLink FTP as ``b2gs logs list``
does) are listed while connected: on every new session and by ``r``; ``d`` (or Enter on one)
downloads the chosen one into the logs directory as ``NNNNNN.b2l``, asking before replacing a
file of that name; it then appears among the local logs. Disconnected, the list is empty and
says so (what a flight computer listed is never shown after its session).

Keys: Enter on a log lists its flights; in the flights, space marks flights to overlay (the
cursor's flight is plotted when none is marked); ``e`` exports, ``p`` writes the PNG (asking
before replacing an earlier one), ``r`` reloads, ``d`` downloads an on-board log. Sizes follow
the files while the tab is shown.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.coordinate import Coordinate
from textual.widgets import DataTable, Select, Static

from groundstation.tui.interface import Backend
from groundstation.tui.messages import DownloadProgressed
from groundstation.tui.model import FlightTrace, LogEntry
from groundstation.tui.onboard import OnboardDownload, OnboardLog
from groundstation.tui.screens.pane import Pane, describe
from groundstation.tui.widgets.plot import MEAS_COLOR, REF_COLOR, BraillePlot, Series
from protocols.wire import Fault, MavSeverity

FORMATS = (("CSV", "csv"), ("Parquet", "parquet"), ("MATLAB .mat", "mat"))
DEG = 180.0 / math.pi
SIZES_EVERY_S = 1.0
#: (label, key, width) of the flights table: pitch and altitude errors as RMS/largest.
FLIGHT_COLUMNS = (
    ("#", "n", 3),
    ("End", "outcome", 10),
    ("s", "dur", 5),
    ("pitch deg", "pitch", 9),
    ("alt m", "alt", 10),
    ("Faults", "faults", 12),
)
#: Colours of overlaid flights (the reference of the first is drawn in REF_COLOR).
OVERLAY = ("cyan", "green", "magenta", "yellow", "bright_blue", "bright_white")


def size_text(size: int) -> str:
    if size >= 1 << 20:
        return f"{size / (1 << 20):.1f} MiB"
    return f"{size / 1024:.1f} KiB"


def flight_row(f: FlightTrace) -> tuple[str, ...]:
    i = f.info
    faults = "" if not i.faults else Fault.describe(i.faults)
    return (
        str(i.index),
        i.outcome,
        f"{i.duration_s:.2f}",
        f"{i.pitch_rms_deg:.2f}/{i.pitch_max_deg:.1f}",
        f"{i.alt_rms_m:.3f}/{i.alt_max_m:.2f}",
        faults,
    )


class LogsPane(Pane):
    DEFAULT_CSS = """
    LogsPane #logs-top { height: 1; }
    LogsPane Select { width: 24; }
    LogsPane #logs-left { width: 46; }
    LogsPane #logs-table { height: 1fr; }
    LogsPane #flights-table { height: 1fr; }
    LogsPane #onboard-table { height: auto; max-height: 7; }
    LogsPane #logs-plots { width: 1fr; }
    LogsPane BraillePlot { min-height: 4; }
    LogsPane #plot-log-lat { display: none; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("e", "export", "Export"),
        Binding("p", "plot", "PNG"),
        Binding("r", "reload", "Reload"),
        Binding("d", "download", "Download"),
        Binding("space", "mark", "Mark", show=False),
    ]

    def __init__(self, backend: Backend) -> None:
        super().__init__(id="logs-pane")
        self.backend = backend
        self.entries: dict[str, LogEntry] = {}
        self.last_output: Path | None = None
        self.flights: list[FlightTrace] = []
        self.flights_of: Path | None = None
        self.marked: set[int] = set()
        self.plotted: tuple[int, ...] = ()
        self._sizes_at = 0.0
        #: the on-board logs the flight computer listed in this session (flight: log)
        self.onboard: dict[int, OnboardLog] = {}
        self.downloaded: OnboardDownload | None = None

    def compose(self) -> ComposeResult:
        yield Static("recorded flights (ctrl+r starts and stops the recorder)", id="logs-top")
        with Horizontal():
            with Vertical(id="logs-left"):
                yield Select(FORMATS, value="csv", allow_blank=False, id="log-format",
                             compact=True)  # fmt: skip
                logs: DataTable[str] = DataTable(id="logs-table", cursor_type="row",
                                                 zebra_stripes=True)  # fmt: skip
                logs.add_column("Log", key="name")
                logs.add_column("Size", key="size", width=9)
                yield logs
                flights: DataTable[str] = DataTable(id="flights-table", cursor_type="row",
                                                    zebra_stripes=True)  # fmt: skip
                for label, key, width in FLIGHT_COLUMNS:
                    flights.add_column(label, key=key, width=width)
                yield flights
                yield Static("", id="onboard-top")
                onboard: DataTable[str] = DataTable(id="onboard-table", cursor_type="row",
                                                    zebra_stripes=True)  # fmt: skip
                onboard.add_column("On board", key="flight", width=8)
                onboard.add_column("Size", key="size", width=9)
                onboard.add_column("File", key="path")
                yield onboard
            with Vertical(id="logs-plots"):
                yield BraillePlot("pitch", "deg", id="plot-log-pitch")
                yield BraillePlot("altitude", "m", id="plot-log-alt")
                yield BraillePlot("roll, yaw", "deg", id="plot-log-lat")
        yield Static("", id="logs-result", classes="result")

    def on_mount(self) -> None:
        self.reload()
        self.reset()

    def focus_first(self) -> None:
        self.query_one("#logs-table", DataTable).focus()

    def shown(self) -> None:
        self.reload()

    def tick(self) -> None:
        """Timer while the tab is shown: the sizes of the files as they grow."""
        now = time.monotonic()
        if now - self._sizes_at >= SIZES_EVERY_S and "List logs" not in self.busy:
            self._sizes_at = now
            self.background("List logs", self.backend.recordings)

    def reload(self) -> None:
        recording = self.backend.status().recording
        self.query_one("#logs-top", Static).update(
            f"recording to {recording}"
            if recording is not None
            else "recorded flights (ctrl+r starts and stops the recorder; Enter lists a log's "
            "flights)"
        )
        self.background("List logs", self.backend.recordings)

    def action_reload(self) -> None:
        self.reload()
        if self.backend.status().connected:
            self.list_onboard()
        if self.flights_of is not None:
            self.background("Flights", self._flights, self.flights_of)

    def selected(self) -> LogEntry | None:
        table = self.query_one("#logs-table", DataTable)
        if not self.entries or table.cursor_row < 0:
            self.report("no flight log selected (record one with ctrl+r)", MavSeverity.WARNING,
                        source="Logs")  # fmt: skip
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        return self.entries[str(key)]

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if event.data_table.id == "onboard-table":
            self.action_download()
        elif event.data_table.id == "logs-table":
            entry = self.selected()
            if entry is not None:
                self.query_one("#logs-result", Static).update(f"reading {entry.path.name}...")
                self.background("Flights", self._flights, entry.path)
        elif event.data_table.id == "flights-table":
            self.action_mark()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table.id == "flights-table" and not self.marked:
            self.plot_flights()

    def action_mark(self) -> None:
        table = self.query_one("#flights-table", DataTable)
        if not self.flights or table.cursor_row < 0:
            self.report("no flights listed: Enter on a log lists them", MavSeverity.WARNING,
                        source="Logs")  # fmt: skip
            return
        index = self.flights[table.cursor_row].info.index
        self.marked ^= {index}
        table.update_cell_at(
            Coordinate(table.cursor_row, 0), f"{index}{'+' if index in self.marked else ''}"
        )
        self.plot_flights()

    def plot_flights(self) -> None:
        """The marked flights overlaid, or the cursor's flight when none is marked."""
        table = self.query_one("#flights-table", DataTable)
        if not self.flights:
            return
        if self.marked:
            chosen = [f for f in self.flights if f.info.index in self.marked]
        else:
            row = min(max(table.cursor_row, 0), len(self.flights) - 1)
            chosen = [self.flights[row]]
        self.plotted = tuple(f.info.index for f in chosen)
        pitch: list[Series] = []
        alt: list[Series] = []
        lat: list[Series] = []
        first = chosen[0]
        pitch.append(Series("ref", first.t, [v * DEG for v in first.pitch_ref], REF_COLOR))
        alt.append(Series("ref", first.t, first.alt_ref, REF_COLOR))
        if first.t_lat:
            lat.append(Series("roll ref", first.t_lat, [v * DEG for v in first.roll_ref],
                              REF_COLOR))  # fmt: skip
            lat.append(Series("yaw ref", first.t_lat, [v * DEG for v in first.yaw_ref],
                              "dark_orange3"))  # fmt: skip
        for k, f in enumerate(chosen):
            color = OVERLAY[k % len(OVERLAY)] if len(chosen) > 1 else MEAS_COLOR
            name = f"#{f.info.index}"
            pitch.append(Series(name, f.t, [v * DEG for v in f.pitch], color))
            alt.append(Series(name, f.t, f.alt, color))
            if f.t_lat:
                lat.append(Series(f"roll{name}", f.t_lat, [v * DEG for v in f.roll], color))
                lat.append(Series(f"yaw{name}", f.t_lat, [v * DEG for v in f.yaw], color))
        end = max((f.t[-1] for f in chosen if f.t), default=1.0)
        x_range = (0.0, end)
        self.query_one("#plot-log-pitch", BraillePlot).set_series(pitch, x_range)
        self.query_one("#plot-log-alt", BraillePlot).set_series(alt, x_range)
        lat_plot = self.query_one("#plot-log-lat", BraillePlot)
        lat_plot.display = bool(lat)
        lat_plot.set_series(lat, x_range)

    def _target_then(self, target: Path, what: str, run: Any) -> None:
        if target.exists():
            self.reporter.confirm(
                f"{target} exists (an earlier {what}). Replace it?",
                lambda: run(True),
                yes="Replace",
            )
        else:
            run(False)

    def action_export(self) -> None:
        entry = self.selected()
        if entry is None:
            return
        fmt = str(self.query_one(Select).value)
        target = self.backend.export_target(entry.path, fmt)
        self._target_then(
            target,
            "export",
            lambda force: self.background("Export", self._export, entry.path, fmt, force),
        )

    def _flights(self, log: Path) -> tuple[Path, list[FlightTrace]]:
        return log, list(self.backend.flights(log))

    def _export(self, log: Path, fmt: str, force: bool) -> Path:
        return self.backend.export(log, fmt, force=force)

    def action_plot(self) -> None:
        entry = self.selected()
        if entry is None:
            return
        target = self.backend.plot_target(entry.path)
        self._target_then(
            target,
            "plot",
            lambda force: self.background("Plot", self._plot_png, entry.path, force),
        )

    def _plot_png(self, log: Path, force: bool) -> Path:
        return self.backend.plot(log, force=force)

    # ------------------------------------------------------------------ on-board logs
    def reset(self) -> None:
        """A new session: forget the previous flight computer's logs; list this one's."""
        self.onboard = {}
        self.query_one("#onboard-table", DataTable).clear()
        if self.backend.status().connected:
            self.list_onboard()
        else:
            self._onboard_top("on board: not connected (ctrl+o connects)")

    def _onboard_top(self, text: str) -> None:
        self.query_one("#onboard-top", Static).update(text)

    def list_onboard(self) -> None:
        self._onboard_top("on board: listing /log...")
        self.background("List on-board logs", self._list_onboard, self.backend.status().session)

    def _list_onboard(self, session: int) -> tuple[int, list[OnboardLog]]:
        return session, list(self.backend.onboard_logs())

    def _show_onboard(self, session: int, logs: list[OnboardLog]) -> None:
        status = self.backend.status()
        if session != status.session or not status.connected:
            return  # listed for a session that has ended: reset() has cleared the list
        table = self.query_one("#onboard-table", DataTable)
        cursor = table.cursor_row
        table.clear()
        self.onboard = {i.flight: i for i in logs}
        for i in logs:
            table.add_row(f"{i.flight:6d}", size_text(i.size), i.path, key=str(i.flight))
        if logs:
            table.move_cursor(row=min(max(cursor, 0), len(logs) - 1))
        total = size_text(sum(i.size for i in logs))
        self._onboard_top(
            f"on board: {len(logs)} log{'' if len(logs) == 1 else 's'}, {total}; d downloads"
            if logs
            else "on board: no flight log yet (fly first)"
        )

    def selected_onboard(self) -> OnboardLog | None:
        table = self.query_one("#onboard-table", DataTable)
        if not self.backend.status().connected:
            self.report("not connected: connect first (ctrl+o) to download a flight log",
                        MavSeverity.WARNING, source="Logs")  # fmt: skip
            return None
        if not self.onboard or table.cursor_row < 0:
            self.report("no on-board flight log listed (r lists the flight computer's /log)",
                        MavSeverity.WARNING, source="Logs")  # fmt: skip
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        return self.onboard[int(str(key))]

    def action_download(self) -> None:
        info = self.selected_onboard()
        if info is None:
            return
        if "Download" in self.busy:
            self.report("a download is running: wait for it", MavSeverity.WARNING,
                        source="Logs")  # fmt: skip
            return
        target = self.backend.onboard_log_target(info.flight)

        def run(force: bool) -> None:
            self.query_one("#logs-result", Static).update(
                f"downloading {info.path} ({size_text(info.size)}) to {target}..."
            )
            self.background("Download", self._download, info, force)

        self._target_then(target, f"download of flight {info.flight}", run)

    def _download(self, info: OnboardLog, force: bool) -> OnboardDownload:
        def progress(received: int, total: int) -> None:  # FTP thread: post only
            self.post_message(DownloadProgressed(info.flight, received, total))

        return self.backend.download_onboard_log(info.flight, progress, force=force)

    def on_download_progressed(self, message: DownloadProgressed) -> None:
        if "Download" not in self.busy:
            return  # a late progress message after the result
        total = max(message.total, 1)
        self.query_one("#logs-result", Static).update(
            f"downloading flight {message.flight}: {size_text(message.received)} of "
            f"{size_text(message.total)} ({100 * message.received // total} %)"
        )

    def _downloaded(self, done: OnboardDownload) -> None:
        self.downloaded = done
        self.query_one("#logs-result", Static).update(f"downloaded {done.target}: {done.summary}")
        self.report(
            f"downloaded {done.target}: {done.summary}; {done.size} bytes in "
            f"{done.elapsed_s:.2f} s (CRC32 0x{done.crc32:08x}, {done.retransmissions} re-sent)",
            source="Download",
        )
        self.reload()

    def worker_failed(self, name: str, error: BaseException) -> None:
        if name == "Download":
            self.query_one("#logs-result", Static).update(f"download failed: {describe(error)}")
        elif name == "List on-board logs":
            why = describe(error)
            self._onboard_top(f"on board: listing failed (r tries again): {why}")

    def worker_done(self, name: str, result: Any) -> None:
        if name == "List on-board logs":
            self._show_onboard(*result)
        elif name == "Download":
            self._downloaded(result)
        elif name == "List logs":
            self._show_logs(list(result))
        elif name == "Flights":
            self._show_flights(*result)
        elif name in ("Export", "Plot"):
            self.last_output = Path(result)
            self.query_one("#logs-result", Static).update(f"{name.lower()}: {result}")
            self.report(f"wrote {result}", source=name)

    def _show_logs(self, entries: list[LogEntry]) -> None:
        table = self.query_one("#logs-table", DataTable)
        new = {str(e.path): e for e in entries}
        if list(new) == list(self.entries):  # the same files: update the sizes in place
            for key, e in new.items():
                if e.size != self.entries[key].size:
                    table.update_cell(key, "size", size_text(e.size))
            self.entries = new
            return
        cursor = table.cursor_row
        table.clear()
        self.entries = new
        for key, entry in new.items():
            table.add_row(entry.path.name, size_text(entry.size), key=key)
        if entries:
            table.move_cursor(row=min(max(cursor, 0), len(entries) - 1))

    def _show_flights(self, log: Path, flights: list[FlightTrace]) -> None:
        self.flights = flights
        self.flights_of = log
        self.marked = set()
        table = self.query_one("#flights-table", DataTable)
        table.clear()
        for f in flights:
            table.add_row(*flight_row(f))
        name = log.name
        if not flights:
            self.query_one("#logs-result", Static).update(f"{name}: no flight (no launch trigger)")
            for plot in self.query(BraillePlot):
                plot.set_series([], None)
            return
        ends = ", ".join(f"#{f.info.index} {f.info.outcome}" for f in flights)
        self.query_one("#logs-result", Static).update(
            f"{name}: {len(flights)} flight(s): {ends}; space marks flights to overlay"
        )
        table.focus()
        table.move_cursor(row=len(flights) - 1)
        self.plot_flights()
