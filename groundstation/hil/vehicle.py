"""The vehicle over virtual time: the plant, the hand that holds and throws it, the floor.

Phases: ``held`` (in the hand, still, at the launch pitch) -> ``throw`` (the hand accelerates
it, see ``launch_profile``) -> ``free`` (released: the dynamics fly it) -> ``landed``. The
release can fall inside a tick: the tick is then split at the release instant, so the
release speed and position are exact whatever the throw timing.

The floor is ``hand_height_m`` (default 1.5 m, a standing adult's throwing hand; assumed) below
the release point, which is the planner's origin ``p_z = 0``. The flight ends when the body
CoM reaches it (wingtips and tail are not checked: a contact a few cm earlier does not change
what the summary measures); from then on it lies still on the floor (an interactive session
may keep ticking).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.plant import (
    IDX_OMEGA,
    IDX_PITCH,
    IDX_PX,
    IDX_PZ,
    IDX_QD,
    IDX_VX,
    IDX_VZ,
    Plant,
    Truth,
)

HAND_HEIGHT_M = 1.5


@dataclass(frozen=True)
class Release:
    t_s: float
    speed_ms: float
    angle_rad: float


class Vehicle:
    def __init__(self, plant: Plant, launch: HandLaunch, *, hand_height_m: float = HAND_HEIGHT_M):
        if hand_height_m <= 0:
            raise ValueError(f"hand height must be > 0 m, got {hand_height_m}")
        self.plant = plant
        self.launch = launch
        self.floor_z = -hand_height_m
        self.t = 0.0
        self.throw_at: float | None = None
        self.release: Release | None = None
        self.landed_at: float | None = None
        self._set_body(*launch.hand_state(0.0))
        self.truth = self._truth(0.0, 0.0, 0.0)

    # ---- hand ----------------------------------------------------------------------

    def schedule_throw(self, at_s: float) -> None:
        """Start the throw at virtual time ``at_s`` (not before now)."""
        if self.throw_at is not None:
            raise RuntimeError("the vehicle has already been thrown")
        self.throw_at = max(at_s, self.t)

    @property
    def phase(self) -> str:
        if self.landed_at is not None:
            return "landed"
        if self.release is not None:
            return "free"
        if self.throw_at is not None and self.t >= self.throw_at:
            return "throw"
        return "held"

    def _set_body(self, px: float, pz: float, vx: float, vz: float) -> None:
        x = self.plant.x
        x[IDX_PITCH] = self.launch.angle_rad
        x[IDX_QD] = 0.0
        x[IDX_PX], x[IDX_PZ], x[IDX_VX], x[IDX_VZ] = px, pz, vx, vz

    def _hand(self, t: float) -> tuple[float, float, float, float]:
        if self.throw_at is None:
            return self.launch.hand_state(0.0)
        return self.launch.hand_state(t - self.throw_at)

    # ---- time ----------------------------------------------------------------------

    def advance(self, cmd_left: float, cmd_right: float, throttle: float, dt: float) -> Truth:
        """Hold the commands (rad, rad, 0..1) for ``dt`` seconds; returns the truth after."""
        if dt <= 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        t0, t1 = self.t, self.t + dt
        x = self.plant.x
        v0 = (x[IDX_VX], x[IDX_VZ])
        step = self.plant.step
        sat = 0.0
        if self.landed_at is not None:  # on the floor: lies still, actuators keep moving
            sat = step(cmd_left, cmd_right, throttle, dt, True)
            x = self.plant.x
            x[IDX_QD] = x[IDX_VX] = x[IDX_VZ] = 0.0
            x[IDX_PZ] = self.floor_z
        elif self.release is not None:
            sat = step(cmd_left, cmd_right, throttle, dt, False)
        else:
            t_rel = None if self.throw_at is None else self.throw_at + self.launch.duration_s
            if t_rel is None or t1 < t_rel:
                sat = step(cmd_left, cmd_right, throttle, dt, True)
                self._set_body(*self._hand(t1))
            else:
                d1 = t_rel - t0
                if d1 > 0:
                    sat = step(cmd_left, cmd_right, throttle, d1, True) * d1 / dt
                self._set_body(*self._hand(t_rel))
                self.release = Release(t_rel, self.launch.speed_ms, self.launch.angle_rad)
                d2 = t1 - t_rel
                if d2 > 1e-12:
                    sat += step(cmd_left, cmd_right, throttle, d2, False) * d2 / dt
        self.t = t1
        x = self.plant.x
        ax, az = (x[IDX_VX] - v0[0]) / dt, (x[IDX_VZ] - v0[1]) / dt
        if self.release is not None and self.landed_at is None and x[IDX_PZ] <= self.floor_z:
            self.landed_at = t1
        self.truth = self._truth(ax, az, sat)
        return self.truth

    def _truth(self, ax: float, az: float, sat: float) -> Truth:
        x = self.plant.x
        tail, tail_rate = self.plant.tail
        return Truth(
            t_s=self.t,
            pitch=float(x[IDX_PITCH]),
            pitch_rate=float(x[IDX_QD]),
            px=float(x[IDX_PX]),
            pz=float(x[IDX_PZ]),
            vx=float(x[IDX_VX]),
            vz=float(x[IDX_VZ]),
            ax_mean=float(ax),
            az_mean=float(az),
            tail=float(tail),
            tail_rate=float(tail_rate),
            omega=float(x[IDX_OMEGA]),
            held=self.release is None,
            servo_rate_sat=float(sat),
        )


def specific_force_body(truth: Truth, gravity: float) -> tuple[float, float]:
    """Specific force (acceleration minus gravity) in body FRD axes: (x forward, z down)."""
    c, s = math.cos(truth.pitch), math.sin(truth.pitch)
    fx_w, fz_w = truth.ax_mean, truth.az_mean + gravity  # world x forward, z up
    return fx_w * c + fz_w * s, fx_w * s - fz_w * c


def as_array(truths: list[Truth]) -> np.ndarray:
    """Rows ``(t, pitch, pitch_rate, px, pz, vx, vz, tail)`` for analysis and plots."""
    return np.array(
        [(r.t_s, r.pitch, r.pitch_rate, r.px, r.pz, r.vx, r.vz, r.tail) for r in truths]
    )
