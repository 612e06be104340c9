"""``b2gs demo --out DIR`` replaces its own earlier folder and nothing else (issue 14: "an
output the same command made in an earlier run may be replaced, as its help says")."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.cli.hil import DEMO_OUTPUTS

pytestmark = pytest.mark.slow

LAUNCH_DEMO = {"launch.b2r", "flight.tlog", "tlog-csv", "flight.csv", "fig6.png"}


def test_a_second_demo_replaces_the_first_and_a_foreign_folder_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--nominal", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == LAUNCH_DEMO and LAUNCH_DEMO <= DEMO_OUTPUTS
    first = (out / "flight.tlog").stat().st_ino
    assert main(["demo", "--nominal", "--out", str(out)]) == 0, capsys.readouterr().err
    assert {p.name for p in out.iterdir()} == LAUNCH_DEMO
    assert (out / "flight.tlog").stat().st_ino != first  # a new flight, not appended
    assert [p.name for p in tmp_path.iterdir()] == ["demo"]  # no temporaries left beside it
    capsys.readouterr()
    (out / "my-notes.txt").write_text("not the demo's")
    before = {p.name: p.stat().st_ino for p in out.iterdir()}
    assert main(["demo", "--nominal", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds my-notes.txt, which this command did not write" in err
    assert {p.name: p.stat().st_ino for p in out.iterdir()} == before
