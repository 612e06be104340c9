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

The vehicle flies either plant: the longitudinal one (``plant.Plant``) or the 3D one
(``plant3d.Plant3D``), through the plant's :class:`~groundstation.hil.plant.BodyLayout`. With
the 3D plant the hand also holds the launch roll (``HandLaunch.roll_rad``, the plan's initial
bank), the throw is along the body x axis all the same (a roll about that axis leaves it in
the vertical plane of the launch), and the fold commands reach the wings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.plant import Plant, Truth
from groundstation.hil.plant3d import Plant3D

HAND_HEIGHT_M = 1.5


@dataclass(frozen=True)
class Release:
    t_s: float
    speed_ms: float
    angle_rad: float


class Vehicle:
    def __init__(
        self, plant: Plant | Plant3D, launch: HandLaunch, *, hand_height_m: float = HAND_HEIGHT_M
    ) -> None:
        if hand_height_m <= 0:
            raise ValueError(f"hand height must be > 0 m, got {hand_height_m}")
        self.plant = plant
        self.launch = launch
        self.floor_z = -hand_height_m
        self.t = 0.0
        self.throw_at: float | None = None
        self.release: Release | None = None
        self.landed_at: float | None = None
        self._lay = plant.layout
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
        x, lay = self.plant.x, self._lay
        x[lay.pitch] = self.launch.angle_rad
        x[lay.pitch_rate] = 0.0
        x[lay.px], x[lay.pz], x[lay.vx], x[lay.vz] = px, pz, vx, vz
        if self.plant.lateral:  # held level in yaw, at the launch bank, not moving sideways
            for i in (lay.yaw, lay.roll_rate, lay.yaw_rate, lay.py, lay.vy):
                x[i] = 0.0
            x[lay.roll] = self.launch.roll_rad

    def _hand(self, t: float) -> tuple[float, float, float, float]:
        if self.throw_at is None:
            return self.launch.hand_state(0.0)
        return self.launch.hand_state(t - self.throw_at)

    # ---- time ----------------------------------------------------------------------

    def advance(
        self,
        cmd_left: float,
        cmd_right: float,
        throttle: float,
        dt: float,
        folds: tuple[float, float] | None = None,
    ) -> Truth:
        """Hold the commands (rad, rad, 0..1; fold lengths right, left in m, None: open) for
        ``dt`` seconds; returns the truth after."""
        if dt <= 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        t0, t1 = self.t, self.t + dt
        lay = self._lay
        x = self.plant.x
        v0 = (x[lay.vx], x[lay.vy] if lay.vy is not None else 0.0, x[lay.vz])
        plant = self.plant

        def step(h: float, held: bool) -> float:
            if isinstance(plant, Plant3D):
                return plant.step(cmd_left, cmd_right, throttle, h, held, folds)
            return plant.step(cmd_left, cmd_right, throttle, h, held)

        sat = 0.0
        if self.landed_at is not None:  # on the floor: lies still, actuators keep moving
            sat = step(dt, True)
            x = self.plant.x
            for i in (lay.pitch_rate, lay.vx, lay.vz, lay.roll_rate, lay.yaw_rate, lay.vy):
                if i is not None:
                    x[i] = 0.0
            x[lay.pz] = self.floor_z
        elif self.release is not None:
            sat = step(dt, False)
        else:
            t_rel = None if self.throw_at is None else self.throw_at + self.launch.duration_s
            if t_rel is None or t1 < t_rel:
                sat = step(dt, True)
                self._set_body(*self._hand(t1))
            else:
                d1 = t_rel - t0
                if d1 > 0:
                    sat = step(d1, True) * d1 / dt
                self._set_body(*self._hand(t_rel))
                self.release = Release(t_rel, self.launch.speed_ms, self.launch.angle_rad)
                d2 = t1 - t_rel
                if d2 > 1e-12:
                    sat += step(d2, False) * d2 / dt
        self.t = t1
        x = self.plant.x
        ax, az = (x[lay.vx] - v0[0]) / dt, (x[lay.vz] - v0[2]) / dt
        ay = (x[lay.vy] - v0[1]) / dt if lay.vy is not None else 0.0
        if self.release is not None and self.landed_at is None and x[lay.pz] <= self.floor_z:
            self.landed_at = t1
        self.truth = self._truth(ax, az, sat, ay)
        return self.truth

    def _truth(self, ax: float, az: float, sat: float, ay: float = 0.0) -> Truth:
        plant, lay = self.plant, self._lay
        x = plant.x
        tail, tail_rate = plant.tail
        lateral: dict[str, float] = {}
        if isinstance(plant, Plant3D):
            fold_r, fold_l = plant.folds
            lateral = {
                "roll": float(x[lay.roll]), "yaw": float(x[lay.yaw]),
                "roll_rate": float(x[lay.roll_rate]), "yaw_rate": float(x[lay.yaw_rate]),
                "py": float(x[lay.py]), "vy": float(x[lay.vy]), "ay_mean": float(ay),
                "tail_rot": float(plant.tail_rotation), "fold_r": fold_r, "fold_l": fold_l,
            }  # fmt: skip
        return Truth(
            t_s=self.t,
            pitch=float(x[lay.pitch]),
            pitch_rate=float(x[lay.pitch_rate]),
            px=float(x[lay.px]),
            pz=float(x[lay.pz]),
            vx=float(x[lay.vx]),
            vz=float(x[lay.vz]),
            ax_mean=float(ax),
            az_mean=float(az),
            tail=float(tail),
            tail_rate=float(tail_rate),
            omega=float(x[lay.omega]),
            held=self.release is None,
            servo_rate_sat=float(sat),
            **lateral,
        )


def body_rates(truth: Truth) -> tuple[float, float, float]:
    """Body rates (p, q, r) in FRD axes (rad/s) from the Euler angle rates: what a gyro
    measures. The planner's roll, pitch, yaw are the aerospace ZYX angles of the NED frame
    (``R_ned = R_z(yaw) R_y(pitch) R_x(roll)``, model3d), so the usual kinematics hold."""
    sr, cr = math.sin(truth.roll), math.cos(truth.roll)
    sp, cp = math.sin(truth.pitch), math.cos(truth.pitch)
    rd, pd, yd = truth.roll_rate, truth.pitch_rate, truth.yaw_rate
    return rd - yd * sp, pd * cr + yd * sr * cp, -pd * sr + yd * cr * cp


def specific_force_body(truth: Truth, gravity: float) -> tuple[float, float, float]:
    """Specific force (acceleration minus gravity) in body FRD axes (x forward, y right,
    z down): ``R_ned^T (a_ned - g_ned)`` with ``a_ned = (a_x, -a_y, -a_z)`` of the planner's
    world frame (x forward, y left, z up)."""
    c, s = math.cos(truth.pitch), math.sin(truth.pitch)
    fx_w, fz_w = truth.ax_mean, truth.az_mean + gravity  # world x forward, z up
    n, e, d = fx_w, -truth.ay_mean, -fz_w  # NED, gravity reaction included
    sr, cr = math.sin(truth.roll), math.cos(truth.roll)
    sy, cy = math.sin(truth.yaw), math.cos(truth.yaw)
    # R_ned^T v for R_ned = R_z(yaw) R_y(pitch) R_x(roll); with roll = yaw = 0 this is the
    # longitudinal (fx, fz) to the bit: (c n + s fz_w, s n - c fz_w)
    a1 = cy * n + sy * e  # R_z^T
    b1 = -sy * n + cy * e
    a2 = c * a1 - s * d  # R_y^T
    d2 = s * a1 + c * d
    return a2, cr * b1 + sr * d2, -sr * b1 + cr * d2
