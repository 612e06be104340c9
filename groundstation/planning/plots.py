"""Figures of the planner (matplotlib, Agg backend, written atomically)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from groundstation.trajopt.result import Result

DEG = np.pi / 180.0


def plot_launch(plan: object, path: str | Path) -> Path:
    """Fig. 4: body CoM position (p_x, p_z) and tail angle q_DV against time."""
    import matplotlib  # noqa: PLC0415 (slow import, only for plots)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    r = getattr(plan, "result", plan)
    if not isinstance(r, Result):
        raise TypeError(f"expected a LaunchPlan or a Result, got {type(plan).__name__}")
    t = np.linspace(r.t0, r.tf, 600)
    x = np.atleast_2d(r.state(t))
    idx = {n: i for i, n in enumerate(r.state_names)}
    fig, axes = plt.subplots(3, 1, figsize=(5, 6), sharex=True)
    axes[0].plot(t, x[:, idx["p_x"]], color="tab:blue")
    axes[0].set_ylabel("p_x (m)")
    axes[1].plot(t, x[:, idx["p_z"]], color="tab:blue")
    axes[1].set_ylabel("p_z (m)")
    axes[2].plot(t, x[:, idx["q_DV"]] / DEG, color="tab:blue")
    axes[2].set_ylabel("q_DV (deg)")
    axes[2].set_xlabel("time (s)")
    angle = r.x[0, idx["q_y"]] / DEG
    axes[0].set_title(f"launch: q_y0 = {angle:.1f} deg, t_f = {r.tf:.2f} s")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    target = Path(path)
    tmp = target.with_name(f".{target.stem}.{os.getpid()}.tmp{target.suffix}")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, target)
    return target
