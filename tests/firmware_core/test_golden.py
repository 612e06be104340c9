"""Replay every golden vector file and compare the integer outputs exactly."""

from __future__ import annotations

import json

import pytest

from tests.firmware_core import make_golden
from tests.firmware_core.make_golden import GOLDEN, GOLDEN_DIR


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_outputs_unchanged(name: str) -> None:
    path = GOLDEN_DIR / name
    assert path.exists(), f"{path} missing: run python -m tests.firmware_core.make_golden"
    data = json.loads(path.read_text())
    _, replay = GOLDEN[name]
    got = json.loads(json.dumps(replay(data)))
    expected = data["outputs"]
    assert got.keys() == expected.keys()
    for key in expected:
        if got[key] != expected[key]:
            first = None
            if isinstance(expected[key], list):
                pairs = enumerate(zip(got[key], expected[key], strict=False))
                first = next((i for i, (a, b) in pairs if a != b), None)
            pytest.fail(f"{name}: output {key!r} changed (first difference at index {first})")


def test_golden_flights_cover_the_interesting_states() -> None:
    states = {
        name: set(json.loads((GOLDEN_DIR / name).read_text())["outputs"]["state"])
        for name in ("core_nominal.json", "core_abort.json", "core_timeout.json")
    }
    assert {2, 3, 4, 5} <= states["core_nominal.json"]
    assert {3, 4, 6, 2} <= states["core_abort.json"]
    assert 6 in states["core_timeout.json"]


def test_make_golden_refuses_to_overwrite(capsys: pytest.CaptureFixture[str]) -> None:
    before = (GOLDEN_DIR / "trigger.json").read_bytes()
    assert make_golden.main(["trigger.json"]) == 1
    assert "refusing to overwrite" in capsys.readouterr().err
    assert (GOLDEN_DIR / "trigger.json").read_bytes() == before
