"""Upload: pick a ``.b2r``, send it by MAVLink FTP with a progress bar, check the flight
computer's CRC32 against the file's, and activate it.

Before: the chosen file's identity beside the one the flight computer reports active. After:
"active" only while the flight computer's B2_FC_STATUS reports that identity, in this session
(a reconnect or a fresh HIL flight computer clears it). Choosing a file in the tree keeps the
focus in the tree; ctrl+u (or Enter in the path field, or the button) uploads.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, Checkbox, DirectoryTree, Input, Label, ProgressBar, Static

from groundstation.tui.interface import Backend
from groundstation.tui.messages import UploadProgressed
from groundstation.tui.model import ConnectionStatus, ReferenceInfo, UploadOutcome
from groundstation.tui.screens.pane import Pane
from groundstation.tui.widgets.connection_bar import ref_text
from groundstation.tui.widgets.status_line import StatusLine
from protocols.wire import MavSeverity


class ReferenceTree(DirectoryTree):
    """A directory tree showing folders and ``.b2r`` files only."""

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        return sorted(
            (p for p in paths if p.is_dir() or p.suffix == ".b2r"),
            key=lambda p: (not p.is_dir(), p.name),
        )


def outcome_text(outcome: UploadOutcome, status: ConnectionStatus) -> str:
    """What the last upload achieved, as the flight computer reports it now."""
    head = (
        f"{outcome.path.name}: table {outcome.identity:08x}, {outcome.size} bytes, "
        f"transfer CRC32 0x{outcome.crc32:08x} verified"
    )
    if not outcome.activated:
        return f"{head}, staged (not activated)"
    if status.ref_id == outcome.identity:
        return f"{head}, active (the flight computer reports {outcome.identity:08x})"
    return f"{head}; the flight computer now reports {ref_text(status.ref_id)}"


class UploadPane(Pane):
    DEFAULT_CSS = """
    UploadPane ReferenceTree { width: 1fr; height: 1fr; }
    UploadPane #upload-form { width: 1fr; height: 1fr; padding-left: 1; }
    UploadPane ProgressBar { margin: 1 0 0 0; }
    UploadPane #upload-active, UploadPane #upload-file { height: auto; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("ctrl+u", "upload", "Upload", priority=True),
    ]

    def __init__(self, backend: Backend, plan_dir: Path) -> None:
        super().__init__(id="upload-pane")
        self.backend = backend
        self.plan_dir = plan_dir
        self.outcome: UploadOutcome | None = None
        self.file_info: ReferenceInfo | None = None
        self.shown_ref: tuple[int, int, str | None] | None = None

    def compose(self) -> ComposeResult:
        with Horizontal():
            yield ReferenceTree(self.plan_dir, id="b2r-tree")
            with Vertical(id="upload-form"):
                yield Static("", id="upload-active")
                yield Label("Reference table (.b2r)")
                yield Input(placeholder="path/to/plan.b2r", id="b2r-path", compact=True)
                yield Static("", id="upload-file", classes="note")
                yield Checkbox("activate after the CRC check", value=True, id="activate")
                yield Button("Upload (ctrl+u)", id="upload", variant="primary", compact=True)
                yield ProgressBar(total=1, show_eta=False, id="upload-progress")
                yield StatusLine("", id="upload-result")

    def on_mount(self) -> None:
        self.show_active(self.backend.status())

    def show_active(self, status: ConnectionStatus) -> None:
        """The flight computer's active table (B2_FC_STATUS), redrawn when it changes."""
        key = (status.session, status.ref_id, status.fc_state)
        if key == self.shown_ref:
            return
        self.shown_ref = key
        if status.fc_state is None:
            text = "flight computer: not heard from (connect: ctrl+o)"
        else:
            text = f"flight computer: {ref_text(status.ref_id)} active, state {status.fc_state}"
        self.query_one("#upload-active", Static).update(text)
        if self.outcome is not None:
            self.query_one("#upload-result", StatusLine).set_base(
                outcome_text(self.outcome, status)
            )

    def shown(self) -> None:
        """The tab is shown: list the plans saved since (the tree does not watch the folder)."""
        self.refresh_tree()

    def refresh_tree(self) -> None:
        self.query_one(ReferenceTree).reload()

    def reset(self) -> None:
        """A new flight computer: nothing uploaded to the previous one is active here."""
        if self.outcome is not None:
            self.report(
                f"{self.outcome.path.name} was uploaded to the previous flight computer; "
                "upload it again to fly it",
                MavSeverity.NOTICE,
                source="Upload",
                notice=False,
            )
        self.outcome = None
        self.shown_ref = None
        result = self.query_one("#upload-result", StatusLine)
        result.set_base("")
        result.clear_result()
        self.query_one("#upload-progress", ProgressBar).update(total=1, progress=0)
        self.show_active(self.backend.status())

    def on_directory_tree_file_selected(self, event: DirectoryTree.FileSelected) -> None:
        # the focus stays in the tree: arrow keys keep moving the choice, ctrl+u uploads it
        self.choose(event.path)

    def choose(self, path: Path) -> None:
        self.query_one("#b2r-path", Input).value = str(path)
        self.query_one("#upload-file", Static).update(f"{path.name}: reading...")
        self.background("Read file", self.backend.reference_info, path)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "upload":
            self.action_upload()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.action_upload()

    def action_upload(self) -> None:
        if "Upload" in self.busy:
            self.report("an upload is already running", MavSeverity.WARNING, source="Upload")
            return
        raw = self.query_one("#b2r-path", Input).value.strip()
        if not raw:
            self.report("choose a .b2r file first", MavSeverity.WARNING, source="Upload")
            return
        path = Path(raw).expanduser()
        if not path.is_file():
            self.report(f"{path}: no such file", MavSeverity.ERROR, source="Upload failed")
            return
        activate = self.query_one("#activate", Checkbox).value
        self.outcome = None
        self.query_one("#upload-progress", ProgressBar).update(
            total=path.stat().st_size, progress=0
        )
        self.query_one("#upload-result", StatusLine).say(f"uploading {path.name}...", lasting=True)
        self.background("Upload", self.backend.upload, path, self._progress, activate)

    def _progress(self, sent: int, total: int) -> None:
        """Called by the link thread as the flight computer acknowledges chunks."""
        self.post_message(UploadProgressed(sent, total))

    def on_upload_progressed(self, message: UploadProgressed) -> None:
        self.query_one("#upload-progress", ProgressBar).update(
            total=message.total, progress=message.sent
        )

    def worker_done(self, name: str, result: Any) -> None:
        if name == "Read file":
            info: ReferenceInfo = result
            self.file_info = info
            self.query_one("#upload-file", Static).update(
                f"{info.path.name}: table {info.identity:08x}, {info.duration_s:.2f} s, "
                f"{info.size} bytes, channels {' '.join(info.channels)}"
            )
            return
        if name != "Upload":
            return
        outcome: UploadOutcome = result
        self.outcome = outcome
        bar = self.query_one("#upload-progress", ProgressBar)
        bar.update(total=outcome.size, progress=outcome.size)
        status = self.backend.status()
        text = outcome_text(outcome, status)
        line = self.query_one("#upload-result", StatusLine)
        line.set_base(text)
        line.clear_result()
        self.shown_ref = None
        self.show_active(status)
        self.report(text, source="Upload")

    def worker_failed(self, name: str, error: BaseException) -> None:
        if name == "Read file":
            self.file_info = None
            self.query_one("#upload-file", Static).update(f"not a usable .b2r: {error}")
        elif name == "Upload":
            self.query_one("#upload-result", StatusLine).say(f"upload failed: {error}", "error")
