"""Where ``b2gs hil`` and ``b2gs demo`` get a reference when none is given.

The default launch plan is made once by the planner (``groundstation.planning``) and cached
as ``<b2gs cache>/plans/default-launch-<key>.b2r``, the key hashing the planner's default
parameters, launch options and source, so later runs start flying at once (planning takes
about 25 s). ``b2gs plan launch --out FILE.b2r`` makes
the same file by hand.
"""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.errors import HilError
from groundstation.fileio import write_atomic
from groundstation.hil.reference import Reference, from_bytes
from protocols import b2r
from protocols.dialect import cache_dir
from protocols.hil import TICK_US


def _planner() -> Callable[[], bytes] | None:
    """The planner's default launch as ``.b2r`` bytes, if this installation has a planner.

    The planner's own exporter (``groundstation.planning.reference_export``) is used when it
    exists; otherwise the plan's Hermite-Simpson interpolant is sampled here at 100 Hz into
    the channels the flight computer reads.
    """
    try:
        launch = importlib.import_module("groundstation.planning.launch")
    except ImportError:
        return None
    plan_launch = getattr(launch, "plan_launch", None)
    if plan_launch is None:
        return None
    exporter = None
    try:
        export = importlib.import_module("groundstation.planning.reference_export")
        for name in ("reference_bytes", "to_b2r_bytes", "encode_plan"):
            exporter = exporter or getattr(export, name, None)
    except ImportError:
        pass

    def run() -> bytes:
        plan = plan_launch()
        if exporter is not None:
            return bytes(exporter(plan))
        return sample_plan(plan.result)

    return run


def sample_plan(result: Any) -> bytes:
    """``.b2r`` of a launch ``Result`` (state ``q_y, p_x, p_z, q_DV, dq_y, dp_x, dp_z, dq_DV``)
    sampled every 10 ms from its start to its end, full throttle throughout."""
    n = int(np.floor((result.tf - result.t0) * 1e6 / TICK_US + 1e-9)) + 1
    t = result.t0 + np.arange(n) * (TICK_US / 1e6)
    x = np.asarray(result.state(t))
    if x.shape[0] != n:
        x = x.T
    cols = {
        "time": (t - result.t0).tolist(),
        "pitch": x[:, 0].tolist(),
        "pitch_rate": x[:, 4].tolist(),
        "alt": x[:, 2].tolist(),
        "climb": x[:, 6].tolist(),
        "tail": x[:, 3].tolist(),
        "throttle": [1.0] * n,
    }
    return b2r.encode(b2r.from_columns(cols, TICK_US))


def _key() -> str:
    """Hash of what the default plan depends on: the parameters, the launch options and the
    planner's source, so a changed planner never serves a stale plan."""
    from groundstation.planning.params import default_toml  # noqa: PLC0415

    h = hashlib.sha256(default_toml().encode())
    try:
        launch = importlib.import_module("groundstation.planning.launch")
    except ImportError:
        return h.hexdigest()[:12]
    h.update(repr(launch.LaunchOptions()).encode())
    for name in ("launch", "reference_export", "longitudinal", "pfl", "aero", "kinematics"):
        src = Path(str(launch.__file__)).with_name(f"{name}.py")
        if src.exists():
            h.update(src.read_bytes())
    return h.hexdigest()[:12]


def cached_path() -> Path:
    return cache_dir() / "plans" / f"default-launch-{_key()}.b2r"


def default_reference(*, log: Callable[[str], None] = print) -> Reference:
    """The cached default launch plan, planning it first when there is none."""
    path = cached_path()
    if path.exists():
        return from_bytes(path.read_bytes(), str(path))
    plan = _planner()
    if plan is None:
        raise HilError(
            "no default launch plan: this installation has no launch planner "
            "(groundstation.planning.launch); give one with --ref FILE.b2r"
        )
    log("planning the default launch (once; the plan is cached) ...")
    data = plan()
    ref = from_bytes(data, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data)  # parallel runs see all or nothing
    return ref
