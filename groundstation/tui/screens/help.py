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
a button or submits a field, arrow keys move in lists and tables.

| key | anywhere |
| --- | --- |
| F1 or ? | this help (Escape closes it) |
| F2 .. F6 | Plan, Upload, Parameters, Flight, Logs |
| ctrl+o | connect (asks for the port) or disconnect |
| ctrl+r | start or stop recording a `.tlog` |
| ctrl+q | quit |

| tab | keys |
| --- | --- |
| Plan | ctrl+p run the planner, ctrl+s save the `.b2r`; Enter in a field also plans |
| Upload | pick a file in the tree or type a path; ctrl+u uploads, checks the CRC32, activates |
| Parameters | ctrl+f fetches all; Enter or e edits the selected one (Escape cancels) |
| Flight | a arm, x disarm, c clear faults, l throw the hand launch (`--hil` only) |
| Logs | e export in the chosen format, p plot, r reload the list |

The connection bar at the top shows the port and baud, the link state, packet loss, the
flight computer's state, whether MAVLink signing is on and whether the recorder runs.
Values in the Parameters table are the ones the flight computer echoed back.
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
