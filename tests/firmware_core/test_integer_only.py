"""The control path is integer-only: no float literals, float() calls, true division or math.

Checked on the source (AST) of every core module. Exempt: ``baro_table.py`` (builds the flash
table once at import), ``driver.py`` (the driver edge) and, in ``fixedpoint.py``, the body
of ``f32_to_q`` (the conversion helper).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from firmware_emulator import core

CORE_DIR = Path(core.__file__).parent
EXEMPT_MODULES = {"baro_table.py", "driver.py"}
EXEMPT_FUNCTIONS = {("fixedpoint.py", "f32_to_q")}
MODULES = sorted(p.name for p in CORE_DIR.glob("*.py") if p.name not in EXEMPT_MODULES)


def float_uses(path: Path, source: str | None = None) -> list[str]:
    tree = ast.parse(path.read_text() if source is None else source, filename=str(path))
    exempt = {f for (m, f) in EXEMPT_FUNCTIONS if m == path.name}
    problems: list[str] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.FunctionDef) and node.name in exempt:
            return
        if isinstance(node, ast.Constant) and isinstance(node.value, (float, complex)):
            problems.append(f"line {node.lineno}: float literal {node.value!r}")
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in {"float", "round", "complex"}
        ):
            problems.append(f"line {node.lineno}: call to {node.func.id}()")
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.Div):
            problems.append(f"line {node.lineno}: true division '/'")
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names]
            mod = getattr(node, "module", None) or ""
            if "math" in names or mod == "math" or "numpy" in names or mod.startswith("numpy"):
                problems.append(f"line {node.lineno}: imports math/numpy")
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return problems


def test_the_check_finds_float_uses() -> None:
    bad = (
        "import math\n"
        "def f(x: int) -> int:\n"
        "    y = x * 0.5\n"
        "    z = float(x)\n"
        "    return x / 2\n"
        "def f32_to_q(x: float) -> int:\n"
        "    return int(x * 1.5)\n"
    )
    found = float_uses(Path("pd.py"), bad)
    assert len(found) == 5, found
    assert any("float literal 1.5" in p for p in found)
    assert any("float literal 0.5" in p for p in found)
    assert any("float()" in p for p in found)
    assert any("true division" in p for p in found)
    assert any("imports math" in p for p in found)
    # the exemption is per module: in fixedpoint.py the f32_to_q body is not checked
    in_fixedpoint = float_uses(Path("fixedpoint.py"), bad)
    assert len(in_fixedpoint) == 4
    assert not any("1.5" in p for p in in_fixedpoint)


@pytest.mark.parametrize("module", MODULES)
def test_core_module_uses_no_floats(module: str) -> None:
    problems = float_uses(CORE_DIR / module)
    if module == "fixedpoint.py":
        # the module imports math/numpy for f32_to_q only
        problems = [p for p in problems if "imports math/numpy" not in p]
    assert problems == []


def test_expected_modules_are_checked() -> None:
    assert {"pd.py", "baro.py", "trigger.py", "controller.py", "state_machine.py"} <= set(MODULES)
