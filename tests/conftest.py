"""Suite-wide: the run's header names the ARM core's cross-compilers found on this machine
(so a CI log says which compiler built the images the ARM tests checked), and under
pytest-xdist the tests that share an expensive fixture run on one worker."""

from __future__ import annotations

import pytest

from firmware_emulator.arm.toolchain import gcc, zig

#: tests/arm's session fixtures are ELF images from the build cache (a tenth of a second
#: each): its tests are not grouped by them, only each test with its other toolchain's copy
SPREAD = ("tests/arm",)
TOOLCHAIN_FIXTURE = "arm_build"


def pytest_report_header(config: pytest.Config) -> str:
    found = [f"{tc.name}: {tc.version()}" for tc in (gcc(), zig()) if tc is not None]
    return "ARM core toolchains: " + ("; ".join(found) or "none found")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Give each test that uses a module- or session-scoped fixture of the suite (a plan, a
    compiled plant, a flown flight) an xdist group: its module for module-scoped fixtures, the
    fixture for session-scoped ones (the widest if several). With ``--dist loadgroup`` one
    worker then runs all of a group's tests and builds the fixture once, where spreading them
    would build it once per worker. The ``[gcc]`` and ``[zig]`` copies of an ARM test form one
    group, so the Python results they share (cached in the test module) are computed once.
    Other tests stay ungrouped."""
    for item in items:
        if not isinstance(item, pytest.Function):
            continue
        params = getattr(item, "callspec", None)
        if params is not None and TOOLCHAIN_FIXTURE in params.params:
            others = sorted(
                (k, repr(v)) for k, v in params.params.items() if k != TOOLCHAIN_FIXTURE
            )
            item.add_marker(pytest.mark.xdist_group(f"{item.nodeid.partition('[')[0]}{others}"))
            continue
        shared = sorted(  # a module's fixtures: one group per module
            (d.scope != "session", d.baseid if d.scope == "module" else f"{d.baseid}::{name}")
            for name, defs in item._fixtureinfo.name2fixturedefs.items()
            for d in defs[-1:]
            if d.scope in ("module", "package", "session")
            and d.baseid.startswith("tests/")
            and not d.baseid.startswith(SPREAD)
        )
        if shared:
            item.add_marker(pytest.mark.xdist_group(shared[0][1]))
