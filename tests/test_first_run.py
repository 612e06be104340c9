"""A first run says what it is compiling while it compiles: each slow first-run step (the
dialect's bindings, a block's derivatives, CasADi's C code, the ARM core) logs one line when
it starts, ``b2gs`` prints the packages' records on stderr while a command runs, and a warm
cache says nothing."""

from __future__ import annotations

import logging
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from firmware_emulator.arm.build import build
from firmware_emulator.arm.toolchain import find_toolchain
from groundstation.cli.main import log_to_stderr, main
from groundstation.trajopt import derivcache, jitcache
from groundstation.trajopt.sparse_nlp import Block


@pytest.fixture()
def cold(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty b2gs cache (dialect bindings, derivatives, jit code) and ARM build cache."""
    monkeypatch.setenv("B2GS_CACHE_DIR", str(tmp_path / "b2gs"))
    monkeypatch.setenv("B2GS_ARM_CACHE", str(tmp_path / "arm"))
    return tmp_path


def test_b2gs_says_it_generates_the_bindings_on_a_cold_cache_only(
    cold: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dialect", "path"]) == 0
    first = capsys.readouterr()
    line = "generating the b2 dialect's pymavlink bindings into "
    assert line in first.err and "(first run only)" in first.err
    assert str(cold / "b2gs" / "dialects") in first.err
    assert main(["dialect", "path"]) == 0
    assert line not in capsys.readouterr().err  # warm: nothing to say
    assert not logging.getLogger("protocols").handlers  # only while the command ran


def test_log_to_stderr_writes_to_the_stderr_of_the_moment(
    capsys: pytest.CaptureFixture[str],
) -> None:
    log = logging.getLogger("groundstation.trajopt.jitcache")
    log.info("before")
    with log_to_stderr():
        log.info("compiling something (first run only)")
        log.debug("not shown")
    log.info("after")
    assert capsys.readouterr().err == "compiling something (first run only)\n"


def _block() -> Block:
    z, c = ca.SX.sym("z", 2), ca.SX.sym("c", 1)
    fn = ca.Function("toy", [z, c], [ca.vertcat(z[0] * z[1] + c[0]), z[0] ** 2])
    return Block("toy", fn, np.zeros((1, 2), dtype=np.int64), np.zeros((1, 1)), np.zeros((1, 1)))


def test_derivatives_and_compiled_code_say_so_when_made(
    cold: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="groundstation")
    d, key = derivcache.cached_derive(_block(), True)
    assert (
        f"deriving the toy block's Jacobian and Hessian (first run only; cached in {cold}"
        in caplog.text
    )
    jitcache.compile_functions([d.jac, d.grad], key=key)
    assert "compiling toy_jac toy_grad (" in caplog.text
    assert "kB of C, gcc -O0) (first run only; cached in" in caplog.text
    caplog.clear()
    derivcache.cached_derive(_block(), True)
    jitcache.compile_functions([d.jac, d.grad], key=key)
    assert caplog.text == ""  # warm: both from the cache, silently


def test_the_arm_build_names_its_compiler_when_it_compiles(
    cold: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="firmware_emulator")
    b = build(toolchain=find_toolchain("zig"))
    assert caplog.messages == [f"building the ARM core (firmware_emulator/c) with {b.compiler}"]
    caplog.clear()
    assert build(toolchain=find_toolchain("zig")) == b
    assert caplog.messages == []
