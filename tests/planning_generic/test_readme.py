"""The README's "Planning for your own system" example, run as it is written there."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).parents[2] / "README.md"


def test_the_readme_example_runs() -> None:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Planning for your own system", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert len(blocks) == 1, "the section holds one python example"
    out = io.StringIO()
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], str(README), "exec"), namespace)
    printed = out.getvalue().splitlines()
    assert len(printed) == 2
    cost, tf = (float(v) for v in printed[0].split()[:2])
    assert 1.0 <= tf <= 6.0 and cost > 2.0 * tf  # the time cost plus some effort
    summary = namespace["finer"]
    assert getattr(summary, "success", False)
    assert "'max_deviation'" in printed[1] and "'integrator': 'cvodes'" in printed[1]
