"""How high a launch can end, found from the model and cached per parameter set.

The flapping wings add energy (a 9 m/s throw reaches 4.13 m ballistically, the planner's 3 m
launch ends with an energy height of 4.4 m), so the reach is not ``v0^2 / 2g``: it is the
highest target the launch problem can meet. The launch problem with the target altitude as
a decision variable ``h`` (an extra state with ``h' = 0``) and the cost ``-h`` is solved at
fixed final times ``t_f`` across ``[t_min, t_max]`` (every two flap periods, each solve
warm-started from the previous), giving the profile ``h_max(t_f)``. The reach is its largest
value; a target ``h`` can be met for final times where ``h_max(t_f) >= h``
(:meth:`Reach.feasible_tf`), which is where the launch's ``t_f`` search looks.

The profile depends on the parameters, the launch speed and the terminal conditions only (not
on the cost), so it is computed once and cached as JSON in ``<b2gs cache>/reach/`` under a
hash of those and of the planner's source. Every value is the solver's (nothing assumed); the
grid is the accuracy bound's (``launch_accuracy.intervals_per_cycle_min`` at ``t_max``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from groundstation.errors import PlanInfeasible
from groundstation.fileio import write_atomic
from groundstation.planning.params import B2Params, to_toml
from groundstation.trajopt.collocation import HermiteSimpson
from groundstation.trajopt.guesses import LinearGuess
from groundstation.trajopt.ocp import OptimalControlProblem
from groundstation.trajopt.result import ProgressFn, Result, Step
from protocols.dialect import cache_dir

if TYPE_CHECKING:
    from groundstation.planning.launch_problem import LaunchOptions

#: bump when what the profile means changes
FORMAT = 1
#: profile points every this many flap periods
PROFILE_PERIODS = 2
#: the planner modules the reach depends on (their source is part of the cache key)
SOURCES = (
    "launch", "launch_problem", "reach", "longitudinal", "pfl", "aero", "kinematics",
    "lagrangian",
)  # fmt: skip


@dataclass(frozen=True)
class Reach:
    """The launch's reachable altitudes from its launch conditions: ``profile`` holds
    ``(t_f, h_max(t_f))`` at the solved final times, ``altitude_m`` their largest."""

    altitude_m: float
    profile: tuple[tuple[float, float], ...]
    speed_ms: float
    seconds: float  # what computing it cost (it is cached after)

    def feasible_tf(self, h: float) -> tuple[float, float]:
        """``[lo, hi]``: the final times where target ``h`` can be met, from the profile
        (linear between its points: the solved ``h_max`` is concave in ``t_f`` where it was
        measured, so the interpolated edge is on the feasible side)."""
        ts = np.array([t for t, _ in self.profile])
        hs = np.array([v for _, v in self.profile])
        ok = np.flatnonzero(hs >= h)
        if ok.size == 0:
            raise PlanInfeasible(self.refusal(h))
        i, j = int(ok[0]), int(ok[-1])
        lo = ts[i] if i == 0 else float(np.interp(h, [hs[i - 1], hs[i]], [ts[i - 1], ts[i]]))
        hi = (
            ts[j]
            if j == ts.size - 1
            else float(np.interp(h, [hs[j + 1], hs[j]], [ts[j + 1], ts[j]]))
        )
        return float(lo), float(hi)

    def refusal(self, h: float) -> str:
        best_t = max(self.profile, key=lambda p: p[1])[0]
        return (
            f"constraint 'final altitude' cannot be met: {h:g} m is above the launch's reach, "
            f"{self.altitude_m:.3f} m (found for a {self.speed_ms:g} m/s launch with these "
            f"parameters, at t_f = {best_t:.2f} s)"
        )

    def to_json(self) -> str:
        return json.dumps({"format": FORMAT, "altitude_m": self.altitude_m,
                           "profile": self.profile, "speed_ms": self.speed_ms,
                           "seconds": self.seconds})  # fmt: skip


def reach_key(params: B2Params, options: LaunchOptions) -> str:
    """What the reach depends on, hashed: parameters, launch speed, terminal tolerances, the
    planner's source and this format."""
    h = hashlib.sha256(f"b2gs-reach {FORMAT} {ca.CasadiMeta.version()}\n".encode())
    h.update(to_toml(params, comments=False).encode())
    tolerances = (
        options.speed_ms, options.altitude_eps_m, options.climb_eps_ms,
        options.mean_altitude_eps_m, options.mean_climb_eps_ms,
        options.mean_pitch_rate_eps_rads, options.tail_rate_eps_rads,
    )  # fmt: skip
    h.update(repr(tolerances).encode())
    here = Path(__file__).parent
    for name in SOURCES:
        h.update((here / f"{name}.py").read_bytes())
    return h.hexdigest()[:24]


def reach_path(params: B2Params, options: LaunchOptions) -> Path:
    return cache_dir() / "reach" / f"{reach_key(params, options)}.json"


def launch_reach(
    params: B2Params,
    options: LaunchOptions,
    build: Callable[
        [], tuple[OptimalControlProblem, HermiteSimpson, Callable[[float], LinearGuess]]
    ],
    *,
    progress: ProgressFn | None = None,
) -> Reach:
    """The cached reach, computing it first when there is none. ``build`` makes the reach
    problem, its transcription and the linear guess at a final time (the launch module's)."""
    path = reach_path(params, options)
    if path.exists():
        data = json.loads(path.read_text(encoding="utf-8"))
        cached = tuple((float(t), float(v)) for t, v in data["profile"])
        return Reach(float(data["altitude_m"]), cached, float(data["speed_ms"]),
                     float(data["seconds"]))  # fmt: skip

    def say(text: str) -> None:
        if progress is not None:
            progress(Step(text))

    start = time.perf_counter()
    ocp, hs, guess = build()
    lo, hi = ocp.tf_bounds
    period = params.flap_period_s
    times = sorted({round(t, 4) for t in np.arange(hi, lo - 1e-9, -PROFILE_PERIODS * period)})
    say(
        f"finding the launch's reach for this parameter set ({len(times)} solves on "
        f"{hs.knots} knots; once, cached in {path.parent})"
    )
    profile: list[tuple[float, float]] = []
    previous: Result | None = None
    h_index = ocp.state_names.index("h")
    for tf in times:
        r = None
        if previous is not None:
            r = hs.solve(ocp, previous, tf=tf, warm_start=True)
        if r is None or not r.success:
            r = hs.solve(ocp, guess(tf), tf=tf)
        if r.success:
            profile.append((tf, float(r.x[0, h_index])))
            previous = r
            say(f"reach at t_f = {tf:.2f} s: {profile[-1][1]:.3f} m ({r.iterations} iterations)")
        else:
            say(f"reach at t_f = {tf:.2f} s: no launch meets the end conditions ({r.message})")
    if not profile:
        raise PlanInfeasible(
            "no launch meets the end conditions at any final time in "
            f"[{lo:g}, {hi:g}] s with these parameters (the reach search found none)"
        )
    reach = Reach(
        max(v for _, v in profile), tuple(profile), options.speed_ms, time.perf_counter() - start
    )
    if not math.isfinite(reach.altitude_m):
        raise PlanInfeasible("the reach search returned a non-finite altitude")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, reach.to_json())
    say(f"the launch's reach: {reach.altitude_m:.3f} m ({reach.seconds:.1f} s)")
    return reach
