"""A planned reference (``.b2r``) as the HIL side uses it: checked, in SI arrays.

The file is checked exactly as the ground station checks it before an upload
(:func:`groundstation.link.client.validate_reference`: format, CRC, required channels), so a
bad file is refused before any process is started. The launch angle of the hand throw is the
reference's first pitch sample (the planner's ``q_y0``, eq. 9 of the paper).

A reference with ``roll`` and ``yaw`` channels is *lateral* (the banked turn): it is flown on
the 3D plant, the hand holds its first roll sample, and its fold and tail-rotation channels
are kept for the analysis (absent ones read as wings open and no rotation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from groundstation.errors import HilError
from groundstation.fileio import read_input, shown
from groundstation.link.client import validate_reference
from protocols import b2r
from protocols.wire import REF_STORE_BYTES


@dataclass(frozen=True)
class Reference:
    path: str
    data: bytes
    table: b2r.ReferenceTable
    t: np.ndarray  # s since the launch trigger, one per sample
    pitch: np.ndarray  # rad
    alt: np.ndarray  # m above the launch point
    tail: np.ndarray  # rad
    throttle: np.ndarray  # 0..1
    roll: np.ndarray | None = None  # rad; the lateral channels (None: a launch)
    yaw: np.ndarray | None = None
    tail_rot: np.ndarray | None = None
    fold_r: np.ndarray | None = None  # m
    fold_l: np.ndarray | None = None
    #: m, the plan's CoM path when the table carries it (ground only: not read on board)
    px: np.ndarray | None = None
    py: np.ndarray | None = None

    @property
    def lateral(self) -> bool:
        return self.roll is not None and self.yaw is not None

    @property
    def launch_roll_rad(self) -> float:
        return float(self.roll[0]) if self.roll is not None else 0.0

    @property
    def duration_s(self) -> float:
        return self.table.duration_s

    @property
    def launch_angle_rad(self) -> float:
        return float(self.pitch[0])

    @property
    def identity(self) -> int:
        return self.table.identity


def from_bytes(data: bytes, source: str = "reference") -> Reference:
    table = validate_reference(data, source)
    names = {c.name for c in table.channels}
    period = table.sample_period_us / 1e6
    t = np.array(table.column("time")) if "time" in names else np.arange(table.n_samples) * period
    pitch = np.array(table.column("pitch"))
    angle = math.degrees(pitch[0])
    if not -80.0 < angle < 80.0:
        raise HilError(
            f"{source}: first pitch sample {angle:.1f} deg is not a hand-launch angle "
            "(expected within +-80 deg)"
        )

    def opt(name: str) -> np.ndarray | None:
        return np.array(table.column(name)) if name in names else None

    return Reference(
        path=source,
        data=data,
        table=table,
        t=t,
        pitch=pitch,
        alt=np.array(table.column("alt")),
        tail=np.array(table.column("tail")),
        throttle=np.array(table.column("throttle")),
        roll=opt("roll"),
        yaw=opt("yaw"),
        tail_rot=opt("tail_rot"),
        fold_r=opt("fold_r"),
        fold_l=opt("fold_l"),
        px=opt("px"),
        py=opt("py"),
    )


def load(path: str | Path) -> Reference:
    """Read and check ``path``; ``InputError``/``ReferenceFormatError`` name the file."""
    data = read_input(
        path, what="reference", max_bytes=REF_STORE_BYTES, limit="the flight computer's store"
    )
    return from_bytes(data, shown(path))
