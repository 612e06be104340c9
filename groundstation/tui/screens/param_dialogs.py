"""The Parameters screen's dialogs: edit one value (checked against its range and type before
it is sent), name a parameter file, and show the differences between the flight computer and a
file (with Enter setting the file's values, when loading).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.validation import Integer, Number, Validator
from textual.widgets import DataTable, Input, Label, Static

from groundstation.tui.model import ParamRow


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
        width: 72; max-width: 100%; height: auto; border: thick $accent; background: $surface;
        padding: 0 1;
    }
    EditParamScreen Label, EditParamScreen Static { width: 100%; height: auto; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]  # noqa: RUF012

    def __init__(self, row: ParamRow) -> None:
        super().__init__()
        self.row = row

    def compose(self) -> ComposeResult:
        r = self.row
        unit = f" {r.units}" if r.units else ""
        default = "" if r.default is None else f", default {r.format_value(r.default)}{unit}"
        with Vertical():
            yield Label(f"{r.name}  now {r.formatted()}{unit}{default}", markup=False)
            yield Label(f"range {r.range_text()}{unit}   {r.description}".rstrip(), markup=False)
            yield Input(r.formatted(), id="param-value", validators=[validator_for(r)],
                        compact=True)  # fmt: skip
            yield Static("", id="param-error", classes="note")
            yield Label("Enter: send to the flight computer   Escape: cancel", classes="note")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        result = event.validation_result
        if result is not None and not result.is_valid:
            why = "; ".join(result.failure_descriptions)
            self.query_one("#param-error", Static).update(why)
            self.notify(f"{self.row.name}: {why}", title="Invalid value", severity="error")
            return
        self.dismiss(float(event.value))

    def action_cancel(self) -> None:
        self.dismiss(None)


class PathScreen(ModalScreen[Path | None]):
    """Ask for a file name (the suffix chooses the format)."""

    AUTO_FOCUS = "Input"
    DEFAULT_CSS = """
    PathScreen { align: center middle; }
    PathScreen > Vertical {
        width: 76; max-width: 100%; height: auto; border: thick $accent; background: $surface;
        padding: 0 1;
    }
    PathScreen Label { width: 100%; height: auto; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]  # noqa: RUF012

    def __init__(self, title: str, default: Path) -> None:
        super().__init__()
        self.title_text = title
        self.default = default

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self.title_text, markup=False)
            yield Input(str(self.default), id="path-value", compact=True)
            yield Label(
                ".parm: MAVProxy (NAME VALUE)   .params: QGroundControl   "
                "Enter: go   Escape: cancel",
                classes="note",
            )

    def on_input_submitted(self, event: Input.Submitted) -> None:
        value = event.value.strip()
        if value:
            self.dismiss(Path(value).expanduser())

    def action_cancel(self) -> None:
        self.dismiss(None)


class DiffScreen(ModalScreen[bool]):
    """The differences between the flight computer and a file; with ``apply``, Enter sets the
    file's values (dismisses True), Escape closes (False)."""

    AUTO_FOCUS = "DataTable"
    DEFAULT_CSS = """
    DiffScreen { align: center middle; }
    DiffScreen > Vertical {
        width: 90%; max-width: 110; height: 80%; border: thick $accent; background: $surface;
        padding: 0 1;
    }
    DiffScreen Label { width: 100%; height: auto; }
    DiffScreen DataTable { height: 1fr; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("escape", "close(False)", "Close"),
        Binding("enter", "close(True)", "Apply", show=False, priority=True),
    ]

    def __init__(
        self,
        title: str,
        rows: list[tuple[str, float | None, float | None]],
        fc: Mapping[str, ParamRow],
        *,
        apply: bool,
    ) -> None:
        super().__init__()
        self.title_text = title
        self.rows = rows
        self.fc = fc
        self.apply = apply

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self.title_text, markup=False)
            table: DataTable[str] = DataTable(cursor_type="row", zebra_stripes=True)
            table.add_columns("Name", "Flight computer", "File", "Unit")
            for name, ours, theirs in self.rows:
                row = self.fc.get(name)
                fmt = row.format_value if row else (lambda v: f"{v:.6g}")
                table.add_row(
                    name,
                    "-" if ours is None else fmt(ours),
                    "-" if theirs is None else fmt(theirs),
                    row.units if row else "",
                )
            yield table
            hint = "Enter: set the file's values on the flight computer   " if self.apply else ""
            yield Label(f"{hint}Escape: close", classes="note")

    def action_close(self, ok: bool) -> None:
        self.dismiss(ok and self.apply)
