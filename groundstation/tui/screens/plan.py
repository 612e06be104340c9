"""Plan: choose a maneuver and its options, run the planner in a worker with live IPOPT
progress, look at the planned pitch, altitude and tail angle (and, for the banked turn, roll,
yaw and tail rotation), save the ``.b2r``.

Each maneuver has its own option fields; only the chosen maneuver's are shown and checked."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.validation import Function, Integer, Number
from textual.widgets import Button, Input, Label, RadioButton, RadioSet, Static

from groundstation.tui.interface import Backend
from groundstation.tui.messages import PlanProgressed, PlanSaved
from groundstation.tui.model import PlanOptions, PlanProgress, PlanSummary
from groundstation.tui.screens.pane import Pane
from groundstation.tui.widgets.plot import BraillePlot, Series
from groundstation.tui.widgets.status_line import StatusLine
from protocols.wire import MavSeverity

DEG = 180.0 / math.pi

TURN = "banked turn"


def _knots_or_auto(value: str) -> bool:
    text = value.strip()
    return not text or (text.isdigit() and 11 <= int(text) <= 401)


#: empty: the planner chooses the grid (and refines it until the accuracy bounds hold)
KNOTS_OR_AUTO = Function(_knots_or_auto, "an integer 11..401, or empty: chosen by the planner")
#: (input id, label, validator, default) of each maneuver's options; ``*knots`` is
#: PlanOptions.knots.
Field = tuple[str, str, Number | Integer | Function, str]
FIELDS: dict[str, tuple[Field, ...]] = {
    "launch": (
        ("altitude", "Final altitude [m]", Number(-2.0, 20.0), "1.0"),
        ("speed", "Launch speed [m/s]", Number(1.0, 20.0), "9.0"),
        ("knots", "Knots (empty: auto)", KNOTS_OR_AUTO, ""),
    ),
    TURN: (
        ("yaw", "Final yaw [deg]", Number(-180.0, 180.0), "90"),
        ("roll0", "Initial roll [deg]", Number(-90.0, 90.0), "20"),
        ("turn-knots", "Knots", Integer(11, 401), "141"),
    ),
}


def progress_text(p: PlanProgress) -> str:
    if p.note:
        return p.note
    return f"iter {p.iteration:4d}  cost {p.cost:.5g}  inf_pr {p.inf_pr:.2e}  inf_du {p.inf_du:.2e}"


class PlanPane(Pane):
    DEFAULT_CSS = """
    PlanPane RadioSet, PlanPane RadioSet:focus { border: none; height: auto; padding: 0; }
    PlanPane #plots { height: 1fr; }
    PlanPane #plan-progress { height: auto; max-height: 8; }
    PlanPane #plan-warnings { height: auto; max-height: 6; color: $warning; }
    PlanPane #turn-options { display: none; }
    PlanPane .options { height: auto; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("ctrl+p", "run_plan", "Plan", priority=True),
        Binding("ctrl+s", "save_plan", "Save .b2r", priority=True),
    ]

    def __init__(self, backend: Backend, plan_dir: Path) -> None:
        super().__init__(id="plan-pane")
        self.backend = backend
        self.plan_dir = plan_dir
        self.summary: PlanSummary | None = None
        self.saved: Path | None = None
        self.last_progress: PlanProgress | None = None
        self.live_updates = 0  # progress messages shown while the planner was running

    def compose(self) -> ComposeResult:
        maneuvers = list(self.backend.maneuvers())
        notes = [f"{m.name}: {m.note}" for m in maneuvers if not m.available and m.note]
        names = {m.name for m in maneuvers}
        with Horizontal():
            with Vertical(classes="form"):
                yield Label("Maneuver")
                with RadioSet(id="maneuver"):
                    for i, m in enumerate(maneuvers):
                        yield RadioButton(
                            m.name,
                            value=m.available and i == 0,
                            disabled=not m.available,
                            name=m.name,
                        )
                if notes:
                    yield Static("\n".join(notes), classes="note", id="maneuver-note")
                for maneuver, fields in FIELDS.items():
                    if maneuver not in names:
                        continue
                    group = "turn-options" if maneuver == TURN else "launch-options"
                    with Vertical(id=group, classes="options"):
                        for key, text, validator, default in fields:
                            yield Label(text, markup=False)
                            yield Input(default, id=key, validators=[validator], compact=True)
                with Horizontal(classes="buttons"):
                    yield Button("Plan", id="run", variant="primary", compact=True)
                    yield Button("Save", id="save", disabled=True, compact=True)
                yield Label("Save as")
                yield Input(str(self.plan_dir / "launch.b2r"), id="save-path", compact=True)
            with Vertical(id="plots"):
                yield StatusLine("idle: set the options, then Plan (ctrl+p)", id="plan-progress")
                yield Static("", id="plan-warnings", markup=False)
                yield BraillePlot("pitch", "deg", id="plot-pitch")
                yield BraillePlot("altitude", "m", id="plot-alt")
                yield BraillePlot("tail", "deg", id="plot-tail")

    # ------------------------------------------------------------------ inputs
    def maneuver(self) -> str | None:
        pressed = self.query_one(RadioSet).pressed_button
        return None if pressed is None else pressed.name

    def options(self) -> PlanOptions:
        """The chosen maneuver's options; raises ValueError naming the first invalid field."""
        maneuver = self.maneuver()
        if maneuver is None or maneuver not in FIELDS:
            raise ValueError("choose a maneuver")
        values: dict[str, str] = {}
        for key, text, _validator, _default in FIELDS[maneuver]:
            widget = self.query_one(f"#{key}", Input)
            result = widget.validate(widget.value)
            if result is not None and not result.is_valid:
                raise ValueError(f"{text}: {'; '.join(result.failure_descriptions)}")
            values[key] = widget.value
        if maneuver == TURN:
            return PlanOptions(
                maneuver=maneuver,
                knots=int(values["turn-knots"]),
                yaw=float(values["yaw"]),
                roll0=float(values["roll0"]),
            )
        return PlanOptions(
            maneuver=maneuver,
            altitude=float(values["altitude"]),
            speed=float(values["speed"]),
            knots=int(values["knots"]) if values["knots"].strip() else None,
        )

    def on_radio_set_changed(self, event: RadioSet.Changed) -> None:
        """Show the chosen maneuver's fields; follow it in a save path left at its default."""
        turn = event.pressed.name == TURN
        for group, shown in (("#launch-options", not turn), ("#turn-options", turn)):
            for widget in self.query(group):
                widget.display = shown
        box = self.query_one("#save-path", Input)
        defaults = {str(self.plan_dir / n): n for n in ("launch.b2r", "turn.b2r")}
        if box.value in defaults:
            box.value = str(self.plan_dir / ("turn.b2r" if turn else "launch.b2r"))

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run":
            self.action_run_plan()
        elif event.button.id == "save":
            self.action_save_plan()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "save-path":
            self.action_save_plan()
        else:
            self.action_run_plan()

    # ------------------------------------------------------------------ actions
    def action_run_plan(self) -> None:
        if "Planner" in self.busy:
            self.report("the planner is already running", MavSeverity.WARNING, source="Plan")
            return
        try:
            options = self.options()
        except ValueError as exc:
            self.report(str(exc), MavSeverity.ERROR, source="Invalid option")
            return
        self.summary = None
        self.last_progress = None
        self.live_updates = 0
        self.query_one("#save", Button).disabled = True
        grid = "the planner's grid" if options.knots is None else f"{options.knots} knots"
        self.progress_line.say(f"planning {options.maneuver} with {grid}...", lasting=True)
        self.query_one("#plan-warnings", Static).update("")
        self.background("Planner", self.backend.plan, options, self._progress)

    def _progress(self, progress: PlanProgress) -> None:
        """Called by the planner thread each iteration."""
        self.post_message(PlanProgressed(progress))

    @property
    def progress_line(self) -> StatusLine:
        return self.query_one("#plan-progress", StatusLine)

    def action_save_plan(self) -> None:
        summary = self.summary
        if summary is None:
            self.report("nothing to save: run the planner first", MavSeverity.WARNING,
                        source="Plan")  # fmt: skip
            return
        if not summary.success:
            self.report("the planner did not succeed: nothing to save", MavSeverity.WARNING,
                        source="Plan")  # fmt: skip
            return
        path = Path(self.query_one("#save-path", Input).value).expanduser()
        if path.suffix != ".b2r":
            path = path.with_suffix(".b2r")
        what = "banked turn" if summary.maneuver == TURN else "launch"
        existing = [p for p in (path, path.with_suffix(".csv")) if p.exists()]
        if summary.maneuver != TURN:
            existing = existing[:1] if path.exists() else []
        warn = ""
        if summary.warnings:
            warn = f" The plan has {len(summary.warnings)} warning(s): {summary.warnings[0]}."
        if existing:
            names = " and ".join(str(p) for p in existing)
            self.reporter.confirm(
                f"{names} exists. Replace it with this {what}?{warn}",
                lambda: self.background("Save", self._save, summary, path, True),
                yes="Replace",
            )
        elif warn:
            self.reporter.confirm(
                f"Save this {what} to {path}?{warn}",
                lambda: self.background("Save", self._save, summary, path, False),
                yes="Save",
            )
        else:
            self.background("Save", self._save, summary, path, False)

    def _save(self, summary: PlanSummary, path: Path, force: bool) -> Path:
        return self.backend.save_plan(summary, path, force=force)

    # ------------------------------------------------------------------ results
    def on_plan_progressed(self, message: PlanProgressed) -> None:
        self.last_progress = message.progress
        if "Planner" in self.busy:
            self.live_updates += 1
        self.progress_line.say(progress_text(message.progress), lasting=True)

    def worker_done(self, name: str, result: Any) -> None:
        if name == "Planner":
            self.show_plan(result)
        elif name == "Save":
            self.report(f"saved {result}: F3 uploads it", source="Plan")
            self.saved = Path(result)
            self.post_message(PlanSaved(self.saved))  # the app points Upload at it

    def worker_failed(self, name: str, error: BaseException) -> None:
        if name == "Planner":
            # the whole refusal (the violated constraints it names), wrapped: never cut
            self.progress_line.set_base(f"planner failed: {error}")
            self.progress_line.clear_result()

    def show_plan(self, summary: PlanSummary) -> None:
        self.summary = summary
        gap = "" if summary.sim_gap is None else f"  re-sim gap {summary.sim_gap:.3g} m"
        checks = "".join(f"\n{line}" for line in summary.accuracy)
        self.progress_line.set_base(
            f"{summary.message}: {summary.iterations} iterations, cost {summary.cost:.5g}{gap}"
            f"{checks}"
        )
        self.progress_line.clear_result()
        warnings = self.query_one("#plan-warnings", Static)
        if summary.warnings:
            warnings.update("\n".join(f"! {w}" for w in summary.warnings))
            self.report(
                f"{len(summary.warnings)} warning(s): {'; '.join(summary.warnings)}",
                MavSeverity.WARNING,
                source="Plan",
            )
        else:
            warnings.update("")
        t = summary.t
        x_range = (t[0], t[-1]) if t else None
        attitude = [Series("pitch", t, [v * DEG for v in summary.pitch], "cyan")]
        tail = [Series("tail", t, [v * DEG for v in summary.tail], "magenta")]
        if summary.roll:
            attitude.append(Series("roll", t, [v * DEG for v in summary.roll], "yellow"))
        if summary.yaw:
            attitude.append(Series("yaw", t, [v * DEG for v in summary.yaw], "red"))
        if summary.tail_rot:
            tail.append(Series("rot", t, [v * DEG for v in summary.tail_rot], "blue"))
        pitch_plot = self.query_one("#plot-pitch", BraillePlot)
        pitch_plot.title = "attitude" if len(attitude) > 1 else "pitch"
        pitch_plot.set_series(attitude, x_range)
        self.query_one("#plot-alt", BraillePlot).set_series(
            [Series("alt", t, summary.alt, "green")], x_range
        )
        self.query_one("#plot-tail", BraillePlot).set_series(tail, x_range)
        self.query_one("#save", Button).disabled = not summary.success
