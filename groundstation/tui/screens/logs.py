"""Logs: the recorded flights (``.tlog``), export to CSV / Parquet / MAT and plot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Select, Static

from groundstation.tui.model import Backend, LogEntry
from groundstation.tui.screens.pane import Pane

FORMATS = (("CSV", "csv"), ("Parquet", "parquet"), ("MATLAB .mat", "mat"))


class LogsPane(Pane):
    DEFAULT_CSS = """
    LogsPane #logs-top { height: 1; }
    LogsPane Select { width: 24; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("e", "export", "Export"),
        Binding("p", "plot", "Plot"),
        Binding("r", "reload", "Reload"),
    ]

    def __init__(self, backend: Backend) -> None:
        super().__init__(id="logs-pane")
        self.backend = backend
        self.entries: dict[str, LogEntry] = {}
        self.last_output: Path | None = None

    def compose(self) -> ComposeResult:
        yield Static("recorded flights (ctrl+r starts and stops the recorder)", id="logs-top")
        yield Select(FORMATS, value="csv", allow_blank=False, id="log-format", compact=True)
        table: DataTable[str] = DataTable(id="logs-table", cursor_type="row", zebra_stripes=True)
        table.add_column("Flight log", key="name")
        table.add_column("Size", key="size", width=10)
        table.add_column("Note", key="note")
        yield table
        yield Static("", id="logs-result", classes="result")

    def on_mount(self) -> None:
        self.reload()

    def focus_first(self) -> None:
        self.query_one(DataTable).focus()

    def reload(self) -> None:
        recording = self.backend.status().recording
        self.query_one("#logs-top", Static).update(
            f"recording to {recording}"
            if recording is not None
            else "recorded flights (ctrl+r starts and stops the recorder)"
        )
        self.background("List logs", self.backend.recordings)

    def action_reload(self) -> None:
        self.reload()

    def selected(self) -> LogEntry | None:
        table = self.query_one(DataTable)
        if not self.entries or table.cursor_row < 0:
            self.notify("no flight log selected", severity="warning")
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        return self.entries[str(key)]

    def action_export(self) -> None:
        entry = self.selected()
        if entry is not None:
            fmt = str(self.query_one(Select).value)
            self.background("Export", self.backend.export, entry.path, fmt)

    def action_plot(self) -> None:
        entry = self.selected()
        if entry is not None:
            self.background("Plot", self.backend.plot, entry.path)

    def worker_done(self, name: str, result: Any) -> None:
        if name == "List logs":
            table = self.query_one(DataTable)
            table.clear()
            self.entries = {}
            for entry in result:
                key = str(entry.path)
                self.entries[key] = entry
                table.add_row(entry.path.name, f"{entry.size / 1024:.1f} KiB", entry.note, key=key)
        elif name in ("Export", "Plot"):
            self.last_output = Path(result)
            self.query_one("#logs-result", Static).update(f"{name.lower()}: {result}")
            self.notify(f"wrote {result}", title=name)
