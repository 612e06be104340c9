"""Parameters: the flight computer's parameters in a table; edit one with validation. The
table only ever shows values the flight computer confirmed (its echoed PARAM_VALUE)."""

from __future__ import annotations

import math
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.validation import Integer, Number, Validator
from textual.widgets import DataTable, Input, Label, Static

from groundstation.tui.model import Backend, ParamRow
from groundstation.tui.screens.pane import Pane


def _range_text(row: ParamRow) -> str:
    if row.minimum is None and row.maximum is None:
        return "-"  # the flight computer checks its own ranges and says so when it refuses
    lo = "-inf" if row.minimum is None else f"{row.minimum:g}"
    hi = "inf" if row.maximum is None else f"{row.maximum:g}"
    return f"{lo} .. {hi}"


def validator_for(row: ParamRow) -> Validator:
    if row.is_int:
        return Integer(
            None if row.minimum is None else math.ceil(row.minimum),
            None if row.maximum is None else math.floor(row.maximum),
        )
    return Number(row.minimum, row.maximum)


class EditParamScreen(ModalScreen[float | None]):
    """Ask for a new value; dismisses with the value or ``None`` (Escape)."""

    AUTO_FOCUS = "Input"

    DEFAULT_CSS = """
    EditParamScreen { align: center middle; }
    EditParamScreen > Vertical {
        width: 60; height: auto; border: thick $accent; background: $surface; padding: 0 1;
    }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]  # noqa: RUF012

    def __init__(self, row: ParamRow) -> None:
        super().__init__()
        self.row = row

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(f"[b]{self.row.name}[/b]  now {self.row.formatted()}")
            yield Label(f"range {_range_text(self.row)}  {self.row.description}")
            yield Input(
                self.row.formatted(),
                id="param-value",
                validators=[validator_for(self.row)],
                compact=True,
            )
            yield Static("", id="param-error", classes="note")
            yield Label("Enter: send to the flight computer   Escape: cancel", classes="note")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        result = event.validation_result
        if result is not None and not result.is_valid:
            self.query_one("#param-error", Static).update("; ".join(result.failure_descriptions))
            self.notify(
                f"{self.row.name}: {'; '.join(result.failure_descriptions)}",
                title="Invalid value",
                severity="error",
            )
            return
        self.dismiss(float(event.value))

    def action_cancel(self) -> None:
        self.dismiss(None)


class ParamsPane(Pane):
    BINDINGS = [  # noqa: RUF012
        Binding("e", "edit", "Edit"),
        Binding("ctrl+f", "fetch", "Fetch all", priority=True),
    ]

    def __init__(self, backend: Backend) -> None:
        super().__init__(id="params-pane")
        self.backend = backend
        self.rows: dict[str, ParamRow] = {}

    def compose(self) -> ComposeResult:
        yield Static("no parameters yet: Fetch all (ctrl+f)", id="params-status")
        table: DataTable[str] = DataTable(id="params-table", cursor_type="row", zebra_stripes=True)
        table.add_column("Name", key="name", width=16)
        table.add_column("Value", key="value", width=12)
        table.add_column("Range", key="range", width=20)
        table.add_column("Description", key="description")
        yield table

    # ------------------------------------------------------------------ table
    def show_rows(self, rows: list[ParamRow]) -> None:
        table = self.query_one(DataTable)
        table.clear()
        self.rows = {}
        for row in sorted(rows, key=lambda r: r.name):
            self.rows[row.name] = row
            table.add_row(
                row.name, row.formatted(), _range_text(row), row.description, key=row.name
            )
        self.query_one("#params-status", Static).update(
            f"{len(rows)} parameters (values as confirmed by the flight computer)"
        )

    def confirmed(self, row: ParamRow) -> None:
        """A PARAM_VALUE arrived: show the confirmed value."""
        table = self.query_one(DataTable)
        old = self.rows.get(row.name)
        merged = (
            row
            if old is None
            else ParamRow(
                row.name,
                row.value,
                row.is_int,
                row.minimum if row.minimum is not None else old.minimum,
                row.maximum if row.maximum is not None else old.maximum,
                row.description or old.description,
            )
        )
        self.rows[row.name] = merged
        if row.name in table.rows:
            table.update_cell(row.name, "value", merged.formatted())
        else:
            self.show_rows(list(self.rows.values()))

    # ------------------------------------------------------------------ actions
    def action_fetch(self) -> None:
        self.query_one("#params-status", Static).update("fetching parameters...")
        self.background("Fetch parameters", self.backend.params)

    def action_edit(self) -> None:
        table = self.query_one(DataTable)
        if not self.rows or table.cursor_row < 0:
            self.notify("no parameter selected: fetch them first", severity="warning")
            return
        name = str(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)
        row = self.rows[name]

        def chosen(value: float | None) -> None:
            if value is not None:
                self.query_one("#params-status", Static).update(f"setting {name} = {value:g}...")
                self.background("Set parameter", self.backend.set_param, name, value)

        self.app.push_screen(EditParamScreen(row), chosen)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_edit()

    def worker_done(self, name: str, result: Any) -> None:
        if name == "Fetch parameters":
            self.show_rows(list(result))
        elif name == "Set parameter":
            row: ParamRow = result
            self.confirmed(row)
            self.query_one("#params-status", Static).update(
                f"{row.name} = {row.formatted()} (confirmed by the flight computer)"
            )
            self.notify(f"{row.name} = {row.formatted()}", title="Parameter set")

    def worker_failed(self, name: str, error: BaseException) -> None:
        self.query_one("#params-status", Static).update(f"{name.lower()} failed: {error}")
