"""Separable NLPs with exact, structure-exploiting derivatives.

A transcription is a sum of small identical pieces: one per interval, one per knot, one for the
boundary. Each :class:`Block` is an SX function of a few decision variables ``z`` (picked out of
the NLP vector ``w`` by an index table), evaluated at ``M`` instances by ``map``. Its constraint
outputs are scattered (added) into rows of the global constraint vector: distinct rows per
instance (a defect), or the same rows for every instance (an integral, summed over intervals).

From each block we build, once and in SX on the local ``z`` only, the value, the sparse local
Jacobian and the local Hessian of ``sigma * cost + lam' g``; the global Jacobian and Hessian of
the Lagrangian are then constant sparse scatter matrices times the mapped local values. Building
costs one symbolic derivative of one interval, whatever the number of knots; evaluating costs
one SX (or compiled) call per instance. The result plugs into ``casadi.nlpsol`` through the
``grad_f`` / ``jac_g`` / ``hess_lag`` options, so the solver never differentiates the big graph.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Block:
    """``fn(z[nz], c[nc]) -> (g[ng], cost[1])`` evaluated at ``M`` instances.

    ``index`` (M, nz): which entries of ``w`` form ``z`` per instance (no repeats within a row).
    ``params`` (M, nc): constants per instance. ``rows`` (M, ng): global constraint row of each
    output per instance (rows may repeat across instances: contributions add up).
    """

    name: str
    fn: ca.Function
    index: np.ndarray
    params: np.ndarray
    rows: np.ndarray
    #: optional ``(inner, outer)`` with ``fn(z, c) == outer(z, c, inner(z, c))``: when ``z``
    #: reaches the expensive part of ``fn`` only through a few intermediates ``y = inner(z,
    #: c)``, the exact Hessian is built by the chain rule through ``y`` (see :func:`derive`)
    split: tuple[ca.Function, ca.Function] | None = None

    @property
    def instances(self) -> int:
        return int(self.index.shape[0])


@dataclass(frozen=True)
class BlockFunctions:
    """The derivative functions of one block (single instance, not mapped)."""

    value: ca.Function  # (z, c) -> (g, cost)
    jac: ca.Function  # (z, c) -> jac_g nonzeros
    grad: ca.Function  # (z, c) -> (cost, grad_cost nonzeros)
    hess: ca.Function | None  # (z, c, lam, sigma) -> upper-triangle nonzeros
    jac_sp: ca.Sparsity
    grad_sp: ca.Sparsity
    hess_sp: ca.Sparsity | None


def derive(
    fn: ca.Function,
    exact_hessian: bool,
    split: tuple[ca.Function, ca.Function] | None = None,
) -> BlockFunctions:
    """Symbolic local derivatives of a block function (SX). With ``split`` (see
    :attr:`Block.split`) the Hessian of the Lagrangian ``L(z, y(z))`` is assembled as
    ``L_zz + L_zy J + J' L_yz + J' L_yy J + sum_i L_{y_i} y_i''`` (``J = dy/dz``): the
    expensive ``L_yy`` then costs one sweep per ``y`` instead of one per entry of ``z``."""
    z = ca.SX.sym("z", fn.numel_in(0))
    c = ca.SX.sym("c", fn.numel_in(1))
    g, cost = fn(z, c)
    jg = ca.jacobian(g, z)
    gc = ca.gradient(cost, z)
    jac = ca.Function(f"{fn.name()}_jac", [z, c], [_nonzeros(jg)], ["z", "c"], ["j"])
    grad = ca.Function(
        f"{fn.name()}_grad", [z, c], [cost, _nonzeros(gc)], ["z", "c"], ["cost", "gc"]
    )
    hess = None
    hess_sp = None
    if exact_hessian:
        lam = ca.SX.sym("lam", g.numel())
        sigma = ca.SX.sym("sigma")
        if split is None:
            lag = sigma * cost + ca.dot(lam, g)
            h = ca.triu(ca.hessian(lag, z)[0])
        else:
            h = ca.triu(_chain_hessian(split, z, c, lam, sigma))
        hess_sp = h.sparsity()
        hess = ca.Function(
            f"{fn.name()}_hess",
            [z, c, lam, sigma],
            [_nonzeros(h)],
            ["z", "c", "lam", "sigma"],
            ["h"],
        )
    return BlockFunctions(fn, jac, grad, hess, jg.sparsity(), gc.sparsity(), hess_sp)


def _chain_hessian(
    split: tuple[ca.Function, ca.Function], z: ca.SX, c: ca.SX, lam: ca.SX, sigma: ca.SX
) -> ca.SX:
    inner, outer = split
    y = inner(z, c)
    ys = ca.SX.sym("y", y.numel())
    g, cost = outer(z, c, ys)
    lag = sigma * cost + ca.dot(lam, g)
    l_yy, l_y = ca.hessian(lag, ys)
    l_zz = ca.hessian(lag, z)[0]
    l_zy = ca.jacobian(ca.gradient(lag, z), ys)
    jy = ca.jacobian(y, z)
    cross = ca.mtimes(l_zy, jy)
    h = l_zz + cross + cross.T + ca.mtimes([jy.T, l_yy, jy])
    for i in range(y.numel()):
        y_zz = ca.hessian(y[i], z)[0]
        if y_zz.nnz():
            h = h + l_y[i] * y_zz
    return ca.substitute(h, ys, y)


def _nonzeros(expr: ca.SX) -> ca.SX:
    """The structural nonzeros of ``expr`` as a dense column (common subexpressions merged:
    symbolic derivatives repeat many products)."""
    return ca.cse(ca.densify(expr.nz[:])) if expr.nnz() else ca.SX(0, 1)


def _scatter(n_out: int, targets: np.ndarray) -> tuple[ca.DM, np.ndarray]:
    """Sparse 0/1 matrix ``A`` (n_out x len(targets)) adding entry t into row targets[t]."""
    cols = np.arange(targets.size)
    sp = ca.Sparsity.triplet(n_out, targets.size, targets.tolist(), cols.tolist())
    return ca.DM(sp, 1.0), cols


@dataclass
class AssembledNlp:
    """The NLP expressions and derivative functions ready for ``casadi.nlpsol``."""

    w: ca.MX
    f: ca.MX
    g: ca.MX
    grad_f: ca.Function
    jac_g: ca.Function
    hess_lag: ca.Function | None


MapFn = Callable[[ca.Function, int], ca.Function]


def _default_map(fn: ca.Function, m: int) -> ca.Function:
    return fn.map(m, "serial")


def assemble(
    nw: int,
    ng: int,
    blocks: Sequence[Block],
    derived: Sequence[BlockFunctions],
    *,
    map_fn: MapFn = _default_map,
) -> AssembledNlp:
    """Build the global ``f``, ``g`` and the ``grad_f``, ``jac_g``, ``hess_lag`` functions."""
    w = ca.MX.sym("w", nw)
    p = ca.MX.sym("p", 0)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)
    f_terms: list[ca.MX] = []
    f_grad_terms: list[ca.MX] = []
    g_total = ca.MX(ng, 1)
    grad_total = ca.MX(nw, 1)
    jac_rows: list[np.ndarray] = []
    jac_cols: list[np.ndarray] = []
    jac_vals: list[ca.MX] = []
    hess_rows: list[np.ndarray] = []
    hess_cols: list[np.ndarray] = []
    hess_vals: list[ca.MX] = []
    for block, d in zip(blocks, derived, strict=True):
        m = block.instances
        z = ca.reshape(w[block.index.ravel().tolist()], block.index.shape[1], m)
        cpar = ca.DM(block.params.T) if block.params.size else ca.DM(0, m)
        gl, cost = map_fn(d.value, m)(z, cpar)
        f_terms.append(ca.sum2(cost))
        if block.rows.size:
            a, _ = _scatter(ng, block.rows.ravel())
            g_total = g_total + ca.mtimes(a, ca.vec(gl))
        jn = map_fn(d.jac, m)(z, cpar)
        cost_g, gcn = map_fn(d.grad, m)(z, cpar)
        f_grad_terms.append(ca.sum2(cost_g))
        # global Jacobian triplets: local nonzero (i, j) of instance k -> (rows[k, i], index[k, j])
        if d.jac_sp.nnz() and block.rows.size:
            li, lj = (np.array(v, dtype=np.int64) for v in d.jac_sp.get_triplet())
            jac_rows.append(block.rows[:, li].ravel())
            jac_cols.append(block.index[:, lj].ravel())
            jac_vals.append(ca.vec(jn))
        if d.grad_sp.nnz():
            gi = np.array(d.grad_sp.get_triplet()[0], dtype=np.int64)
            a, _ = _scatter(nw, block.index[:, gi].ravel())
            grad_total = grad_total + ca.mtimes(a, ca.vec(gcn))
        if d.hess is not None and d.hess_sp is not None and d.hess_sp.nnz():
            lam_loc = (
                ca.reshape(lam_g[block.rows.ravel().tolist()], block.rows.shape[1], m)
                if block.rows.size
                else ca.MX(0, m)
            )
            hn = map_fn(d.hess, m)(z, cpar, lam_loc, ca.repmat(lam_f, 1, m))
            hi, hj = (np.array(v, dtype=np.int64) for v in d.hess_sp.get_triplet())
            r = block.index[:, hi].ravel()
            c = block.index[:, hj].ravel()
            hess_rows.append(np.minimum(r, c))
            hess_cols.append(np.maximum(r, c))
            hess_vals.append(ca.vec(hn))
    f = ca.sum1(ca.vertcat(*f_terms)) if f_terms else ca.MX(0)
    f_g = ca.sum1(ca.vertcat(*f_grad_terms)) if f_grad_terms else ca.MX(0)
    # dense vectors: nlpsol copies a user function's output nonzeros into IPOPT's dense
    # arrays as they come, so a structurally sparse gradient (a variable no block touches, or
    # whose cost derivative is structurally zero) would leave entries unwritten (garbage, NaN)
    # and shift the later ones (e.g. the tf entry) into the wrong slots
    grad_total = ca.densify(grad_total)
    g_total = ca.densify(g_total)
    grad_f = ca.Function("grad_f", [w, p], [f_g, grad_total], ["x", "p"], ["f", "grad_f_x"])
    jac = _sparse_matrix(ng, nw, jac_rows, jac_cols, jac_vals)
    jac_g = ca.Function("jac_g", [w, p], [g_total, jac], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = None
    if any(d.hess is not None for d in derived):
        hess = _sparse_matrix(nw, nw, hess_rows, hess_cols, hess_vals)
        hess_lag = ca.Function(
            "hess_lag",
            [w, p, lam_f, lam_g],
            [hess],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        )
    return AssembledNlp(w, f, g_total, grad_f, jac_g, hess_lag)


def _sparse_matrix(
    nrow: int,
    ncol: int,
    rows: list[np.ndarray],
    cols: list[np.ndarray],
    vals: list[ca.MX],
) -> ca.MX:
    """``sum`` of triplets as an MX sparse matrix (duplicates add up)."""
    if not rows:
        return ca.MX(nrow, ncol)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    v = ca.vertcat(*vals)
    sp, mapping = ca.Sparsity.triplet(nrow, ncol, r.tolist(), c.tolist(), True)
    a = ca.DM(ca.Sparsity.triplet(sp.nnz(), r.size, list(mapping), list(range(r.size))), 1.0)
    return ca.MX(sp, ca.mtimes(a, v))
