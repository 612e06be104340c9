"""``b2gs plan launch`` and ``b2gs fit-thrust`` end to end, and their refusals."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.planning.thrust_fit import DEFAULT_DATA
from protocols import b2r


def test_plan_launch_json_files_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "launch.b2r"
    code = main(
        ["plan", "launch", "--out", str(out), "--json", "--plot", str(tmp_path / "fig4.png")]
    )
    assert code == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # one JSON object, nothing else on stdout
    assert summary["success"] and 15 < summary["launch_angle_deg"] < 30
    assert summary["reference"] == str(out) and Path(summary["csv"]).exists()
    assert "ipopt iter" in captured.err and "t_f =" in captured.err
    table = b2r.decode(out.read_bytes())
    assert table.duration_s >= summary["final_time_s"] - 0.01
    assert (tmp_path / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "params", "message"),
    [
        (["--altitude", "8"], None, "final altitude"),
        (["--altitude", "-1"], None, "bound p_z"),
        ([], "[body]\nmass_kg = -0.084\n", "body.mass_kg"),
        ([], "[wing]\nchord_m = 0.0\n", "wing.chord_m"),
        ([], "[bounds]\ntail_min_deg = 20\ntail_max_deg = -20\n", "bounds.tail_min_deg"),
        ([], "[bounds]\ntf_max_s = 0.15\n", "tf_max_s"),
    ],
)
def test_bad_inputs_exit_nonzero_naming_the_constraint(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    params: str | None,
    message: str,
) -> None:
    out = tmp_path / "x.b2r"
    argv = ["plan", "launch", "--out", str(out), *args]
    if params is not None:
        (tmp_path / "p.toml").write_text(params)
        argv += ["--params", str(tmp_path / "p.toml")]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert message in err
    assert not out.exists() and list(tmp_path.glob("*.b2r")) == []


def test_bad_output_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "launch", "--out", str(tmp_path / "x.bin")]) == 1
    assert ".b2r" in capsys.readouterr().err


def test_fit_thrust_writes_params_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, fig = tmp_path / "fitted.toml", tmp_path / "fig3.png"
    assert (
        main(["fit-thrust", str(DEFAULT_DATA), "--out", str(out), "--plot", str(fig), "--json"])
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["pronation_amplitude_deg"] == pytest.approx(30.0, abs=0.3)
    data = tomllib.loads(out.read_text())
    assert data["pronation"]["amplitude_deg"] == pytest.approx(30.0, abs=0.3)
    assert fig.read_bytes()[:4] == b"\x89PNG"


def test_fit_thrust_refuses_bad_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,force\n0,1\n")
    assert main(["fit-thrust", str(bad)]) == 1
    assert "missing column" in capsys.readouterr().err
