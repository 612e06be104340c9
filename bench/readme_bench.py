"""The README's two commands, timed as a new user runs them: each in a fresh clone of this
repository's HEAD, in a fresh venv (prints one JSON object).

* ``demo``: the first command with a cold cache (``HOME`` is a new empty directory, so
  ``~/.cache/b2gs``, zig's and matplotlib's caches are all absent; pip's own download cache is
  kept, ``$PIP_CACHE_DIR``, so the figure is not a measure of the network). Its stderr lines
  are kept with their times: the first-run steps say what they compile.
* ``tests``: the second command with the caches as they are (the issue's "warm caches").

Each command is split where the README's line hands over from set-up to the run (``&& b2gs
demo``, ``&& pytest``), and both parts are timed. The load average before and after is in
the JSON: the figures mean little on a busy machine.

    python bench/readme_bench.py [--only demo|tests] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent


def readme_commands() -> dict[str, str]:
    """The README's two command lines (the ``sh`` blocks that start with ``python3 -m venv``)."""
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```sh\n(python3 -m venv[^\n]*)\n```", text)
    if len(blocks) != 2:
        raise SystemExit(f"expected the README's two commands, found {blocks}")
    return {"demo": blocks[0], "tests": blocks[1]}


def split(command: str, run: str) -> tuple[str, str]:
    setup, sep, tail = command.rpartition(f" && {run}")
    if not sep or tail:
        raise SystemExit(f"the README command does not end with '&& {run}': {command}")
    return setup, run


def timed(script: str, cwd: Path, env: dict[str, str]) -> tuple[float, str, str, int]:
    t0 = time.monotonic()
    proc = subprocess.run(
        ["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, check=False
    )
    return time.monotonic() - t0, proc.stdout, proc.stderr, proc.returncode


def clone(into: Path) -> Path:
    dest = into / "clone"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(REPO), str(dest)], check=True)
    return dest


def run(which: str, work: Path) -> dict[str, Any]:
    command = readme_commands()[which]
    setup, go = split(command, "b2gs demo" if which == "demo" else "pytest")
    repo = clone(work / which)
    env = dict(os.environ)
    env.pop("VIRTUAL_ENV", None)
    if which == "demo":
        pip_cache = env.get("PIP_CACHE_DIR") or str(Path.home() / ".cache" / "pip")
        home = work / "demo-home"
        home.mkdir()
        env.update(HOME=str(home), PIP_CACHE_DIR=pip_cache)
        for var in ("XDG_CACHE_HOME", "B2GS_CACHE_DIR", "B2GS_ARM_CACHE", "ZIG_GLOBAL_CACHE_DIR"):
            env.pop(var, None)
    setup_s, _, setup_err, rc = timed(setup, repo, env)
    if rc != 0:
        raise SystemExit(f"{which}: set-up failed ({rc}):\n{setup_err[-2000:]}")
    run_s, out, err, rc = timed(f". .venv/bin/activate && {go}", repo, env)
    result: dict[str, Any] = {
        "command": command,
        "setup_s": round(setup_s, 1),
        "run_s": round(run_s, 1),
        "total_s": round(setup_s + run_s, 1),
        "exit": rc,
    }
    if which == "demo":
        result["cold_cache"] = True
        result["stderr"] = err.strip().splitlines()
    else:
        tail = [ln for ln in out.strip().splitlines() if re.search(r"\d+ (passed|failed)", ln)]
        result["summary"] = tail[-1] if tail else out.strip().splitlines()[-3:]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=("demo", "tests"))
    parser.add_argument("--keep", action="store_true", help="keep the clones (path printed)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="b2gs-readme-bench-"))
    out: dict[str, Any] = {"bench": "readme", "cpus": os.cpu_count()}
    out["commit"] = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.strip()
    out["load_before"] = os.getloadavg()
    try:
        for which in ("demo", "tests"):
            if args.only in (None, which):
                out[which] = run(which, work)
    finally:
        out["load_after"] = os.getloadavg()
        if args.keep:
            out["work_dir"] = str(work)
        else:
            shutil.rmtree(work)
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    main()
