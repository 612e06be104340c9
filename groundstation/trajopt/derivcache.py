"""A disk cache for the blocks' symbolic derivatives, and the key their compiled code uses.

Deriving a block (:func:`~groundstation.trajopt.sparse_nlp.derive`: the exact Jacobian and
Hessian, their common subexpressions merged) costs seconds for the 3D model, and the same
blocks come back on every plan. The result depends only on the block function, its chain-rule
``split`` and whether the Hessian is exact, and CasADi serializes an SX function
deterministically: the cache key is the SHA-256 of those serializations (plus CasADi's version
and this format's). Entries are CasADi's own serialization (no pickle), zlib-compressed
(the 3D turn's two big blocks: 22 MB of text, 3.3 MB stored, 50 ms to compress), in
``<b2gs cache dir>/derivatives/<key>.casadi.z``, written atomically; a second build loads
them in milliseconds. The same key names the compiled library in
:mod:`~groundstation.trajopt.jitcache`, so a warm jit build generates no C at all.
"""

from __future__ import annotations

import hashlib
import logging
import time
import zlib
from pathlib import Path

import casadi as ca

from groundstation.errors import ParameterError
from groundstation.fileio import write_atomic
from groundstation.trajopt.result import ProgressFn, Step
from groundstation.trajopt.sparse_nlp import Block, BlockFunctions, derive
from protocols.dialect import cache_dir

#: bump when the entry layout or what :func:`derive` computes changes
FORMAT = 2

log = logging.getLogger(__name__)


def derivative_dir() -> Path:
    return cache_dir() / "derivatives"


def block_key(block: Block, exact_hessian: bool) -> str:
    """What the derivatives of ``block`` depend on, hashed."""
    h = hashlib.sha256(f"b2gs-derivatives {FORMAT} {ca.CasadiMeta.version()} ".encode())
    h.update(b"exact" if exact_hessian else b"no-hessian")
    for fn in (block.fn, *(block.split or ())):
        h.update(fn.serialize().encode())
    return h.hexdigest()[:32]


def entry_path(key: str) -> Path:
    return derivative_dir() / f"{key}.casadi.z"


def cached_derive(
    block: Block, exact_hessian: bool, *, progress: ProgressFn | None = None
) -> tuple[BlockFunctions, str]:
    """``derive(block.fn, exact_hessian, block.split)``, from the cache when it is there;
    also returns the key. A cache entry that cannot be read is an error naming the file.
    ``progress`` hears when a block has to be derived (a first build: seconds for a big
    model)."""
    key = block_key(block, exact_hessian)
    path = entry_path(key)
    if path.exists():
        return _load(path, block.fn), key
    what = f"the {block.name} block's Jacobian{' and Hessian' if exact_hessian else ''}"
    if progress is not None:
        progress(Step(f"deriving {what} (first build; cached)"))
    else:
        log.info("deriving %s (first run only; cached in %s)", what, derivative_dir())
    start = time.perf_counter()
    d = derive(block.fn, exact_hessian, block.split)
    _store(path, d)
    if progress is not None:
        progress(Step(f"derived the {block.name} block in {time.perf_counter() - start:.1f} s"))
    return d, key


def _store(path: Path, d: BlockFunctions) -> None:
    s = ca.StringSerializer()
    s.pack([d.jac, d.grad])
    s.pack(int(d.hess is not None))
    if d.hess is not None and d.hess_sp is not None:
        s.pack(d.hess)
        s.pack(d.hess_sp)
    s.pack(d.jac_sp)
    s.pack(d.grad_sp)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, zlib.compress(s.encode().encode(), 1))  # concurrent builds: last wins


def _load(path: Path, value: ca.Function) -> BlockFunctions:
    try:
        u = ca.StringDeserializer(zlib.decompress(path.read_bytes()).decode())
        jac, grad = u.unpack()
        hess, hess_sp = (u.unpack(), u.unpack()) if u.unpack() else (None, None)
        jac_sp, grad_sp = u.unpack(), u.unpack()
    except Exception as exc:  # zlib.error, UnicodeDecodeError, CasADi's RuntimeError
        raise ParameterError(
            f"the derivative cache entry {path} cannot be read ({exc}); delete it to rebuild"
        ) from exc
    return BlockFunctions(value, jac, grad, hess, jac_sp, grad_sp, hess_sp)


__all__ = ["FORMAT", "block_key", "cached_derive", "derivative_dir", "entry_path"]
