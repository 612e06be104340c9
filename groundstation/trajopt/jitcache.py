"""Compile CasADi functions to a shared library once, cached by a hash of the generated C.

The cache lives in ``<b2gs cache dir>/jit/<hash>.so`` (``$B2GS_CACHE_DIR`` or
``~/.cache/b2gs``). A second build of the same problem loads the compiled library instead of
calling the compiler again.
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

from groundstation.errors import ParameterError
from groundstation.fileio import atomic_path
from protocols.dialect import cache_dir

#: -O0 compiles ~8x faster than -O1 and runs ~6x faster than CasADi's SX virtual machine
#: (-O1: another 2x faster at run time); see bench/collocation_bench.py.
DEFAULT_OPTIMIZATION = "-O0"

log = logging.getLogger(__name__)


def jit_dir() -> Path:
    return cache_dir() / "jit"


def resolve_jit(jit: bool | str, compiler: str = "gcc") -> bool:
    """``jit=True``/``False`` as given; ``"auto"`` compiles when ``compiler`` is on PATH (a
    machine with only Python falls back to CasADi's virtual machine: same results, slower)."""
    if isinstance(jit, bool):
        return jit
    if jit == "auto":
        return shutil.which(compiler) is not None
    raise ParameterError(f"jit must be True, False or 'auto', not {jit!r}")


def compile_functions(
    functions: Sequence[ca.Function],
    compiler: str = "gcc",
    optimization: str = DEFAULT_OPTIMIZATION,
    key: str | None = None,
    on_compile: Callable[[str], None] | None = None,
) -> list[ca.Function]:
    """Return ``functions`` as compiled ``casadi.external`` functions (same names, same I/O).

    The library is named by a hash of the generated C, or, when the caller passes ``key``
    (a hash that already determines ``functions``, e.g. :func:`derivcache.block_key`), by
    that key: a warm build then loads the library without generating the C. ``on_compile``
    is told (one line) before and after the compiler runs: the slow step of a first build."""
    flags = (optimization, "-fPIC", "-shared")
    cc = shutil.which(compiler)
    if cc is None:
        raise ParameterError(f"jit=True needs a C compiler; {compiler!r} is not on PATH")
    names = " ".join(fn.name() for fn in functions)
    salt = " ".join(flags) + compiler + ca.CasadiMeta.version()
    source = None
    if key is None:
        source = _source(functions)
        digest = hashlib.sha256((source + salt).encode()).hexdigest()
    else:
        digest = hashlib.sha256(f"{key} {names} {salt}".encode()).hexdigest()
    target = jit_dir() / f"{digest[:24]}.so"
    if not target.exists():
        source = source if source is not None else _source(functions)
        what = f"{names} ({len(source) // 1024} kB of C, {compiler} {optimization})"
        if on_compile is not None:
            on_compile(f"compiling {what}; first build only, cached")
        else:
            log.info("compiling %s (first run only; cached in %s)", what, jit_dir())
        start = time.perf_counter()
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp, atomic_path(target) as out:
            src = Path(tmp) / "b2gs_jit.c"
            src.write_text(source)
            proc = subprocess.run(
                [cc, *flags, str(src), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
                check=False,
            )
            if proc.returncode != 0:
                raise ParameterError(
                    f"compiling the collocation functions failed: {proc.stderr.strip()[:500]}"
                )
        if on_compile is not None:
            on_compile(f"compiled in {time.perf_counter() - start:.1f} s")
    return [ca.external(fn.name(), str(target)) for fn in functions]


def _source(functions: Sequence[ca.Function]) -> str:
    gen = ca.CodeGenerator("b2gs_jit", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    return str(gen.dump())
