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
    assert summary["files"]["reference"] == str(out) and Path(summary["files"]["csv"]).exists()
    # the accuracy bounds travel with the plan, each with its figure
    checks = {c["name"]: c for c in summary["accuracy"]["checks"]}
    assert checks["intervals per flap cycle"]["bound"] == 10.0 and checks["segment error"]["ok"]
    assert checks["re-simulation drift (position)"]["value"] < 0.05
    # every long step said what it was doing on stderr, and the solver its iterations
    assert "ipopt iter" in captured.err and "t_f = " in captured.err
    assert "t_f search on 101 knots" in captured.err and "verifying" in captured.err
    table = b2r.decode(out.read_bytes())
    assert f"0x{table.identity:08x}" == summary["reference"]["identity"]
    assert table.duration_s >= summary["final_time_s"] - 0.01
    assert (tmp_path / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same outputs again: refused before any planning, the files as they were
    before = out.read_bytes()
    assert main(["plan", "launch", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "exists" in err and "--force" in err and "planning" not in err
    assert out.read_bytes() == before


@pytest.mark.parametrize(
    ("args", "params", "message"),
    [
        (["--altitude", "8"], None, "above the launch's reach"),
        (["--altitude", "-1"], None, "bound p_z"),
        (["--altitude", "nan"], None, "must be a finite number"),
        (["--knots", "5"], None, "knots must be >= 11"),
        ([], "[body]\nmass_kg = -0.084\n", "body.mass_kg"),
        ([], "[wing]\nchord_m = 0.0\n", "wing.chord_m"),
        ([], "[bounds]\ntail_min_deg = 20\ntail_max_deg = -20\n", "bounds.tail_min_deg"),
        ([], "[bounds]\ntf_max_s = 0.15\n", "tf_max_s"),
        ([], "[bounds]\ntail_max_deg = 70\n", "hindlimb servo travel"),
        ([], "[body]\nmass_kg = 1" + "0" * 400 + "\n", "integer of 401 digits is too large"),
        ([], "[body]\nmass_kg = inf\n", "body.mass_kg must be finite"),
        ([], b"[body]\nmass_kg = 0.08 # \xff\xfe\n", "is not UTF-8 text (byte 24: 0xff)"),
    ],
)
def test_bad_inputs_exit_nonzero_naming_the_cause(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    params: str | bytes | None,
    message: str,
) -> None:
    out = tmp_path / "x.b2r"
    argv = ["plan", "launch", "--out", str(out), *args]
    if params is not None:
        f = tmp_path / "p.toml"
        f.write_bytes(params if isinstance(params, bytes) else params.encode())
        argv += ["--params", str(f)]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refuses a bad number itself, exit 2
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert code in (1, 2)
    assert message in err
    assert len([line for line in err.splitlines() if "error" in line]) == 1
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
    assert main(["fit-thrust", str(DEFAULT_DATA), "--out", str(out)]) == 1
    assert "exists" in capsys.readouterr().err


def test_fit_thrust_refuses_bad_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,force\n0,1\n")
    assert main(["fit-thrust", str(bad)]) == 1
    assert "missing column" in capsys.readouterr().err
