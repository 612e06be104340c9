"""The help screen: what each tab does and every key binding."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Markdown

HELP = """\
# B2 ground station

Everything works from the keyboard. **Tab** / **shift+tab** move the focus, **Enter** presses
a button or submits a field, arrow keys move in lists and tables. Keys typed while a tab or a
dialog opens are kept and go to it.

| key | anywhere |
| --- | --- |
| F1 or ? | this help (Escape closes it) |
| F2 .. F7 | Plan, Upload, Parameters, Flight, Logs, Messages |
| ctrl+o | connect (pick a serial port or type a URL) or disconnect (asks while armed) |
| ctrl+r | start or stop recording a `.tlog` |
| ctrl+l | show or hide the message log pane |
| ctrl+q | quit |

| tab | keys |
| --- | --- |
| Plan | ctrl+p run the planner, ctrl+s save the `.b2r` (asks before replacing a file) |
| Upload | Enter picks a file in the tree (or type a path); ctrl+u uploads, checks, activates |
| Parameters | / search, Enter edits, s save, o load, d compare (`.parm`, `.params`), ctrl+f |
| Flight | a arm, x disarm, c clear faults, l throw (`--hil`), p pause, z zoom to the last flight |
| Logs | Enter lists a log's flights, space marks flights to overlay, e export, p PNG, r reload |
| Messages | f filter by severity, ctrl+s save the log as text |

The connection bar shows the port, the link state, the flight computer's state and active
table (`ref` and its identity), signing and the recorder; its second line the link's health:
latched faults, heartbeat age, telemetry rate, messages and bytes per second each way, loss
and bad CRCs. The line above the keys shows what needs attention now; everything (each
STATUSTEXT, command result and fault) is in the message log (ctrl+l, F7).

Every screen shows only what the flight computer connected now confirmed: a reconnect or a
fresh HIL flight computer empties the parameters and the upload result. After a flight ends
(DONE or ABORT), c clears it and a arms for the next one.
"""


class HelpScreen(ModalScreen[None]):
    AUTO_FOCUS = "VerticalScroll"
    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll {
        width: 90%; max-width: 100; height: 90%; border: thick $accent; background: $surface;
    }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("escape", "close", "Close"),
        Binding("f1", "close", "Close", show=False),
        Binding("q", "close", "Close", show=False),
    ]

    def compose(self) -> ComposeResult:
        with VerticalScroll():
            yield Markdown(HELP)

    def action_close(self) -> None:
        self.dismiss(None)
