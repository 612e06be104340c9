"""The Cortex-M4 cross-compilers the C core builds with: GNU Arm GCC, or zig cc from PyPI.

GCC (``arm-none-eabi-gcc``, or ``$B2_ARM_GCC``) is used where it is installed: the real
board's firmware is built with it, and the figures in docs/arm_core.md are first of all its.
Without it, ``zig cc`` from the ``ziglang`` wheel (clang, LLD and compiler-rt, installed by
the ``arm`` and ``test`` extras) builds the same sources for ``thumb-freestanding-eabihf``
with ``-mcpu=cortex_m4``. ``$B2_ARM_TOOLCHAIN=gcc`` or ``=zig`` insists on one of them.

What each needs to build the same integer-only core:

* **Wrap-around**: ``-fwrapv`` for both (clang implements GCC's flag).
* **No FPU use**: GCC needs ``-mgeneral-regs-only`` (without it GCC 12 moves 64-bit data
  through ``d7``). Zig's ``cortex_m4`` CPU has no FPU feature at all, so clang cannot emit a
  VFP instruction, and a ``float`` in the sources would become an ``__aeabi_f*`` call (which
  a test refuses). The build's disassembly check holds for both.
* **64-bit division** (``__aeabi_ldivmod``/``__aeabi_uldivmod``): libgcc (``-lgcc``) for GCC,
  zig's compiler-rt (built for the target, linked without ``-nostdlib``) for zig.
* **Keeping the runner's entry points**: zig links with ``--gc-sections``; the linker script
  keeps every ``b2_*`` section, and ``--entry=b2_reset`` replaces zig's default ``_start``.
* **The map**: both linkers print it with ``--print-map``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

GCC_ENV = "B2_ARM_GCC"
TOOLCHAIN_ENV = "B2_ARM_TOOLCHAIN"
DEFAULT_GCC = "arm-none-eabi-gcc"
NAMES = ("gcc", "zig")

#: Both compilers: C11, -O2, wrap-around, no common symbols, every warning an error.
COMMON_FLAGS: tuple[str, ...] = (
    "-O2", "-std=c11", "-ffreestanding", "-fwrapv", "-fno-common", "-fno-strict-aliasing",
    "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion", "-g",
)  # fmt: skip
GCC_FLAGS: tuple[str, ...] = (
    "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-nostdlib",
    # Without this GCC moves 64-bit data through d-registers (VLDR/VSTR): FPU use in an
    # integer-only core. It also makes any float in the sources a compile error.
    "-mgeneral-regs-only",
    # startup.c's memcpy/memset loops must not be turned back into calls to themselves.
    "-fno-tree-loop-distribute-patterns",
)  # fmt: skip
GCC_LINK: tuple[str, ...] = ("-Wl,--no-warn-rwx-segments", "-lgcc")
ZIG_FLAGS: tuple[str, ...] = (
    "-target", "thumb-freestanding-eabihf", "-mcpu=cortex_m4",
    "-ffunction-sections", "-fdata-sections",  # so --gc-sections drops unused compiler-rt
    "-fno-unwind-tables", "-fno-asynchronous-unwind-tables",  # no .ARM.exidx in flash
)  # fmt: skip
ZIG_LINK: tuple[str, ...] = ("-Wl,--entry=b2_reset",)


class CrossCompilerNotFoundError(FileNotFoundError):
    """No Cortex-M4 cross-compiler: neither arm-none-eabi-gcc nor the ziglang package."""


@dataclass(frozen=True, slots=True)
class Toolchain:
    """One cross-compiler driver with the flags that build the core with it."""

    name: str  # "gcc" or "zig"
    driver: tuple[str, ...]  # ("/usr/bin/arm-none-eabi-gcc",) or ("/.../ziglang/zig", "cc")
    cflags: tuple[str, ...]
    link: tuple[str, ...]  # after the sources: linker options and the runtime library

    @property
    def binary(self) -> Path:
        return Path(self.driver[0])

    def identity(self) -> str:
        """What the cache key holds of the compiler: its resolved path, size and mtime."""
        path = self.binary.resolve()
        st = path.stat()
        return f"{self.name} {path}:{st.st_size}:{st.st_mtime_ns}"

    def version(self) -> str:
        """One line naming the compiler, e.g. ``arm-none-eabi-gcc 12.2.1 20221205`` or
        ``zig cc 0.17.1 (clang 22.1.8)``."""
        first = _run([*self.driver, "--version"]).splitlines()[0]
        if self.name == "zig":
            zig = _run([str(self.binary), "version"]).strip()
            return f"zig cc {zig} ({first.replace(' version', '')})"
        return f"{self.binary.name} {first.rsplit(')', 1)[-1].strip()}"


def _run(cmd: list[str]) -> str:
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


def gcc() -> Toolchain | None:
    """GNU Arm GCC from PATH (``$B2_ARM_GCC`` names another), or None."""
    found = shutil.which(os.environ.get(GCC_ENV, DEFAULT_GCC))
    if found is None:
        return None
    return Toolchain("gcc", (found,), COMMON_FLAGS + GCC_FLAGS, GCC_LINK)


def zig_binary() -> Path | None:
    """The ``zig`` executable of the installed ``ziglang`` wheel, or None."""
    try:
        import ziglang  # noqa: PLC0415  (an optional dependency: the arm and test extras)
    except ModuleNotFoundError:
        return None
    path = Path(ziglang.__file__).with_name("zig")
    return path if path.is_file() else None


def zig() -> Toolchain | None:
    """``zig cc`` from the ziglang wheel, or None."""
    binary = zig_binary()
    if binary is None:
        return None
    return Toolchain("zig", (str(binary), "cc"), COMMON_FLAGS + ZIG_FLAGS, ZIG_LINK)


def _missing(name: str) -> str:
    if name == "gcc":
        return (
            f"{os.environ.get(GCC_ENV, DEFAULT_GCC)} not found on PATH "
            f"(Debian/Ubuntu: apt-get install gcc-arm-none-eabi; or set ${GCC_ENV})"
        )
    return (
        "zig cc not available: the ziglang package is not installed "
        "(pip install ziglang, or the arm extra: pip install -e '.[arm]')"
    )


def find_toolchain(name: str | None = None) -> Toolchain:
    """The toolchain named (``"gcc"``, ``"zig"``), else ``$B2_ARM_TOOLCHAIN``'s, else GCC
    if installed, else zig. CrossCompilerNotFoundError names what is missing and how to get
    it."""
    name = name or os.environ.get(TOOLCHAIN_ENV) or None
    if name is not None and name not in NAMES:
        raise CrossCompilerNotFoundError(
            f"unknown ARM toolchain {name!r} (${TOOLCHAIN_ENV}): use one of {', '.join(NAMES)}"
        )
    for candidate in (name,) if name else NAMES:
        found = gcc() if candidate == "gcc" else zig()
        if found is not None:
            return found
    if name is not None:
        raise CrossCompilerNotFoundError(f"the ARM core's cross-compiler: {_missing(name)}")
    raise CrossCompilerNotFoundError(
        "the ARM core needs a Cortex-M4 cross-compiler and found none: "
        f"{_missing('gcc')}; {_missing('zig')}, or pip install -e '.[test]'"
    )
