"""A reference made by flying the plant open loop: feasible by construction.

From the planner's initial state (release at ``v0`` along the launch angle, eq. 9's ``g2``)
with the wings flapping at full speed from ``t = 0`` and the tail held at ``tail_rad``, the
plant is integrated for ``duration_s`` and sampled at 100 Hz into the ``.b2r`` channels the
planner exports (time, pitch, pitch_rate, alt, climb, tail, throttle).

It is not an optimized launch (no altitude target): it is a reference the vehicle can follow
exactly, used by the tests and the benchmark to separate what the HIL loop does from what the
optimizer chose, and a fallback when no plan is available.
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.hil.plant import (
    IDX_OMEGA,
    IDX_PITCH,
    IDX_PX,
    IDX_PZ,
    IDX_QD,
    IDX_THL,
    IDX_THR,
    IDX_VX,
    IDX_VZ,
    NX,
    Plant,
)
from protocols import b2r
from protocols.hil import TICK_US


def simulated_reference(
    plant: Plant,
    *,
    angle_rad: float = math.radians(20.0),
    speed_ms: float = 9.0,
    duration_s: float = 1.5,
    tail_rad: float = 0.0,
) -> bytes:
    """``.b2r`` bytes of the open-loop flight (see the module docstring)."""
    n = round(duration_s * 1e6 / TICK_US)
    if n < 2:
        raise ValueError(f"duration {duration_s} s is shorter than two samples")
    x = np.zeros(NX)
    x[IDX_PITCH] = angle_rad
    x[IDX_VX], x[IDX_VZ] = speed_ms * math.cos(angle_rad), speed_ms * math.sin(angle_rad)
    x[IDX_THL] = x[IDX_THR] = tail_rad
    x[IDX_OMEGA] = plant.model.omega_nominal
    plant.set_state(x)
    dt = TICK_US / 1e6
    rows = []
    for k in range(n):
        s = plant.x
        rows.append((k * dt, s[IDX_PITCH], s[IDX_QD], s[IDX_PZ], s[IDX_VZ], s[IDX_PX]))
        plant.step(tail_rad, tail_rad, 1.0, dt, False)
    a = np.array(rows)
    cols: dict[str, list[float]] = {
        "time": a[:, 0].tolist(),
        "pitch": a[:, 1].tolist(),
        "pitch_rate": a[:, 2].tolist(),
        "alt": a[:, 3].tolist(),
        "climb": a[:, 4].tolist(),
        "tail": [tail_rad] * n,
        "throttle": [1.0] * n,
    }
    return b2r.encode(b2r.from_columns(cols, TICK_US))
