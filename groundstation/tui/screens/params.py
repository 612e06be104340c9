"""Parameters, as QGroundControl shows them: the flight computer's values in engineering units
with their unit, default, range and description (its component metadata), changed values
marked, a search field, and files: save, load and compare in MAVProxy's ``.parm`` or
QGroundControl's ``.params`` (its dialogs: :mod:`groundstation.tui.screens.param_dialogs`).

The table only ever shows values this flight computer confirmed (its PARAM_VALUE): it is read
when the link comes up and emptied when the session ends (disconnect, reconnect, a fresh HIL
flight computer), and an edit shows the echoed value, so a refused value is visible as such.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Input, Static

from groundstation.tui import paramfile
from groundstation.tui.interface import Backend
from groundstation.tui.model import ParamRow
from groundstation.tui.screens.pane import Pane
from groundstation.tui.screens.param_dialogs import DiffScreen, EditParamScreen, PathScreen
from groundstation.tui.widgets.status_line import StatusLine
from protocols.wire import MavSeverity

CHANGED = "*"  # marks a value that differs from its default


def matches(row: ParamRow, query: str) -> bool:
    q = query.strip().lower()
    return not q or q in row.name.lower() or q in row.description.lower() or q in row.units


def detail(row: ParamRow) -> str:
    unit = f" {row.units}" if row.units else ""
    parts = [f"{row.name} = {row.formatted()}{unit}"]
    if row.default is not None:
        parts.append(f"default {row.format_value(row.default)}{unit}")
    if row.minimum is not None or row.maximum is not None:
        parts.append(f"range {row.range_text()}{unit}")
    if row.reboot_required:
        parts.append("takes effect after a reboot")
    text = ", ".join(parts)
    return f"{text}: {row.description}" if row.description else text


class ParamsPane(Pane):
    DEFAULT_CSS = """
    ParamsPane #params-search { width: 40; }
    ParamsPane #params-top { height: 1; }
    ParamsPane #param-detail { height: auto; max-height: 4; color: $text-muted; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("e", "edit", "Edit"),
        Binding("slash", "search", "Search"),
        Binding("s", "save", "Save"),
        Binding("o", "load", "Load"),
        Binding("d", "compare", "Compare"),
        Binding("ctrl+f", "fetch", "Fetch", priority=True),
    ]

    def __init__(self, backend: Backend, plan_dir: Path) -> None:
        super().__init__(id="params-pane")
        self.backend = backend
        self.plan_dir = plan_dir
        self.rows: dict[str, ParamRow] = {}
        self.set_this_session: list[str] = []
        self.last_file: Path = plan_dir / "b2fc.parm"
        self.diff_rows: list[tuple[str, float | None, float | None]] = []

    def compose(self) -> ComposeResult:
        yield StatusLine("no parameters from a flight computer yet", id="params-status")
        yield Input(placeholder="/ search name, unit or description", id="params-search",
                    compact=True)  # fmt: skip
        table: DataTable[str | Text] = DataTable(
            id="params-table", cursor_type="row", zebra_stripes=True
        )
        table.add_column("Name", key="name", width=17)
        table.add_column("Value", key="value", width=11)
        table.add_column("Unit", key="unit", width=7)
        table.add_column("Default", key="default", width=9)
        table.add_column("Range", key="range", width=16)
        table.add_column("Description", key="description")
        yield table
        yield Static("", id="param-detail", markup=False)

    def focus_first(self) -> None:
        self.query_one(DataTable).focus()

    # ------------------------------------------------------------------ table
    @property
    def status_line(self) -> StatusLine:
        return self.query_one("#params-status", StatusLine)

    def _summary(self) -> str:
        if not self.rows:
            return "no parameters from this flight computer yet (ctrl+f reads them)"
        changed = sum(r.changed for r in self.rows.values())
        metadata = any(r.default is not None or r.units for r in self.rows.values())
        meta = "" if metadata else "; no metadata from the flight computer (units, ranges)"
        return (
            f"{len(self.rows)} parameters as the flight computer confirmed them, "
            f"{changed} changed from default ({CHANGED}){meta}"
        )

    def _value_cell(self, row: ParamRow) -> Text:
        if row.changed:
            return Text(f"{row.formatted()}{CHANGED}", style="bold yellow")
        return Text(row.formatted())

    def show_rows(self, rows: list[ParamRow]) -> None:
        self.rows = {r.name: r for r in sorted(rows, key=lambda r: r.name)}
        self._fill()
        self.status_line.set_base(self._summary())

    def _fill(self) -> None:
        table = self.query_one(DataTable)
        query = self.query_one("#params-search", Input).value
        table.clear()
        for row in self.rows.values():
            if not matches(row, query):
                continue
            default = "" if row.default is None else row.format_value(row.default)
            table.add_row(
                row.name,
                self._value_cell(row),
                row.units,
                default,
                row.range_text(),
                row.description,
                key=row.name,
            )

    def confirmed(self, row: ParamRow) -> None:
        """A PARAM_VALUE arrived: show the confirmed value (with the metadata already known)."""
        old = self.rows.get(row.name)
        if old is not None:
            row = ParamRow(
                row.name,
                row.value,
                old.is_int,
                old.minimum,
                old.maximum,
                old.description,
                old.units,
                old.default,
                old.decimals,
                old.read_only,
                old.reboot_required,
            )
        self.rows[row.name] = row
        table = self.query_one(DataTable)
        if row.name in table.rows:
            table.update_cell(row.name, "value", self._value_cell(row))
        elif old is None:
            self.rows = dict(sorted(self.rows.items()))
            self._fill()
        self.status_line.set_base(self._summary())

    def reset(self) -> None:
        self.rows = {}
        self.set_this_session = []
        self._fill()
        self.status_line.clear_result()
        self.status_line.set_base(self._summary())

    def changed_this_session(self) -> list[str]:
        """Parameters set from this screen since the flight computer connected."""
        return list(dict.fromkeys(self.set_this_session))

    # ------------------------------------------------------------------ actions
    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "params-search":
            self._fill()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "params-search":
            self.query_one(DataTable).focus()

    def action_search(self) -> None:
        self.query_one("#params-search", Input).focus()

    def action_fetch(self) -> None:
        if "Fetch parameters" in self.busy:
            return
        self.status_line.say("reading the parameters from the flight computer...", lasting=True)
        self.background("Fetch parameters", self.backend.params)

    def selected(self) -> ParamRow | None:
        table = self.query_one(DataTable)
        if not self.rows:
            self.report("no parameters yet: ctrl+f reads them", MavSeverity.WARNING,
                        source="Parameters")  # fmt: skip
            return None
        if table.row_count == 0 or table.cursor_row < 0:
            self.report("no parameter matches the search", MavSeverity.WARNING,
                        source="Parameters")  # fmt: skip
            return None
        name = str(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)
        return self.rows[name]

    def action_edit(self) -> None:
        row = self.selected()
        if row is None:
            return
        if row.read_only:
            self.report(f"{row.name} is read-only", MavSeverity.WARNING, source="Parameters")
            return
        name = row.name

        def chosen(value: float | None) -> None:
            if value is not None:
                self.status_line.say(f"setting {name} = {value:g}...", lasting=True)
                self.background("Set parameter", self.backend.set_param, name, value)

        self.app.push_screen(EditParamScreen(row), chosen)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_edit()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        """The highlighted parameter in full below the table (the columns may be cut)."""
        row = self.rows.get(str(event.row_key.value)) if event.row_key is not None else None
        self.query_one("#param-detail", Static).update("" if row is None else detail(row))

    def _values(self) -> dict[str, float]:
        return {name: row.value for name, row in self.rows.items()}

    def action_save(self) -> None:
        if not self.rows:
            self.report("nothing to save: no parameters from the flight computer yet",
                        MavSeverity.WARNING, source="Parameters")  # fmt: skip
            return

        def chosen(path: Path | None) -> None:
            if path is None:
                return
            self.last_file = path
            values = self._values()
            if path.exists():
                self.reporter.confirm(
                    f"{path} exists. Replace it with these {len(values)} parameters?",
                    lambda: self.background("Save parameters", self._write, path, values, True),
                    yes="Replace",
                )
            else:
                self.background("Save parameters", self._write, path, values, False)

        self.app.push_screen(PathScreen("Save the parameters to", self.last_file), chosen)

    def _write(self, path: Path, values: Mapping[str, float], force: bool) -> Path:
        return self.backend.write_param_file(path, values, force=force)

    def _ask_file(self, what: str, then_name: str) -> None:
        if not self.rows:
            self.report("read the parameters first (ctrl+f): there is nothing to compare with",
                        MavSeverity.WARNING, source="Parameters")  # fmt: skip
            return

        def chosen(path: Path | None) -> None:
            if path is not None:
                self.last_file = path
                self.background(then_name, self.backend.read_param_file, path)

        self.app.push_screen(PathScreen(what, self.last_file), chosen)

    def action_load(self) -> None:
        self._ask_file("Load parameters from (shows what changes first)", "Load parameters")

    def action_compare(self) -> None:
        self._ask_file("Compare the flight computer with", "Compare parameters")

    def _show_diff(self, values: Mapping[str, float], *, apply: bool) -> None:
        ours = self._values()
        rows = paramfile.diff(ours, values)
        self.diff_rows = rows
        unknown = [n for n, a, _b in rows if a is None]
        if not rows:
            self.report(f"{self.last_file.name}: same values as the flight computer",
                        source="Parameters")  # fmt: skip
            return
        settable = [(n, b) for n, a, b in rows if a is not None and b is not None]
        title = (
            f"{self.last_file}: {len(rows)} difference(s)"
            + (f", {len(unknown)} not on this flight computer (not set)" if unknown else "")
            + (f"; Enter sets {len(settable)} value(s)" if apply and settable else "")
        )

        def done(ok: bool | None) -> None:
            if ok and settable:
                self.status_line.say(f"setting {len(settable)} parameters...", lasting=True)
                self.background("Load parameters to FC", self._set_many, settable)

        self.app.push_screen(DiffScreen(title, rows, self.rows, apply=apply and bool(settable)),
                             done)  # fmt: skip

    def _set_many(self, values: list[tuple[str, float]]) -> list[ParamRow]:
        return [self.backend.set_param(name, value) for name, value in values]

    def worker_done(self, name: str, result: Any) -> None:
        if name == "Fetch parameters":
            self.show_rows(list(result))
            self.status_line.clear_result()
        elif name == "Set parameter":
            row: ParamRow = result
            self.set_this_session.append(row.name)
            self.confirmed(row)
            shown = self.rows[row.name]
            text = f"{row.name} = {shown.formatted()} {shown.units}".rstrip()
            self.status_line.say(f"{text} (confirmed by the flight computer)")
            self.report(text, source="Parameter set")
        elif name == "Load parameters to FC":
            rows: list[ParamRow] = result
            for r in rows:
                self.set_this_session.append(r.name)
                self.confirmed(r)
            self.status_line.say(f"set {len(rows)} parameters from {self.last_file.name}")
            self.report(f"set {len(rows)} parameters from {self.last_file}", source="Parameters")
        elif name == "Save parameters":
            self.status_line.say(f"saved {len(self.rows)} parameters to {result}")
            self.report(f"saved {len(self.rows)} parameters to {result}", source="Parameters")
        elif name in ("Load parameters", "Compare parameters"):
            self._show_diff(result, apply=name == "Load parameters")

    def worker_failed(self, name: str, error: BaseException) -> None:
        self.status_line.say(f"{name.lower()} failed: {error}", "error")
