"""Fixtures: the core's ELF built by each toolchain, and an uncounted batch machine with the
test-only SDRAM window mapped.

Every test that takes ``arm_build``, ``arm_image`` or ``batch`` runs once per toolchain:
``[zig]`` (the ziglang wheel of the test extra, found without looking at GCC) always, and
``[gcc]`` where arm-none-eabi-gcc is installed; without it the ``[gcc]`` copies are skipped
with a reason naming the missing compiler (the ``[zig]`` copies still run everything). A
missing zig is an error, not a skip: the test extra installs it (``tests/arm/toolchains.py``).
"""

from __future__ import annotations

import pytest

from firmware_emulator.arm.build import ArmBuild, build
from firmware_emulator.arm.elf import ElfImage, read_elf
from tests.arm.harness import Batch
from tests.arm.toolchains import TOOLCHAINS, require


@pytest.fixture(scope="session", params=TOOLCHAINS)
def arm_build(request: pytest.FixtureRequest) -> ArmBuild:
    return build(toolchain=require(request.param))


@pytest.fixture(scope="session")
def arm_image(arm_build: ArmBuild) -> ElfImage:
    return read_elf(arm_build.elf)


@pytest.fixture(scope="session")
def batch(arm_image: ElfImage) -> Batch:
    return Batch(arm_image)
