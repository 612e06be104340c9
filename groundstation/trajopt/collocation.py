"""Hermite-Simpson direct collocation (the paper's eq. 5-7), generic in the dynamics.

States and controls live at ``N`` uniformly spaced knots (``h = (tf - t0) / (N - 1)``, ``tf``
a decision variable when free). Per interval, the midpoint state is eq. 5, the midpoint control
the average, and the defect eq. 7 ``zeta = f_mid - xdot_mid`` must vanish. The NLP vector is
stage-wise ``[x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, (tf)]``.

One SX function per interval, one per knot and one for the boundary are built once (with their
local exact Jacobian and Hessian, see :mod:`groundstation.trajopt.sparse_nlp`) and ``map``-ped;
the solver gets the assembled sparse derivatives and never differentiates the whole graph.
The block functions do not depend on the number of knots (:mod:`groundstation.trajopt.layout`),
so their derivatives and compiled code serve every grid of the same problem.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from groundstation.errors import ParameterError, PlanInfeasible
from groundstation.trajopt import sparse_nlp
from groundstation.trajopt.derivcache import cached_derive
from groundstation.trajopt.guesses import ArrayGuess, Guess, LinearGuess, knot_guess
from groundstation.trajopt.jitcache import compile_functions, resolve_jit
from groundstation.trajopt.layout import Layout, build_layout
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import ConstraintViolation, Progress, ProgressFn, Result, Step

__all__ = [
    "ArrayGuess", "BuiltNlp", "Guess", "HermiteSimpson", "LinearGuess", "ProgressFn",
    "derive_blocks",
]  # fmt: skip

HESSIANS = ("exact", "limited-memory")
#: IPOPT options of the primal-dual warm start (``solve(..., warm_start=True)``): start at the
#: given multipliers, barely pushed off the bounds, with a small barrier parameter
WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "mu_init": 1e-4,
}


class _IterationCallback(ca.Callback):
    """Turns CasADi's per-iteration call into a :class:`Progress` for the user's callable."""

    def __init__(self, layout: Layout, fn: ProgressFn) -> None:
        ca.Callback.__init__(self)
        self._nw, self._ng = layout.nw, layout.ng
        self._layout = layout
        self._fn = fn
        self.iteration = 0
        self.construct("b2gs_progress", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nw)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        names = [ca.nlpsol_out(i) for i in range(self.get_n_in())]
        vals = dict(zip(names, arg, strict=True))
        w = np.asarray(vals["x"]).ravel()
        g = np.asarray(vals["g"]).ravel()
        inf_pr = self._layout.max_violation(w, g)
        self._fn(Progress(self.iteration, float(vals["f"]), inf_pr))
        self.iteration += 1
        return [ca.DM(0)]


@dataclass
class BuiltNlp:
    """A transcribed problem: its layout, the IPOPT solver and the functions that report on a
    solution."""

    version: int
    layout: Layout
    solver: ca.Function
    report: ca.Function
    g_fn: ca.Function
    callback: _IterationCallback | None
    build_seconds: float
    nlp: dict[str, ca.MX] | None = None  # what the solver was built from, for warm_solver
    options: dict[str, Any] | None = None
    warm_solver: ca.Function | None = None  # built on the first warm-started solve


class HermiteSimpson:
    """Hermite-Simpson transcription and solve.

    ``knots``: number of knots N (N-1 intervals). The solver is IPOPT with MUMPS (FATROP, the
    other structure-exploiting solver CasADi ships, needs explicit stage dynamics
    ``x[k+1] = F(x[k], u[k])``; the Hermite-Simpson defect is implicit in ``x[k+1]``).
    ``solver_options``: IPOPT's; keys that are not generic ``nlpsol`` options get the plugin
    prefix (``{"max_iter": 500}`` means ``ipopt.max_iter``). ``hessian``: ``"exact"``
    (assembled from per-interval symbolic Hessians) or ``"limited-memory"`` (L-BFGS).
    ``jit``: compile the per-interval derivative functions with gcc at ``jit_optimization``
    (``"auto"``: when gcc is on PATH; cached under ``~/.cache/b2gs/jit`` by the derivative
    cache's key: the first build pays the compiler, later builds load the library).
    ``parallel``: evaluate mapped instances on that many threads. ``lifted``: make the knot
    derivatives ``f_k`` decision variables (one ``f`` per interval instead of three; cheaper
    exact Hessian, more variables). ``progress``: called with a :class:`Step` when a long
    step starts (deriving a block, compiling it) and a :class:`Progress` each iteration.
    ``violation_tol``: a group is reported as violated when it exceeds this.
    """

    def __init__(
        self,
        knots: int = 101,
        *,
        solver_options: Mapping[str, Any] | None = None,
        hessian: str = "exact",
        jit: bool | str = False,
        jit_optimization: str = "-O0",
        parallel: int = 1,
        lifted: bool = False,
        progress: ProgressFn | None = None,
        violation_tol: float = 1e-6,
    ) -> None:
        if isinstance(knots, bool) or not isinstance(knots, int | np.integer) or knots < 2:
            raise ParameterError(f"HermiteSimpson knots must be an integer >= 2, got {knots!r}")
        if hessian not in HESSIANS:
            raise ParameterError(f"hessian must be one of {HESSIANS}, not {hessian!r}")
        if not (np.isfinite(violation_tol) and violation_tol > 0):
            raise ParameterError(f"violation_tol must be > 0, got {violation_tol!r}")
        if isinstance(parallel, bool) or not isinstance(parallel, int) or parallel < 1:
            raise ParameterError(f"parallel must be an integer >= 1, got {parallel!r}")
        self.knots = int(knots)
        self.solver = "ipopt"
        self.solver_options = dict(solver_options or {})
        self.hessian = hessian
        self.jit = resolve_jit(jit)
        self.jit_optimization = jit_optimization
        self.parallel = parallel
        self.lifted = bool(lifted)
        self.progress = progress
        self.violation_tol = float(violation_tol)
        self._cache: dict[int, BuiltNlp] = {}

    # ----------------------------------------------------------------- build
    def _map(self, fn: ca.Function, m: int) -> ca.Function:
        if self.parallel > 1 and m > 1:
            return fn.map(m, "thread", self.parallel)
        return fn.map(m, "serial")

    def layout_for(self, ocp: OptimalControlProblem) -> Layout:
        """The NLP layout of ``ocp`` on this method's grid (the implicit method overrides)."""
        return build_layout(ocp, self.knots, self.lifted)

    def build(self, ocp: OptimalControlProblem) -> BuiltNlp:
        """Transcribe ``ocp`` (cached per problem object until it is modified)."""
        cached = self._cache.get(id(ocp))
        if cached is not None and cached.version == ocp.version:
            return cached
        start = time.perf_counter()
        layout = self.layout_for(ocp)
        derived = derive_blocks(
            layout.blocks,
            exact=self.hessian == "exact",
            jit=self.jit,
            optimization=self.jit_optimization,
            progress=self.progress,
        )
        built = self._assemble(ocp, layout, derived, type(self).__name__, start)
        self._cache[id(ocp)] = built
        return built

    def _assemble(
        self, ocp: Any, layout: Layout, derived: list[Any], name: str, start: float
    ) -> BuiltNlp:
        """The NLP from a layout's derived blocks, its IPOPT solver and the built record."""
        nlp = sparse_nlp.assemble(layout.nw, layout.ng, layout.blocks, derived, map_fn=self._map)
        opts = self._solver_options(layout)
        opts["grad_f"] = nlp.grad_f
        opts["jac_g"] = nlp.jac_g
        if nlp.hess_lag is not None:
            opts["hess_lag"] = nlp.hess_lag
        callback = None
        if self.progress is not None:
            callback = _IterationCallback(layout, self.progress)
            opts["iteration_callback"] = callback
        problem = {"x": nlp.w, "f": nlp.f, "g": nlp.g}
        solver = ca.nlpsol(name, self.solver, problem, opts)
        return BuiltNlp(
            ocp.version,
            layout,
            solver,
            layout.report_function(self._map),
            ca.Function("g", [nlp.w], [nlp.g]),
            callback,
            time.perf_counter() - start,
            problem,
            opts,
        )

    def _solver_options(self, layout: Layout) -> dict[str, Any]:
        generic = set(ca.nlpsol_options("ipopt"))
        opts: dict[str, Any] = {"print_time": False}
        plugin: dict[str, Any] = {"print_level": 0, "sb": "yes", "linear_solver": "mumps"}
        if self.hessian == "limited-memory":
            plugin["hessian_approximation"] = "limited-memory"
        for key, val in self.solver_options.items():
            if key in generic:
                opts[key] = val
            else:
                plugin[key.removeprefix("ipopt.")] = val
        opts["ipopt"] = plugin
        return opts

    # ----------------------------------------------------------------- solve
    def _warm_solver(self, built: BuiltNlp) -> ca.Function | None:
        """The IPOPT solver of ``built`` with :data:`WARM_START_OPTIONS` (same functions)."""
        if built.warm_solver is None and built.nlp is not None and built.options is not None:
            opts = dict(built.options)
            opts["ipopt"] = {**WARM_START_OPTIONS, **opts["ipopt"]}
            built.warm_solver = ca.nlpsol("hermite_simpson_warm", "ipopt", built.nlp, opts)
        return built.warm_solver

    def solve(
        self,
        ocp: OptimalControlProblem,
        guess: Guess | None = None,
        *,
        check: bool = False,
        warm_start: bool = False,
        tf: float | None = None,
    ) -> Result:
        """Transcribe (or reuse the cached transcription of) ``ocp`` and solve from ``guess``:
        a :class:`LinearGuess`, an :class:`ArrayGuess`, an earlier :class:`Result` (warm start,
        resampled on the new knots, ``tf`` included), or ``None`` (states mid-bounds or 0,
        controls 0). With ``warm_start`` and a ``Result`` of the same knot count that carries
        multipliers, IPOPT starts from its primal-dual point (:data:`WARM_START_OPTIONS`;
        typically half the iterations for a neighbouring problem). With ``tf`` (a free-time
        problem only) the final time is pinned there for this solve: one transcription serves
        a search over the final time (the guess is stretched onto ``tf``). With ``check``, a
        failed solve raises :class:`PlanInfeasible`."""
        built = self.build(ocp)
        layout = built.layout
        if tf is not None and not (ocp.free_time and np.isfinite(tf)):
            raise ParameterError(f"solve(tf={tf!r}) pins a free final time; this one is fixed")
        lbx, ubx = layout.variable_bounds(tf)
        x0, u0, tf0 = knot_guess(ocp, self.knots, guess)
        w0 = layout.pack(x0, u0, tf0 if tf is None else float(tf))
        if built.callback is not None:
            built.callback.iteration = 0
        solver, duals = built.solver, {}
        if warm_start and isinstance(guess, Result) and guess.multipliers is not None:
            lam_x, lam_g = guess.multipliers
            warm = self._warm_solver(built)
            if warm is not None and lam_x.size == layout.nw and lam_g.size == layout.ng:
                solver, duals = warm, {"lam_x0": lam_x, "lam_g0": lam_g}
        start = time.perf_counter()
        sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=layout.lbg, ubg=layout.ubg, **duals)
        solve_seconds = time.perf_counter() - start
        stats = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(built.g_fn(w)).ravel()
        violations = tuple(layout.violations(w, g, self.violation_tol))
        x, u, tf = layout.unpack(w)
        x_mid, u_mid, zeta, xdot = layout.report(built.report, w)
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False))
        history = _history(stats)
        result = Result(
            success=success,
            status=status,
            message=_message(status, violations),
            iterations=int(stats.get("iter_count", len(history))),
            cost=float(sol["f"]),
            t=layout.times(tf),
            x=x,
            u=u,
            xdot=xdot,
            x_mid=x_mid,
            u_mid=u_mid,
            defects=np.max(np.abs(zeta), axis=1) if zeta.size else np.zeros(0),
            tf=tf,
            state_names=tuple(ocp.state_names),
            control_names=tuple(ocp.control_names),
            violations=violations,
            build_seconds=built.build_seconds,
            solve_seconds=solve_seconds,
            solver=self.solver,
            history=history,
            multipliers=(np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()),
        )
        if check and not result.success:
            raise PlanInfeasible(result.explain())
        return result


def derive_blocks(
    blocks: list[sparse_nlp.Block],
    *,
    exact: bool,
    jit: bool,
    optimization: str,
    progress: ProgressFn | None = None,
) -> list[sparse_nlp.BlockFunctions]:
    """Each block's derivative functions (from the derivative cache), compiled with ``jit``;
    ``progress`` hears of each block that has to be derived or compiled (the slow steps of a
    first build)."""
    out = []
    for block in blocks:
        d, key = cached_derive(block, exact, progress=progress)
        out.append(_compiled(d, optimization, key, progress) if jit else d)
    return out


def _compiled(
    d: sparse_nlp.BlockFunctions, optimization: str, key: str, progress: ProgressFn | None
) -> sparse_nlp.BlockFunctions:
    """Compile the derivative functions; the value function stays SX so that CasADi can still
    differentiate ``f`` and ``g`` where it wants to (final multipliers)."""
    fns = [d.jac, d.grad] + ([d.hess] if d.hess is not None else [])

    def compiling(text: str) -> None:
        if progress is not None:
            progress(Step(text))

    out = compile_functions(fns, optimization=optimization, key=key, on_compile=compiling)
    hess = out[2] if d.hess is not None else None
    return sparse_nlp.BlockFunctions(d.value, out[0], out[1], hess, d.jac_sp, d.grad_sp, d.hess_sp)


def _history(stats: Mapping[str, Any]) -> tuple[Progress, ...]:
    it = stats.get("iterations")
    if not it:
        return ()
    cost, inf_pr, inf_du = it.get("obj", []), it.get("inf_pr", []), it.get("inf_du", [])
    return tuple(
        Progress(i, float(c), float(p), float(d))
        for i, (c, p, d) in enumerate(zip(cost, inf_pr, inf_du, strict=False))
    )


_STATUS_WORDS = {
    "Solve_Succeeded": "optimal solution found",
    "Solved_To_Acceptable_Level": "solved to an acceptable level (not the requested tolerance)",
    "Infeasible_Problem_Detected": "the constraints look infeasible",
    "Maximum_Iterations_Exceeded": "the iteration limit was reached",
    "Restoration_Failed": "the feasibility restoration failed (the constraints may be infeasible)",
    "Maximum_CpuTime_Exceeded": "the time limit was reached",
    "Invalid_Number_Detected": "a function returned NaN or inf",
}


def _message(status: str, violations: tuple[ConstraintViolation, ...]) -> str:
    words = _STATUS_WORDS.get(status, status)
    if not violations:
        return words
    worst = ", ".join(f"{v.name} ({v.max_violation:.3g})" for v in violations[:3])
    return f"{words}; violated: {worst}"
