"""The derivative cache and the compiled-code cache keyed by it."""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.trajopt import derivcache, jitcache, sparse_nlp
from groundstation.trajopt.sparse_nlp import Block


def _block(k: float = 3.0) -> Block:
    z, c = ca.SX.sym("z", 3), ca.SX.sym("c", 1)
    g = ca.vertcat(ca.sin(z[0]) * z[1] + k * c[0], z[2] ** 3 - z[0] * z[1])
    cost = z[0] ** 2 * z[2]
    fn = ca.Function("blk", [z, c], [g, cost])
    return Block("b", fn, np.zeros((1, 3), dtype=np.int64), np.zeros((1, 1)), np.zeros((1, 2)))


def _values(d: sparse_nlp.BlockFunctions) -> list[np.ndarray]:
    z, c, lam = [0.3, -1.2, 0.7], [0.5], [1.5, -0.4]
    assert d.hess is not None
    return [
        np.asarray(d.jac(z, c)),
        np.asarray(d.grad(z, c)[1]),
        np.asarray(d.hess(z, c, lam, 2.0)),
    ]


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("B2GS_CACHE_DIR", str(tmp_path))
    return tmp_path


def test_a_cached_entry_is_loaded_without_deriving_and_gives_the_same_numbers(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    block = _block()
    fresh = sparse_nlp.derive(block.fn, True)
    first, key = derivcache.cached_derive(block, True)
    assert derivcache.entry_path(key).is_file()
    assert derivcache.entry_path(key).parent == cache / "derivatives"

    def no_derive(*args: object) -> None:
        raise AssertionError("derive() called on a cache hit")

    monkeypatch.setattr(derivcache, "derive", no_derive)
    loaded, key2 = derivcache.cached_derive(_block(), True)  # rebuilt: same serialization
    assert key2 == key
    for a, b, ref in zip(_values(first), _values(loaded), _values(fresh), strict=True):
        np.testing.assert_array_equal(a, ref)
        np.testing.assert_array_equal(b, ref)
    assert loaded.jac_sp == fresh.jac_sp and loaded.hess_sp == fresh.hess_sp


def test_the_key_changes_with_the_function_and_the_hessian_flag(cache: Path) -> None:
    keys = {
        derivcache.block_key(_block(3.0), True),
        derivcache.block_key(_block(4.0), True),
        derivcache.block_key(_block(3.0), False),
    }
    assert len(keys) == 3


def test_an_unreadable_entry_is_an_error_naming_the_file(cache: Path) -> None:
    block = _block()
    path = derivcache.entry_path(derivcache.block_key(block, True))
    path.parent.mkdir(parents=True)
    for junk in (b"not compressed", zlib.compress(b"not a casadi serialization")):
        path.write_bytes(junk)
        with pytest.raises(ParameterError, match=re.escape(str(path))):
            derivcache.cached_derive(block, True)


def test_compiled_code_under_a_key_is_reused_without_generating_c(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    if not jitcache.resolve_jit("auto"):
        pytest.fail("these tests need gcc on PATH (the CI installs it)")
    d, key = derivcache.cached_derive(_block(), True)
    assert d.hess is not None
    fns = [d.jac, d.grad, d.hess]
    compiled = jitcache.compile_functions(fns, key=key)
    assert len(list((cache / "jit").glob("*.so"))) == 1

    def no_source(*args: object) -> str:
        raise AssertionError("C generated on a warm build")

    monkeypatch.setattr(jitcache, "_source", no_source)
    again = jitcache.compile_functions(fns, key=key)
    compiled_d = sparse_nlp.BlockFunctions(
        d.value, again[0], again[1], again[2], d.jac_sp, d.grad_sp, d.hess_sp
    )
    for a, ref in zip(_values(compiled_d), _values(d), strict=True):
        np.testing.assert_allclose(a, ref, rtol=1e-14)
    assert [f.name() for f in compiled] == [f.name() for f in fns]


def test_jit_auto_follows_the_compiler_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    assert jitcache.resolve_jit(True) is True and jitcache.resolve_jit(False) is False
    monkeypatch.setenv("PATH", "")
    assert jitcache.resolve_jit("auto") is False
    with pytest.raises(ParameterError, match="'sometimes'"):
        jitcache.resolve_jit("sometimes")
