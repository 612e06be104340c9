"""The Hermite-Simpson NLP layout: variables, constraint rows, blocks and named groups.

Variables (stage-wise): ``w = [x_0, u_0, ..., x_{N-1}, u_{N-1}, (tf)]``. Constraint rows:
per interval ``[zeta (nx), midpoint path groups]``, then per knot the path groups, then the
integral groups (one set of rows, summed over intervals), then the boundary groups.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from groundstation.trajopt.ocp import ConstraintGroup, OptimalControlProblem
from groundstation.trajopt.result import ConstraintViolation
from groundstation.trajopt.sparse_nlp import Block


@dataclass
class _Named:
    """Rows (or variables, for bounds) of one named group; ``inst`` is the knot or interval
    index of each row (or the component, for boundary and integral groups)."""

    name: str
    rows: np.ndarray
    kind: str  # "interval" | "knot" | "integral" | "boundary" | "tf"
    inst: np.ndarray
    is_bound: bool = False

    def where(self, i: int, t: np.ndarray) -> str:
        k = int(self.inst[i])
        if self.kind == "interval":
            return f"interval {k} midpoint (t={0.5 * (t[k] + t[k + 1]):.4g} s)"
        if self.kind == "knot":
            return f"knot {k} (t={t[k]:.4g} s)"
        if self.kind == "tf":
            return "the final time"
        return f"component {k}" if self.rows.size > 1 else self.kind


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
    named: list[_Named] = field(default_factory=list)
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
        k = np.arange(self.knots - 1, dtype=float)[None, :]
        xm, um, zeta, fk, fk1 = (np.asarray(a).T for a in fn(z.T, k))
        xdot = np.vstack([fk, fk1[-1:]])
        return xm, um.reshape(-1, self.ocp.nu), zeta, xdot


def _sx(expr: Any) -> ca.SX:
    return ca.vec(ca.SX(expr))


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
    kk = ca.SX.sym("k")
    h = (tf - t0) / (n - 1)
    tk = t0 + kk * h
    tm, tk1 = tk + h / 2, tk + h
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
    tm_e = tm
    xm, um, tm = ca.SX.sym("xm", nx), ca.SX.sym("um", nu), ca.SX.sym("tm")
    fm = f(xm, um, tm)
    xdot_m = -3 / (2 * h) * (xk - xk1) - (fk + fk1) / 4  # eq. 6
    zeta = fm - xdot_m  # eq. 7

    groups = ocp.groups
    mid_groups = [g for g in groups if g.kind == "path" and g.midpoints]
    knot_groups = [g for g in groups if g.kind == "path"]
    int_groups = [g for g in groups if g.kind == "integral"]
    bnd_groups = [g for g in groups if g.kind == "boundary"]

    # ---- interval block
    def quad(fn: Callable[..., Any], rule: str) -> ca.SX:
        a, b = _sx(fn(xk, uk, tk)), _sx(fn(xk1, uk1, tk1))
        if rule == "simpson":
            return h / 6 * (a + 4 * _sx(fn(xm, um, tm)) + b)
        return h / 2 * (a + b)

    int_parts: list[ca.SX] = []
    for grp in int_groups:
        val = quad(grp.fn, grp.quadrature)
        if grp.window is not None:
            ta, tb = grp.window.bounds(t0, tf)
            overlap = ca.fmax(0, ca.fmin(tb, tk1) - ca.fmax(ta, tk)) / h
            val = overlap * val
            length = tb - ta
        else:
            length = tf - t0
        int_parts.append(val / length if grp.average else val)
    cost = ca.SX(0)
    for term in ocp.costs:
        cost += term.weight * quad(term.fn, term.quadrature)[0]
    g_int = ca.vertcat(zeta, *[_sx(g.fn(xm, um, tm)) for g in mid_groups], *int_parts)
    z_int = ca.vertcat(stage_k, stage_k1, *([tf_sym] if free else []))
    y_mid = ca.vertcat(xm, um, tm)
    inner = ca.Function("hs_interval_mid", [z_int, kk], [ca.vertcat(xm_e, um_e, tm_e)])
    outer = ca.Function("hs_interval_outer", [z_int, kk, y_mid], [g_int, cost])
    g_int, cost = outer(z_int, kk, inner(z_int, kk))
    xm, um, zeta = (ca.substitute(e, y_mid, inner(z_int, kk)) for e in (xm, um, zeta))
    fn_int = ca.Function("hs_interval", [z_int, kk], [g_int, cost])
    n_per_int = nx + sum(g.size for g in mid_groups)
    n_lift = nx if lifted else 0
    n_knot = n_lift + sum(g.size for g in knot_groups)
    n_integral = sum(g.size for g in int_groups)
    n_bnd = sum(g.size for g in bnd_groups)
    r_knot = (n - 1) * n_per_int
    r_integral = r_knot + n * n_knot
    r_bnd = r_integral + n_integral
    ng = r_bnd + n_bnd

    ks = np.arange(n - 1)
    idx_int = np.array([list(range(k * s, k * s + 2 * s)) + tf_idx for k in ks], dtype=np.int64)
    rows_int = np.hstack(
        [
            ks[:, None] * n_per_int + np.arange(n_per_int)[None, :],
            np.tile(r_integral + np.arange(n_integral), (n - 1, 1)),
        ]
    ).astype(np.int64)
    blocks = [
        Block("interval", fn_int, idx_int, ks[:, None].astype(float), rows_int, (inner, outer))
    ]

    # ---- knot block (path constraints at every knot)
    if knot_groups or lifted:
        xs, us, ksym = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("k")
        fs = ca.SX.sym("F", n_lift)
        t_knot = t0 + ksym * h
        lift = [fs - f(xs, us, t_knot)] if lifted else []
        gk = ca.vertcat(*lift, *[_sx(g.fn(xs, us, t_knot)) for g in knot_groups])
        zk = ca.vertcat(xs, us, fs, *([tf_sym] if free else []))
        fn_knot = ca.Function("hs_knot", [zk, ksym], [gk, ca.SX(0)])
        kn = np.arange(n)
        idx_k = np.array([list(range(k * s, k * s + s)) + tf_idx for k in kn], dtype=np.int64)
        rows_k = (r_knot + kn[:, None] * n_knot + np.arange(n_knot)[None, :]).astype(np.int64)
        blocks.append(Block("knot", fn_knot, idx_k, kn[:, None].astype(float), rows_k))

    # ---- boundary block
    if bnd_groups or ocp.terminal:
        x0s, xfs = ca.SX.sym("x0", nx), ca.SX.sym("xf", nx)
        gb = ca.vertcat(*[_sx(g.fn(x0s, xfs, ca.SX(t0), tf)) for g in bnd_groups])
        cb = ca.SX(0)
        for terminal in ocp.terminal:
            cb += ca.SX(terminal(xfs, tf))[0]
        zb = ca.vertcat(x0s, xfs, *([tf_sym] if free else []))
        fn_b = ca.Function("hs_boundary", [zb, ca.SX.sym("c", 0)], [gb, cb])
        idx_b = np.array(
            [list(range(nx)) + list(range((n - 1) * s, (n - 1) * s + nx)) + tf_idx],
            dtype=np.int64,
        )
        rows_b = (r_bnd + np.arange(n_bnd))[None, :].astype(np.int64)
        blocks.append(Block("boundary", fn_b, idx_b, np.zeros((1, 0)), rows_b))

    # ---- bounds
    xlo, xhi = ocp.state_bounds(n)
    ulo, uhi = ocp.control_bounds(n)
    tlo, thi = ocp.tf_bounds
    free_f = np.full((n, n_lift), np.inf)
    lbx = np.concatenate([np.hstack([xlo, ulo, -free_f]).ravel(), [tlo] if free else []])
    ubx = np.concatenate([np.hstack([xhi, uhi, free_f]).ravel(), [thi] if free else []])
    lbg, ubg = np.zeros(ng), np.zeros(ng)

    named: list[_Named] = []
    kn = np.arange(n)
    for i, name in enumerate(ocp.state_names):
        named.append(_Named(f"dynamics ({name})", ks * n_per_int + i, "interval", ks))
    offset = nx
    for grp in mid_groups:
        rows_g = ks[:, None] * n_per_int + offset + np.arange(grp.size)[None, :]
        _set(lbg, ubg, rows_g, grp)
        inst = np.repeat(ks, grp.size)
        named.append(_Named(f"{grp.name} (midpoints)", rows_g.ravel(), "interval", inst))
        offset += grp.size
    for i, name in enumerate(ocp.state_names[:n_lift]):
        named.append(_Named(f"knot dynamics ({name})", r_knot + kn * n_knot + i, "knot", kn))
    offset = n_lift
    for grp in knot_groups:
        rows_g = r_knot + kn[:, None] * n_knot + offset + np.arange(grp.size)[None, :]
        _set(lbg, ubg, rows_g, grp)
        named.append(_Named(grp.name, rows_g.ravel(), "knot", np.repeat(kn, grp.size)))
        offset += grp.size
    for base, grps, kind in ((r_integral, int_groups, "integral"), (r_bnd, bnd_groups, "boundary")):
        offset = 0
        for grp in grps:
            rows_g = base + offset + np.arange(grp.size)[None, :]
            _set(lbg, ubg, rows_g, grp)
            named.append(_Named(grp.name, rows_g.ravel(), kind, np.arange(grp.size)))
            offset += grp.size
    for i, name in enumerate(ocp.state_names):
        named.append(_Named(f"bound {name}", kn * s + i, "knot", kn, True))
    for j, name in enumerate(ocp.control_names):
        named.append(_Named(f"bound {name}", kn * s + nx + j, "knot", kn, True))
    if free:
        named.append(_Named("bound tf", np.array([n * s]), "tf", np.zeros(1), True))

    report = ca.Function("hs_report", [z_int, kk], [xm, um, zeta, fk, fk1])
    return Layout(ocp, n, nw, ng, lbx, ubx, lbg, ubg, blocks, named, report, lifted)


def _set(lbg: np.ndarray, ubg: np.ndarray, rows: np.ndarray, grp: ConstraintGroup) -> None:
    lbg[rows] = grp.lower[None, :] if rows.ndim == 2 else grp.lower
    ubg[rows] = grp.upper[None, :] if rows.ndim == 2 else grp.upper
