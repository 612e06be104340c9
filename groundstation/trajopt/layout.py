"""The Hermite-Simpson NLP layout: variables, constraint rows, blocks and named groups.

Variables (stage-wise): ``w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, (tf)]``. Constraint rows:
per interval ``[zeta (nx), midpoint path groups]``, then per knot the path groups, then the
integral groups (one set of rows, summed over intervals), then the boundary groups.

The block functions do not depend on the number of knots: each interval (and knot) gets its
normalized position ``s_k = k / (N - 1)`` and width ``ds = 1 / (N - 1)`` as constants, with
``t_k = t0 + s_k (tf - t0)`` and ``h = ds (tf - t0)``. A problem solved on several grids
(a refinement, a search over knot counts) derives, and compiles, its blocks once.

The pieces shared with the implicit transcription (:mod:`groundstation.trajopt.implicit`)
are public here: :class:`IntervalSymbols` (the quadratures of integral constraints and
costs), :func:`boundary_block`, :func:`column` and the block constants; the rows' names and
bounds are :mod:`groundstation.trajopt.rows`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.constraints import ConstraintGroup
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import ConstraintViolation
from groundstation.trajopt.rows import GroupSplit, NamedRows, bounds_vectors, name_groups
from groundstation.trajopt.sparse_nlp import Block


def column(expr: Any) -> ca.SX:
    """Any CasADi or numeric expression as an SX column vector."""
    return ca.vec(ca.SX(expr))


def interval_params(knots: int) -> np.ndarray:
    """``(N-1, 2)``: the constants ``(s_k, ds)`` of each interval block instance."""
    ds = 1.0 / (knots - 1)
    return np.column_stack([np.arange(knots - 1) * ds, np.full(knots - 1, ds)])


def knot_params(knots: int) -> np.ndarray:
    """``(N, 2)``: the constants ``(s_k, ds)`` of each knot block instance."""
    ds = 1.0 / (knots - 1)
    return np.column_stack([np.arange(knots) * ds, np.full(knots, ds)])


@dataclass(frozen=True)
class IntervalSymbols:
    """The symbols of one interval: its knots ``(x_k, u_k, t_k)``, ``(x_k1, u_k1, t_k1)``, its
    midpoint ``(x_m, u_m, t_m)`` (symbols: the block composes them, see
    :attr:`~groundstation.trajopt.sparse_nlp.Block.split`), its width ``h`` and the horizon."""

    xk: ca.SX
    uk: ca.SX
    tk: ca.SX
    xk1: ca.SX
    uk1: ca.SX
    tk1: ca.SX
    xm: ca.SX
    um: ca.SX
    tm: ca.SX
    h: ca.SX
    t0: float
    tf: Any

    def quad(self, fn: Callable[..., Any], rule: str) -> ca.SX:
        """The interval's share of ``integral fn(x, u, t) dt`` by the trapezoid rule on the
        knots or Simpson's rule through the midpoint."""
        a, b = column(fn(self.xk, self.uk, self.tk)), column(fn(self.xk1, self.uk1, self.tk1))
        if rule == "simpson":
            return self.h / 6 * (a + 4 * column(fn(self.xm, self.um, self.tm)) + b)
        return self.h / 2 * (a + b)

    def integrals(self, groups: list[ConstraintGroup]) -> list[ca.SX]:
        """Each integral group's contribution of this interval (windowed: in proportion to
        the interval's overlap with the window; averaged: divided by the window length)."""
        out = []
        for grp in groups:
            val = self.quad(grp.fn, grp.quadrature)
            if grp.window is not None:
                ta, tb = grp.window.bounds(self.t0, self.tf)
                overlap = ca.fmax(0, ca.fmin(tb, self.tk1) - ca.fmax(ta, self.tk)) / self.h
                val = overlap * val
                length = tb - ta
            else:
                length = self.tf - self.t0
            out.append(val / length if grp.average else val)
        return out

    def cost(self, ocp: OptimalControlProblem) -> ca.SX:
        total = ca.SX(0)
        for term in ocp.costs:
            total += term.weight * self.quad(term.fn, term.quadrature)[0]
        return total


def boundary_block(
    ocp: OptimalControlProblem,
    groups: list[ConstraintGroup],
    *,
    name: str,
    stride: int,
    knots: int,
    tf: Any,
    tf_in: list[ca.SX],
    first_row: int,
) -> Block | None:
    """The block of the boundary groups and the terminal costs (``x_0``, ``x_{N-1}``, ``tf``)."""
    if not groups and not ocp.terminal:
        return None
    nx = ocp.nx
    x0s, xfs = ca.SX.sym("x0", nx), ca.SX.sym("xf", nx)
    gb = ca.vertcat(*[column(g.fn(x0s, xfs, ca.SX(ocp.t0), tf)) for g in groups])
    cb = ca.SX(0)
    for terminal in ocp.terminal:
        cb += ca.SX(terminal(xfs, tf))[0]
    fn = ca.Function(name, [ca.vertcat(x0s, xfs, *tf_in), ca.SX.sym("c", 0)], [gb, cb])
    last = (knots - 1) * stride
    tf_idx = [knots * stride] if tf_in else []
    idx = np.array([list(range(nx)) + list(range(last, last + nx)) + tf_idx], dtype=np.int64)
    rows = (first_row + np.arange(GroupSplit.size(groups)))[None, :].astype(np.int64)
    return Block("boundary", fn, idx, np.zeros((1, 0)), rows)


@dataclass
class Layout:
    ocp: OptimalControlProblem
    knots: int
    nw: int
    ng: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    blocks: list[Block] = field(default_factory=list)
    named: list[NamedRows] = field(default_factory=list)
    interval_fn: ca.Function | None = None
    lifted: bool = False

    @property
    def stride(self) -> int:
        return self.ocp.nx * (2 if self.lifted else 1) + self.ocp.nu

    def pack(self, x: np.ndarray, u: np.ndarray, tf: float) -> np.ndarray:
        parts = [x, u]
        if self.lifted:  # the knot derivatives F_k start consistent with the guess
            t = self.times(tf)
            parts.append(np.asarray(self.ocp.f.map(self.knots)(x.T, u.T, t[None, :])).T)
        xu = np.hstack(parts).ravel()
        return np.concatenate([xu, [tf]]) if self.ocp.free_time else xu

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        n, nx = self.knots, self.ocp.nx
        xu = w[: n * self.stride].reshape(n, self.stride)
        tf = float(w[-1]) if self.ocp.free_time else float(self.ocp.tf_guess)
        return xu[:, :nx].copy(), xu[:, nx : nx + self.ocp.nu].copy(), tf

    def times(self, tf: float) -> np.ndarray:
        return np.linspace(self.ocp.t0, tf, self.knots)

    def variable_bounds(self, tf: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(lbx, ubx)`` for one solve; with ``tf`` (free-time problems only) the final time
        is pinned there for that solve, the layout itself unchanged."""
        if tf is None:
            return self.lbx, self.ubx
        lo, hi = self.ocp.tf_bounds
        if not self.ocp.free_time or not lo <= tf <= hi:
            raise ParameterError(f"tf={tf} can only pin a free final time within [{lo}, {hi}]")
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lbx[-1] = ubx[-1] = tf
        return lbx, ubx

    def max_violation(self, w: np.ndarray, g: np.ndarray) -> float:
        vg = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        vx = np.maximum(np.maximum(self.lbx - w, w - self.ubx), 0.0)
        return float(max(vg.max(initial=0.0), vx.max(initial=0.0)))

    def violations(self, w: np.ndarray, g: np.ndarray, tol: float) -> list[ConstraintViolation]:
        """Every named group whose largest violation exceeds ``tol``, worst first."""
        vg = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        vx = np.maximum(np.maximum(self.lbx - w, w - self.ubx), 0.0)
        t = self.times(self.unpack(w)[2])
        out = []
        for item in self.named:
            if item.rows.size == 0:
                continue
            v = (vx if item.is_bound else vg)[item.rows]
            i = int(np.argmax(v))
            if v[i] > tol:
                out.append(ConstraintViolation(item.name, float(v[i]), item.where(i, t)))
        return sorted(out, key=lambda c: -c.max_violation)

    def report_function(self, map_fn: Callable[[ca.Function, int], ca.Function]) -> ca.Function:
        assert self.interval_fn is not None
        return map_fn(self.interval_fn, self.knots - 1)

    def report(
        self, fn: ca.Function, w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x_mid, u_mid, zeta, xdot at knots)`` evaluated at ``w``."""
        z = w[self.blocks[0].index]
        xm, um, zeta, fk, fk1 = (np.asarray(a).T for a in fn(z.T, self.blocks[0].params.T))
        xdot = np.vstack([fk, fk1[-1:]])
        return xm, um.reshape(-1, self.ocp.nu), zeta, xdot


def build_layout(ocp: OptimalControlProblem, knots: int, lifted: bool = False) -> Layout:
    """The layout for ``knots`` knots. With ``lifted``, the knot derivatives ``F_k`` are extra
    variables tied by ``F_k = f(x_k, u_k, t_k)`` ("knot dynamics (x_i)"): each interval then
    evaluates ``f`` once instead of three times, and the per-interval Hessian is much smaller."""
    nx, nu, n = ocp.nx, ocp.nu, knots
    free = ocp.free_time
    s = nx * (2 if lifted else 1) + nu
    nw = n * s + (1 if free else 0)
    t0 = float(ocp.t0)
    tf_idx = [n * s] if free else []
    f = ocp.f

    # ---- symbols shared by the block functions
    xk, uk = ca.SX.sym("xk", nx), ca.SX.sym("uk", nu)
    xk1, uk1 = ca.SX.sym("xk1", nx), ca.SX.sym("uk1", nu)
    tf_sym = ca.SX.sym("tf")
    tf: Any = tf_sym if free else float(ocp.tf_guess)
    tf_in = [tf_sym] if free else []
    cc = ca.SX.sym("c", 2)  # (s_k, ds): the interval's place on the normalized grid
    h = cc[1] * (tf - t0)
    tk = t0 + cc[0] * (tf - t0)
    tm_e, tk1 = tk + h / 2, tk + h
    if lifted:
        fk, fk1 = ca.SX.sym("Fk", nx), ca.SX.sym("Fk1", nx)
        stage_k, stage_k1 = ca.vertcat(xk, uk, fk), ca.vertcat(xk1, uk1, fk1)
    else:
        fk, fk1 = f(xk, uk, tk), f(xk1, uk1, tk1)
        stage_k, stage_k1 = ca.vertcat(xk, uk), ca.vertcat(xk1, uk1)
    xm_e = (xk + xk1) / 2 + h / 8 * (fk - fk1)  # eq. 5
    um_e = (uk + uk1) / 2
    # the interval function reaches f's arguments at the midpoint only through (xm, um, tm):
    # built on symbols for them, and composed below (sparse_nlp's chain-rule Hessian)
    xm, um, tm = ca.SX.sym("xm", nx), ca.SX.sym("um", nu), ca.SX.sym("tm")
    fm = f(xm, um, tm)
    xdot_m = -3 / (2 * h) * (xk - xk1) - (fk + fk1) / 4  # eq. 6
    zeta = fm - xdot_m  # eq. 7

    split = GroupSplit.of(ocp)
    sym = IntervalSymbols(xk, uk, tk, xk1, uk1, tk1, xm, um, tm, h, t0, tf)

    # ---- interval block
    int_parts = sym.integrals(split.integral)
    g_int = ca.vertcat(zeta, *[column(g.fn(xm, um, tm)) for g in split.midpoint], *int_parts)
    z_int = ca.vertcat(stage_k, stage_k1, *tf_in)
    y_mid = ca.vertcat(xm, um, tm)
    inner = ca.Function("hs_interval_mid", [z_int, cc], [ca.vertcat(xm_e, um_e, tm_e)])
    outer = ca.Function("hs_interval_outer", [z_int, cc, y_mid], [g_int, sym.cost(ocp)])
    g_int, cost = outer(z_int, cc, inner(z_int, cc))
    xm, um, zeta = (ca.substitute(e, y_mid, inner(z_int, cc)) for e in (xm, um, zeta))
    fn_int = ca.Function("hs_interval", [z_int, cc], [g_int, cost])
    n_per_int = nx + GroupSplit.size(split.midpoint)
    n_lift = nx if lifted else 0
    n_knot = n_lift + GroupSplit.size(split.knot)
    n_integral = GroupSplit.size(split.integral)
    r_knot = (n - 1) * n_per_int
    r_integral = r_knot + n * n_knot
    r_bnd = r_integral + n_integral
    ng = r_bnd + GroupSplit.size(split.boundary)

    ks = np.arange(n - 1)
    idx_int = np.array([list(range(k * s, k * s + 2 * s)) + tf_idx for k in ks], dtype=np.int64)
    rows_int = np.hstack(
        [
            ks[:, None] * n_per_int + np.arange(n_per_int)[None, :],
            np.tile(r_integral + np.arange(n_integral), (n - 1, 1)),
        ]
    ).astype(np.int64)
    blocks = [Block("interval", fn_int, idx_int, interval_params(n), rows_int, (inner, outer))]

    # ---- knot block (path constraints at every knot)
    kn = np.arange(n)
    if split.knot or lifted:
        xs, us = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        fs = ca.SX.sym("F", n_lift)
        t_knot = t0 + cc[0] * (tf - t0)
        lift = [fs - f(xs, us, t_knot)] if lifted else []
        gk = ca.vertcat(*lift, *[column(g.fn(xs, us, t_knot)) for g in split.knot])
        zk = ca.vertcat(xs, us, fs, *tf_in)
        fn_knot = ca.Function("hs_knot", [zk, cc], [gk, ca.SX(0)])
        idx_k = np.array([list(range(k * s, k * s + s)) + tf_idx for k in kn], dtype=np.int64)
        rows_k = (r_knot + kn[:, None] * n_knot + np.arange(n_knot)[None, :]).astype(np.int64)
        blocks.append(Block("knot", fn_knot, idx_k, knot_params(n), rows_k))

    # ---- boundary block
    bnd = boundary_block(
        ocp, split.boundary, name="hs_boundary", stride=s, knots=n, tf=tf, tf_in=tf_in,
        first_row=r_bnd,
    )  # fmt: skip
    if bnd is not None:
        blocks.append(bnd)

    # ---- bounds and names
    free_f = np.full((n, n_lift), np.inf)
    lbx, ubx = bounds_vectors(ocp, n, [(-free_f, free_f)])
    lbg, ubg = np.zeros(ng), np.zeros(ng)
    named = [
        NamedRows(f"dynamics ({name})", ks * n_per_int + i, "interval", ks)
        for i, name in enumerate(ocp.state_names)
    ]
    named += [
        NamedRows(f"knot dynamics ({name})", r_knot + kn * n_knot + i, "knot", kn)
        for i, name in enumerate(ocp.state_names[:n_lift])
    ]
    named += name_groups(
        ocp, split, lbg, ubg, knots=n, stride=s, per_interval=n_per_int, midpoint_offset=nx,
        knot_base=r_knot, per_knot=n_knot, knot_offset=n_lift, integral_base=r_integral,
        boundary_base=r_bnd,
    )  # fmt: skip
    report = ca.Function("hs_report", [z_int, cc], [xm, um, zeta, fk, fk1])
    return Layout(ocp, n, nw, ng, lbx, ubx, lbg, ubg, blocks, named, report, lifted)
