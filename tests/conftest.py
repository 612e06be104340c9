"""Suite-wide: the run's header names the ARM core's cross-compilers found on this machine,
so a CI log says which compiler built the images the ARM tests checked."""

from __future__ import annotations

import pytest

from firmware_emulator.arm.toolchain import gcc, zig


def pytest_report_header(config: pytest.Config) -> str:
    found = [f"{tc.name}: {tc.version()}" for tc in (gcc(), zig()) if tc is not None]
    return "ARM core toolchains: " + ("; ".join(found) or "none found")
