"""The hand launch: held still, thrown along the pitch direction, released.

The paper launches B2 "by hand at approximately 9 m/s at the initial pitch angle selected by
the optimizer", and the flight computer starts the reference when it senses "the spike in
x-acceleration" of the throw. The plant reproduces that:

1. **hold**: after arming, the vehicle sits still in the hand for ``delay_s`` at the launch
   pitch (the IMU reads gravity only);
2. **throw**: constant acceleration ``speed / duration`` along the body x axis (the pitch
   direction, so there is no angle of attack at release, as the paper's eq. 9 demands) for
   ``duration_s`` (default 0.1 s: about 9 g, a brisk overhand throw); the accelerometer's
   body-x specific force is ``speed / duration + g sin(pitch)``, far above the trigger;
3. **release** at the planner's origin ``(p_x, p_z) = (0, 0)`` with speed ``speed_ms`` along
   the pitch ``angle_rad`` and zero pitch rate; from then on the dynamics fly it.

The throw therefore starts ``speed * duration / 2`` behind the release point along the launch
direction. Perturbations (speed, angle, duration, delay) are Gaussian with standard deviations
in :class:`LaunchSpread`, drawn from a seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: The paper's launch speed (section IV and eq. 9's v0).
PAPER_SPEED_MS = 9.0


@dataclass(frozen=True)
class HandLaunch:
    angle_rad: float
    speed_ms: float = PAPER_SPEED_MS
    duration_s: float = 0.10
    delay_s: float = 0.30
    #: the bank held in the hand and at release (the turn's initial roll; 3D plant only)
    roll_rad: float = 0.0

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"throw duration must be > 0 s, got {self.duration_s}")
        if self.speed_ms < 0:
            raise ValueError(f"release speed must be >= 0 m/s, got {self.speed_ms}")
        if self.delay_s < 0:
            raise ValueError(f"hold delay must be >= 0 s, got {self.delay_s}")
        if not -math.pi / 2 < self.angle_rad < math.pi / 2:
            raise ValueError(f"launch angle {math.degrees(self.angle_rad):.1f} deg out of range")
        if not -math.pi / 2 < self.roll_rad < math.pi / 2:
            raise ValueError(f"launch roll {math.degrees(self.roll_rad):.1f} deg out of range")

    @property
    def accel_ms2(self) -> float:
        return self.speed_ms / self.duration_s

    @property
    def direction(self) -> tuple[float, float]:
        return math.cos(self.angle_rad), math.sin(self.angle_rad)

    @property
    def start_position(self) -> tuple[float, float]:
        """(p_x, p_z) of the hand when the throw starts; release is at (0, 0)."""
        back = 0.5 * self.speed_ms * self.duration_s
        cx, cz = self.direction
        return -back * cx, -back * cz

    def kinematics(self, tau: float) -> tuple[float, float, float]:
        """Distance along the launch direction, speed and acceleration ``tau`` s after the
        throw starts (clipped to [0, duration])."""
        a = self.accel_ms2
        t = min(max(tau, 0.0), self.duration_s)
        back = 0.5 * self.speed_ms * self.duration_s
        acc = a if 0.0 <= tau < self.duration_s else 0.0
        return -back + 0.5 * a * t * t, a * t, acc

    def hand_state(self, tau: float) -> tuple[float, float, float, float]:
        """(p_x, p_z, v_x, v_z) of the held vehicle ``tau`` s after the throw starts."""
        s, v, _ = self.kinematics(tau)
        cx, cz = self.direction
        return s * cx, s * cz, v * cx, v * cz


@dataclass(frozen=True)
class LaunchSpread:
    """Standard deviations of the hand-launch perturbations (0: exact)."""

    speed_sd_ms: float = 0.5
    angle_sd_deg: float = 2.0
    duration_sd_s: float = 0.01
    delay_sd_s: float = 0.05
    #: the bank at release (assumed as the launch angle's); drawn only for the 3D plant
    roll_sd_deg: float = 2.0

    def __post_init__(self) -> None:
        for name in ("speed_sd_ms", "angle_sd_deg", "duration_sd_s", "delay_sd_s",
                     "roll_sd_deg"):  # fmt: skip
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def none(cls) -> LaunchSpread:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


def perturbed(nominal: HandLaunch, spread: LaunchSpread, rng: np.random.Generator) -> HandLaunch:
    """One hand launch drawn around ``nominal`` (always four draws, in a fixed order)."""
    d_speed, d_angle, d_dur, d_delay = rng.standard_normal(4)
    return replace(
        nominal,
        speed_ms=max(0.0, nominal.speed_ms + spread.speed_sd_ms * d_speed),
        angle_rad=nominal.angle_rad + math.radians(spread.angle_sd_deg) * d_angle,
        duration_s=max(0.02, nominal.duration_s + spread.duration_sd_s * d_dur),
        delay_s=max(0.0, nominal.delay_s + spread.delay_sd_s * d_delay),
    )


def perturbed_roll(nominal: HandLaunch, spread: LaunchSpread, rng: np.random.Generator
                   ) -> HandLaunch:  # fmt: skip
    """The launch bank drawn around ``nominal.roll_rad`` (one draw, from the lateral
    generator: a longitudinal flight's draws are those of :func:`perturbed` alone)."""
    (d_roll,) = rng.standard_normal(1)
    return replace(nominal, roll_rad=nominal.roll_rad + math.radians(spread.roll_sd_deg) * d_roll)
