"""``b2gs tui`` arguments become the app's configuration (the app itself is tested elsewhere)."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.cli import build_parser
from groundstation.cli.tui import config_from_args


def test_arguments_to_config(tmp_path: Path) -> None:
    args = build_parser().parse_args(
        ["tui", "--port", "socket://localhost:5760", "--baud", "57600", "--plans",
         str(tmp_path), "--logs", str(tmp_path / "logs"), "--record"]
    )  # fmt: skip
    config = config_from_args(args)
    assert config.port == "socket://localhost:5760" and config.baud == 57600
    assert not config.hil and config.record_on_connect
    assert config.plan_dir == tmp_path.resolve() and config.log_dir == (tmp_path / "logs")


def test_hil_and_port_exclude_each_other(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["tui", "--hil", "--port", "/dev/ttyACM0"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    config = config_from_args(build_parser().parse_args(["tui", "--hil"]))
    assert config.hil and config.port is None and config.flash_dir is None
