"""Fixtures: the core's ELF (built on first use; a missing cross-compiler is an error, not a
skip) and an uncounted batch machine with the test-only SDRAM window mapped."""

from __future__ import annotations

import pytest

from firmware_emulator.arm.build import ArmBuild, build
from firmware_emulator.arm.elf import ElfImage, read_elf
from tests.arm.harness import Batch


@pytest.fixture(scope="session")
def arm_build() -> ArmBuild:
    return build()  # raises CrossCompilerNotFoundError naming arm-none-eabi-gcc when absent


@pytest.fixture(scope="session")
def arm_image(arm_build: ArmBuild) -> ElfImage:
    return read_elf(arm_build.elf)


@pytest.fixture(scope="session")
def batch(arm_image: ElfImage) -> Batch:
    return Batch(arm_image)
