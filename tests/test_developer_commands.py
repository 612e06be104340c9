"""CI proves what the README promises: ``.ci/run`` is the README's test command verbatim plus
the README's developer checks, installs nothing else, and the pre-commit config runs the same
checks."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHECKS = ("ruff check .", "ruff format --check .", "mypy")


def _sh_blocks(markdown: str) -> list[list[str]]:
    return [b.strip().splitlines() for b in re.findall(r"```sh\n(.*?)```", markdown, re.DOTALL)]


def _readme_commands() -> tuple[str, str]:
    """The README's two commands: (demo, tests)."""
    readme = (ROOT / "README.md").read_text()
    firsts = [b[0] for b in _sh_blocks(readme) if b and b[0].startswith("python3 -m venv")]
    assert len(firsts) == 2, firsts
    demo, tests = firsts
    assert demo.endswith("b2gs demo") and tests.endswith("pytest")
    return demo, tests


def _ci_commands() -> list[str]:
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    return [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]


def test_ci_runs_the_readme_test_command_verbatim_then_the_checks() -> None:
    _, tests = _readme_commands()
    cmds = _ci_commands()
    assert cmds[0] == "set -euo pipefail"  # a failing step fails CI
    body = [c for c in cmds if not c.startswith(("set -", "cd "))]
    assert body == [tests, *CHECKS]


def test_ci_installs_nothing_the_readme_command_does_not() -> None:
    _, tests = _readme_commands()
    text = "\n".join(c for c in _ci_commands() if c != tests)
    for installer in ("apt", "pip ", "curl", "wget", "conda", "brew", "npm"):
        assert installer not in text, installer


def test_readme_developer_commands_name_the_same_checks() -> None:
    readme = (ROOT / "README.md").read_text()
    dev = next(b for b in _sh_blocks(readme) if any("ruff" in ln for ln in b))
    text = " ".join(dev)
    for check in (*CHECKS, "pytest"):
        assert check in text, check


def test_pre_commit_runs_the_same_checks() -> None:
    config = (ROOT / ".pre-commit-config.yaml").read_text()
    entries = re.findall(r"^\s+entry: (.+)$", config, re.MULTILINE)
    assert entries == [*CHECKS, "pytest"]
    assert re.search(r"id: pytest\n(?:\s+\w.*\n)*?\s+stages: \[pre-push\]", config)
