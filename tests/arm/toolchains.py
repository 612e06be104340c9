"""The toolchains the ARM tests build with: zig always (the test extra installs it), GCC where
arm-none-eabi-gcc is installed (else a skip naming the missing compiler)."""

from __future__ import annotations

import pytest

from firmware_emulator.arm.toolchain import CrossCompilerNotFoundError, Toolchain, find_toolchain

TOOLCHAINS = ("gcc", "zig")


def require(name: str) -> Toolchain:
    """The toolchain ``name``; for GCC where it is absent, a skip naming why. A missing zig is
    an error: the test extra installs it."""
    try:
        return find_toolchain(name)
    except CrossCompilerNotFoundError as exc:
        if name == "gcc":
            pytest.skip(f"GCC build not tested here: {exc}")
        raise
