"""The one b2fc launcher: banners, failures, and no b2fc outliving whoever started it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.errors import HilError
from groundstation.hil.fcproc import FcProcess
from tests.processes import exits_within

pytestmark = pytest.mark.slow

#: A parent that starts b2fc through the launcher, says its pid, then waits to be killed.
PARENT = """
import sys
from groundstation.hil.fcproc import FcProcess
from tests.processes import exits_within
fc = FcProcess(sys.argv[1]).start()
print(fc.pid, flush=True)
sys.stdin.read()
"""


def test_waits_for_the_links_it_was_asked_for(tmp_path: Path) -> None:
    with FcProcess(tmp_path / "hil") as fc:
        assert set(fc.paths) == {"telemetry", "hil"}
        assert fc.telemetry_path.startswith("/dev/pts/") and fc.hil_path.startswith("/dev/pts/")
    assert not fc.alive() and fc.exit_code() == 0  # closing its stdin ended it cleanly
    with FcProcess(tmp_path / "tel", ("--pty",)) as fc:
        assert set(fc.paths) == {"telemetry"} and fc.hil_path == ""


def test_a_flight_computer_that_dies_at_start_is_reported_with_its_stderr(
    tmp_path: Path,
) -> None:
    with pytest.raises(HilError, match=r"exited \(code 2\).*--sysid must be 1..254"):
        FcProcess(tmp_path, ("--pty", "--sysid", "0")).start()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_no_b2fc_outlives_its_parent_however_the_parent_ends(
    tmp_path: Path, sig: signal.Signals
) -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(tmp_path / "flash")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    b2fc_pid = 0
    try:
        assert parent.stdout is not None
        b2fc_pid = int(parent.stdout.readline())
        assert not exits_within(b2fc_pid, 0.0)  # running while its parent lives
        parent.send_signal(sig)  # SIGKILL: nothing of the parent's code runs
        assert parent.wait(timeout=30) == -sig
        assert exits_within(b2fc_pid, 30.0), "b2fc outlived the process that started it"
    finally:
        if b2fc_pid and not exits_within(b2fc_pid, 0.0):
            os.kill(b2fc_pid, signal.SIGKILL)  # the test failed: do not leave it behind
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if parent.stdin is not None:
            parent.stdin.close()
        if parent.stdout is not None:
            parent.stdout.close()
