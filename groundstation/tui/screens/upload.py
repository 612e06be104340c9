"""Upload: pick a ``.b2r``, send it by MAVLink FTP with a progress bar, check the flight
computer's CRC32 against the file's, and activate it."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, Checkbox, DirectoryTree, Input, Label, ProgressBar, Static

from groundstation.tui.messages import UploadProgressed
from groundstation.tui.model import Backend, UploadOutcome
from groundstation.tui.screens.pane import Pane


class ReferenceTree(DirectoryTree):
    """A directory tree showing folders and ``.b2r`` files only."""

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        return sorted(
            (p for p in paths if p.is_dir() or p.suffix == ".b2r"),
            key=lambda p: (not p.is_dir(), p.name),
        )


class UploadPane(Pane):
    DEFAULT_CSS = """
    UploadPane ReferenceTree { width: 1fr; height: 1fr; }
    UploadPane #upload-form { width: 1fr; height: 1fr; padding-left: 1; }
    UploadPane ProgressBar { margin: 1 0; }
    """
    BINDINGS = [  # noqa: RUF012
        Binding("ctrl+u", "upload", "Upload", priority=True),
    ]

    def __init__(self, backend: Backend, plan_dir: Path) -> None:
        super().__init__(id="upload-pane")
        self.backend = backend
        self.plan_dir = plan_dir
        self.outcome: UploadOutcome | None = None

    def compose(self) -> ComposeResult:
        with Horizontal():
            yield ReferenceTree(self.plan_dir, id="b2r-tree")
            with Vertical(id="upload-form"):
                yield Label("Reference table (.b2r)")
                yield Input(placeholder="path/to/plan.b2r", id="b2r-path", compact=True)
                yield Checkbox("activate after the CRC check", value=True, id="activate")
                yield Button("Upload", id="upload", variant="primary", compact=True)
                yield ProgressBar(total=1, show_eta=False, id="upload-progress")
                yield Static("", id="upload-result", classes="result")

    def on_directory_tree_file_selected(self, event: DirectoryTree.FileSelected) -> None:
        self.query_one("#b2r-path", Input).value = str(event.path)
        self.query_one("#upload", Button).focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "upload":
            self.action_upload()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.action_upload()

    def action_upload(self) -> None:
        if "Upload" in self.busy:
            self.notify("an upload is already running", severity="warning")
            return
        raw = self.query_one("#b2r-path", Input).value.strip()
        if not raw:
            self.notify("choose a .b2r file first", title="Upload", severity="warning")
            return
        path = Path(raw).expanduser()
        if not path.is_file():
            self.notify(f"{path}: no such file", title="Upload failed", severity="error")
            return
        activate = self.query_one("#activate", Checkbox).value
        self.outcome = None
        self.query_one("#upload-progress", ProgressBar).update(
            total=path.stat().st_size, progress=0
        )
        self.query_one("#upload-result", Static).update(f"uploading {path.name}...")
        self.background("Upload", self.backend.upload, path, self._progress, activate)

    def _progress(self, sent: int, total: int) -> None:
        """Called by the link thread as the flight computer acknowledges chunks."""
        self.post_message(UploadProgressed(sent, total))

    def on_upload_progressed(self, message: UploadProgressed) -> None:
        self.query_one("#upload-progress", ProgressBar).update(
            total=message.total, progress=message.sent
        )

    def worker_done(self, name: str, result: Any) -> None:
        if name != "Upload":
            return
        outcome: UploadOutcome = result
        self.outcome = outcome
        bar = self.query_one("#upload-progress", ProgressBar)
        bar.update(total=outcome.size, progress=outcome.size)
        verdict = "active" if outcome.activated else "staged (not activated)"
        text = (
            f"{outcome.path.name}: table 0x{outcome.identity:08x}, {outcome.size} bytes, "
            f"transfer CRC32 0x{outcome.crc32:08x} verified, {verdict}"
        )
        self.query_one("#upload-result", Static).update(text)
        self.notify(text, title="Upload")

    def worker_failed(self, name: str, error: BaseException) -> None:
        if name == "Upload":
            self.query_one("#upload-result", Static).update(f"upload failed: {error}")
