"""Hermite-Simpson collocation of implicit (algebraic) dynamics, generic in the model.

Some models are cheap to write as ``xdot = F(x, u, a, t)`` with algebraic variables ``a``
tied by residual equations ``r(x, u, a, t) = 0``, and expensive to solve for ``a``: a
mechanical system ``D(q) q'' + h = tau`` has ``a = q''`` and ``r = D q'' + h - tau``, and the
explicit form needs ``D^-1`` (paper section III.D: the accelerations become decision
variables and the dynamics are enforced implicitly, as in [18]).

:class:`ImplicitProblem` is an :class:`~groundstation.trajopt.ocp.OptimalControlProblem`
(same bounds, named groups and costs) that also carries ``implicit(x, u, a, t) -> (xdot, r)``;
its explicit ``dynamics`` is still required, for re-simulation
(:func:`groundstation.trajopt.verify.verify`) only: the transcription never evaluates it.

:class:`ImplicitHermiteSimpson` transcribes it. Per knot the stage is
``[x_k, u_k, a_k, am_k]`` (``am_k`` the algebraic variables at the midpoint of interval ``k``;
unused and fixed at 0 on the last knot). With ``f_k = F(x_k, u_k, a_k, t_k)`` the midpoint
state is eq. 5, the defect eq. 7 ``F(x_m, u_m, am_k, t_m) - xdot_m`` and the residual
``r(x_m, u_m, am_k, t_m) = 0`` on every interval, ``r(x_k, u_k, a_k, t_k) = 0`` on every knot
(named ``"implicit dynamics (<residual name>)"``). Nothing is inverted; every derivative is
CasADi's exact sparse one. Solving, warm starts and results are the explicit method's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError
from groundstation.trajopt.bounds import checked_values
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.layout import (
    IntervalSymbols,
    Layout,
    boundary_block,
    column,
    interval_params,
    knot_params,
)
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.rows import GroupSplit, NamedRows, bounds_vectors, name_groups
from groundstation.trajopt.sparse_nlp import Block


@dataclass
class ImplicitProblem(OptimalControlProblem):
    """An OCP whose transcription uses ``implicit(x, u, a, t) -> (xdot[nx], r[nr])``.

    ``algebraic_names`` name the ``a`` entries, ``residual_names`` the rows of ``r`` (default
    ``r0, r1, ...``). ``algebraic_guess(x, u, t) -> a`` (optional ``casadi.Function``) makes the
    initial ``a`` consistent with a state guess; without it ``a`` starts at 0.
    ``algebraic_bounds`` (lower, upper) bound ``a`` at knots and midpoints (default free):
    generous physical limits keep the solver's trial points in a sane region.
    """

    implicit: ca.Function | None = None
    algebraic_names: Sequence[str] = ()
    residual_names: Sequence[str] = ()
    algebraic_guess: ca.Function | None = None
    algebraic_bounds: tuple[Sequence[float], Sequence[float]] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.implicit is None:
            raise ParameterError("an ImplicitProblem needs implicit(x, u, a, t) -> (xdot, r)")
        self.algebraic_names = tuple(self.algebraic_names)
        fn = self.implicit
        if fn.n_in() != 4 or fn.n_out() != 2:
            raise ParameterError("implicit must map (x, u, a, t) to (xdot, r)")
        sizes = (fn.numel_in(0), fn.numel_in(1), fn.numel_in(2), fn.numel_in(3), fn.numel_out(0))
        if sizes != (self.nx, self.nu, self.na, 1, self.nx):
            raise ParameterError(
                f"implicit has (x, u, a, t) -> xdot sizes {sizes}; "
                f"expected {(self.nx, self.nu, self.na, 1, self.nx)}"
            )
        nr = fn.numel_out(1)
        names = tuple(self.residual_names) or tuple(f"r{i}" for i in range(nr))
        if len(names) != nr:
            raise ParameterError(f"{len(names)} residual names for {nr} residual rows")
        self.residual_names = names
        if self.algebraic_bounds is not None:
            lo = checked_values("algebraic_bounds lower", self.algebraic_bounds[0], self.na)
            hi = checked_values("algebraic_bounds upper", self.algebraic_bounds[1], self.na)
            bad = [self.algebraic_names[int(i)] for i in np.flatnonzero(lo > hi)]
            if bad:
                raise ParameterError(f"algebraic_bounds: lower bound above upper for {bad}")
            self.algebraic_bounds = (tuple(lo), tuple(hi))

    @property
    def na(self) -> int:
        return len(self.algebraic_names)

    @property
    def nr(self) -> int:
        return len(self.residual_names)


@dataclass
class ImplicitLayout(Layout):
    """Stage ``[x, u, a, am]``; see the module docstring."""

    na: int = 0
    guess_fn: ca.Function | None = field(default=None, repr=False)

    @property
    def knot_width(self) -> int:
        return self.ocp.nx + self.ocp.nu + self.na

    @property
    def stride(self) -> int:
        return self.knot_width + self.na

    def pack(self, x: np.ndarray, u: np.ndarray, tf: float) -> np.ndarray:
        ocp = self.ocp
        assert isinstance(ocp, ImplicitProblem) and ocp.implicit is not None
        n, na = self.knots, self.na
        t = self.times(tf)
        h = (tf - ocp.t0) / (n - 1)
        a = np.zeros((n, na))
        if self.guess_fn is not None and na:
            a = np.asarray(self.guess_fn.map(n)(x.T, u.T, t[None, :])).T
        f = np.asarray(ocp.implicit.map(n)(x.T, u.T, a.T, t[None, :])[0]).T
        am = np.zeros((n, na))
        if self.guess_fn is not None and na:
            xm = 0.5 * (x[1:] + x[:-1]) + h / 8 * (f[:-1] - f[1:])  # eq. 5
            um = 0.5 * (u[1:] + u[:-1])
            tm = t[:-1] + h / 2
            am[:-1] = np.asarray(self.guess_fn.map(n - 1)(xm.T, um.T, tm[None, :])).T
        xu = np.hstack([x, u, a, am]).ravel()
        return np.concatenate([xu, [tf]]) if ocp.free_time else xu

    def algebraic(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a at knots (N, na), a at midpoints (N-1, na))`` from a solution vector."""
        n, kw, na = self.knots, self.knot_width, self.na
        st = w[: n * self.stride].reshape(n, self.stride)
        return st[:, kw - na : kw].copy(), st[:-1, kw:].copy()


def build_implicit_layout(ocp: ImplicitProblem, knots: int) -> ImplicitLayout:
    """Variables, blocks and named rows of the implicit Hermite-Simpson NLP.

    Two nonlinear blocks: the interval (defect and midpoint residual, with the midpoint state
    and control eq. 5 and the control average as expressions of the interval's knots) and the
    knot residual. The interval's exact Hessian goes through the chain rule on
    ``y = (x_m, u_m, t_m)`` (:attr:`Block.split`), so the residual's second derivatives are
    taken once, over ``y``. The midpoint states were once decision variables too (tied to
    eq. 5 by linear rows): a smaller Hessian per piece, but 48 more KKT rows per interval,
    and the factorizations, not the derivatives, became the cost (docs/turn.md, Benchmark).
    As in the explicit transcription, state and control bounds hold at the knots; the
    midpoint accelerations have ``algebraic_bounds``. Like the explicit layout's, the blocks
    do not depend on the number of knots.
    """
    assert ocp.implicit is not None
    nx, nu, na, nr, n = ocp.nx, ocp.nu, ocp.na, ocp.nr, knots
    F = ocp.implicit
    free = ocp.free_time
    kw = nx + nu + na
    s = kw + na
    nw = n * s + (1 if free else 0)
    t0 = float(ocp.t0)
    tf_idx = [n * s] if free else []
    tf_sym = ca.SX.sym("tf")
    tf: Any = tf_sym if free else float(ocp.tf_guess)
    tf_in = [tf_sym] if free else []
    cc = ca.SX.sym("c", 2)  # (s_k, ds), see groundstation.trajopt.layout
    h = cc[1] * (tf - t0)

    def sym(name: str) -> tuple[ca.SX, ca.SX, ca.SX]:
        return ca.SX.sym(f"x{name}", nx), ca.SX.sym(f"u{name}", nu), ca.SX.sym(f"a{name}", na)

    (xk, uk, ak), (xk1, uk1, ak1) = sym("k"), sym("k1")
    amk = ca.SX.sym("am", na)
    tk = t0 + cc[0] * (tf - t0)
    tm_e, tk1 = tk + h / 2, tk + h
    fk, _ = F(xk, uk, ak, tk)
    fk1, _ = F(xk1, uk1, ak1, tk1)
    xm_e = (xk + xk1) / 2 + h / 8 * (fk - fk1)  # eq. 5
    um_e = (uk + uk1) / 2
    xm, um, tm = ca.SX.sym("xm", nx), ca.SX.sym("um", nu), ca.SX.sym("tm")
    fm, rm = F(xm, um, amk, tm)
    zeta = fm - (-3 / (2 * h) * (xk - xk1) - (fk + fk1) / 4)  # eq. 7 with eq. 6

    split = GroupSplit.of(ocp)
    isym = IntervalSymbols(xk, uk, tk, xk1, uk1, tk1, xm, um, tm, h, t0, tf)
    int_parts = isym.integrals(split.integral)
    cost = isym.cost(ocp)

    n_per_int = nx + nr + GroupSplit.size(split.midpoint)
    n_kp = GroupSplit.size(split.knot)
    n_integral = GroupSplit.size(split.integral)
    r_res = (n - 1) * n_per_int
    r_kp = r_res + n * nr
    r_integral = r_kp + n * n_kp
    r_bnd = r_integral + n_integral
    ng = r_bnd + GroupSplit.size(split.boundary)
    ks, kn = np.arange(n - 1), np.arange(n)

    # the dynamics (defect, midpoint residual, midpoint paths) and the costs and integrals are
    # separate blocks: a cost added to a solved problem (feasibility, then effort) leaves the
    # dynamics block as it was, so its derivatives and compiled code come from the caches
    z_int = ca.vertcat(xk, uk, ak, amk, xk1, uk1, ak1, *tf_in)
    y_mid = ca.vertcat(xm, um, tm)
    inner = ca.Function("ihs_mid", [z_int, cc], [ca.vertcat(xm_e, um_e, tm_e)])
    y_e = inner(z_int, cc)
    idx_int = np.array([list(range(k * s, k * s + s + kw)) + tf_idx for k in ks], dtype=np.int64)
    c_int = interval_params(n)

    def interval_block(name: str, g_part: ca.SX, cost_part: ca.SX, rows: np.ndarray) -> Block:
        tag = name.replace(" ", "_")
        outer = ca.Function(f"ihs_{tag}_outer", [z_int, cc, y_mid], [g_part, cost_part])
        fn = ca.Function(f"ihs_{tag}", [z_int, cc], list(outer(z_int, cc, y_e)))
        return Block(name, fn, idx_int, c_int, rows.astype(np.int64), (inner, outer))

    blocks = [
        interval_block(
            "interval",
            ca.vertcat(zeta, rm, *[column(g.fn(xm, um, tm)) for g in split.midpoint]),
            ca.SX(0),
            ks[:, None] * n_per_int + np.arange(n_per_int)[None, :],
        )
    ]
    if int_parts or ocp.costs:
        blocks.append(
            interval_block(
                "interval cost",
                ca.vertcat(*int_parts) if int_parts else ca.SX(0, 1),
                cost,
                np.tile(r_integral + np.arange(n_integral), (n - 1, 1)),
            )
        )

    xs, us, as_ = sym("")
    t_knot = t0 + cc[0] * (tf - t0)
    _, r_expr = F(xs, us, as_, t_knot)
    fn_res = ca.Function("ihs_residual", [ca.vertcat(xs, us, as_, *tf_in), cc], [r_expr, ca.SX(0)])
    at_knots = [list(range(k * s, k * s + kw)) + tf_idx for k in kn]
    rows_res = (r_res + kn[:, None] * nr + np.arange(nr)[None, :]).astype(np.int64)
    blocks.append(
        Block("residual", fn_res, np.array(at_knots, dtype=np.int64), knot_params(n), rows_res)
    )

    if split.knot:
        xs, us, _ = sym("knot")
        gp = ca.vertcat(*[column(g.fn(xs, us, t_knot)) for g in split.knot])
        fn_p = ca.Function("ihs_knot_path", [ca.vertcat(xs, us, *tf_in), cc], [gp, ca.SX(0)])
        idx_p = np.array([list(range(k * s, k * s + nx + nu)) + tf_idx for k in kn], dtype=np.int64)
        rows_p = (r_kp + kn[:, None] * n_kp + np.arange(n_kp)[None, :]).astype(np.int64)
        blocks.append(Block("knot path", fn_p, idx_p, knot_params(n), rows_p))

    bnd = boundary_block(
        ocp, split.boundary, name="ihs_boundary", stride=s, knots=n, tf=tf, tf_in=tf_in,
        first_row=r_bnd,
    )  # fmt: skip
    if bnd is not None:
        blocks.append(bnd)

    if ocp.algebraic_bounds is None:
        a_lo, a_hi = np.full((n, na), -np.inf), np.full((n, na), np.inf)
    else:
        a_lo = np.tile(np.asarray(ocp.algebraic_bounds[0], dtype=float), (n, 1))
        a_hi = np.tile(np.asarray(ocp.algebraic_bounds[1], dtype=float), (n, 1))
    am_lo, am_hi = a_lo.copy(), a_hi.copy()
    am_lo[-1] = am_hi[-1] = 0.0
    lbx, ubx = bounds_vectors(ocp, n, [(a_lo, a_hi), (am_lo, am_hi)])
    lbg, ubg = np.zeros(ng), np.zeros(ng)

    named = [
        NamedRows(f"dynamics ({nm})", ks * n_per_int + i, "interval", ks)
        for i, nm in enumerate(ocp.state_names)
    ]
    for i, nm in enumerate(ocp.residual_names):
        named.append(NamedRows(f"implicit dynamics ({nm})", r_res + kn * nr + i, "knot", kn))
        named.append(
            NamedRows(f"implicit dynamics ({nm})", ks * n_per_int + nx + i, "interval", ks)
        )
    named += name_groups(
        ocp, split, lbg, ubg, knots=n, stride=s, per_interval=n_per_int,
        midpoint_offset=nx + nr, knot_base=r_kp, per_knot=n_kp, knot_offset=0,
        integral_base=r_integral, boundary_base=r_bnd,
    )  # fmt: skip

    xm_s, um_s, zeta_s = (ca.substitute(e, y_mid, y_e) for e in (xm, um, zeta))
    rm_s = ca.substitute(rm, y_mid, y_e)
    report = ca.Function("ihs_report", [z_int, cc], [xm_s, um_s, ca.vertcat(zeta_s, rm_s), fk, fk1])
    return ImplicitLayout(
        ocp, n, nw, ng, lbx, ubx, lbg, ubg, blocks, named, report, False, na, ocp.algebraic_guess
    )


class ImplicitHermiteSimpson(HermiteSimpson):
    """:class:`HermiteSimpson` for an :class:`ImplicitProblem` (same options; ``lifted`` is
    meaningless here and refused). ``Result.defects`` covers the defects and the midpoint
    residuals; ``Result.xdot`` holds ``F(x_k, u_k, a_k)``, so the algebraic variables at the
    knots are readable there (for a mechanical system, the accelerations)."""

    def __init__(self, knots: int = 101, **options: Any) -> None:
        if options.get("lifted"):
            raise ParameterError("lifted=True has no meaning for implicit collocation")
        super().__init__(knots, **options)

    def layout_for(self, ocp: OptimalControlProblem) -> Layout:
        if not isinstance(ocp, ImplicitProblem):
            raise ParameterError("ImplicitHermiteSimpson transcribes an ImplicitProblem")
        return build_implicit_layout(ocp, self.knots)


__all__ = ["ImplicitHermiteSimpson", "ImplicitLayout", "ImplicitProblem", "build_implicit_layout"]
