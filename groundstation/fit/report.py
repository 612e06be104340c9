"""What a fit gives back: a parameter file the planner takes, a summary, a figure.

* :func:`fitted_params` / :func:`params_toml`: the input parameter set with the identified
  scale factors replaced, as a complete ``b2_params.toml``-style file (``b2gs plan launch
  --params fitted.toml``), its header naming the flights, each estimate with its standard
  error, and the parameters the flights did not identify (kept at their input values);
* :func:`summary`: the same as a JSON-able dict;
* :func:`plot_fit`: each flight's pitch, altitude and body-x specific force as the flight
  computer logged them, against the model flown from the fitted launch with the logged
  commands, before (the input parameters) and after the fit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.fileio import atomic_path
from groundstation.fit.data import FlightData
from groundstation.fit.estimator import Estimate
from groundstation.fit.model import IDX_PITCH, IDX_PZ, IDX_VX, IDX_VZ, FitModel
from groundstation.fit.problem import Noise, Problem
from groundstation.planning.params import B2Params, to_toml


def fitted_params(params: B2Params, est: Estimate) -> B2Params:
    """``params`` with the identified scale factors at their estimates."""
    values = {n: float(v) for n, v in zip(est.names, est.values, strict=True)}
    return params.with_values(aero=values)


def params_toml(params: B2Params, est: Estimate, sources: Sequence[str]) -> str:
    lines = [
        "B2 parameters with aerodynamic scale factors fitted by b2gs fit-model to the",
        f"flight computer's logs {', '.join(sources)}.",
    ]
    for n, v, se in zip(est.names, est.values, est.se, strict=True):
        held = " (held at its [fit] bound)" if n in est.at_bound else ""
        lines.append(f"aero.{n} = {v:.6f} +- {se:.6f} (1 standard error){held}")
    for n, why in est.unidentified.items():
        lines.append(f"aero.{n} not identified, kept at {getattr(params.aero, n):g}: {why}")
    for name, why in est.excluded.items():
        lines.append(f"flight {name} left out: {why}")
    lines.append(f"residual variance factor {est.s2:.3f} ({est.dof} degrees of freedom).")
    return to_toml(fitted_params(params, est), header="\n".join(lines))


def summary(est: Estimate) -> dict[str, Any]:
    """The fit as plain data (``b2gs fit-model --json``)."""
    return {
        "parameters": {
            n: {"value": float(v), "prior": float(p), "se": float(s), "at_bound": n in est.at_bound}
            for n, v, p, s in zip(est.names, est.values, est.prior, est.se, strict=True)
        },
        "correlation": {
            f"{a}/{b}": float(est.correlation[i, j])
            for i, a in enumerate(est.names)
            for j, b in enumerate(est.names)
            if i < j
        },
        "unidentified": dict(est.unidentified),
        "excluded_flights": dict(est.excluded),
        "flights": [
            {
                "name": f.name,
                "launch_speed_ms": f.launch_speed_ms,
                "launch_speed_se": f.launch_speed_se,
                "launch_angle_deg": f.launch_angle_deg,
                "launch_angle_se_deg": f.launch_angle_se_deg,
                "pitch_deg": f.pitch_deg,
                "ticks": f.samples,
                "window_s": f.window_s,
                "offsets": f.offsets,
                "residual_rms_sigmas": f.rms,
            }
            for f in est.flights
        ],
        "iterations": est.iterations,
        "cost_before": est.cost_before,
        "cost": est.cost,
        "residual_variance_factor": est.s2,
        "dof": est.dof,
        "seconds": est.seconds,
    }


def predictions(
    model: FitModel, flights: Sequence[FlightData], est: Estimate
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per flight (the ones fitted), the body states ``(before, after)``: the model flown
    from the fitted first node with the logged commands, at the input and at the fitted
    scale factors."""
    used = [f for f in flights if f.name not in est.excluded]
    prob = Problem(model, used, [], Noise.vn100())
    after_k = est.fitted_scales(model.scales)
    out = []
    for f, X in enumerate(est.trajectories):
        before = prob.simulate(X[0], f, model.scales)
        after = prob.simulate(X[0], f, after_k)
        out.append((before, after))
    return out


def _specific_force_x(X: np.ndarray, dt: float, g: float) -> np.ndarray:
    th = X[1:, IDX_PITCH]
    ax = np.diff(X[:, IDX_VX]) / dt
    az = np.diff(X[:, IDX_VZ]) / dt + g
    return np.cos(th) * ax + np.sin(th) * az


def plot_fit(
    model: FitModel, flights: Sequence[FlightData], est: Estimate, path: str | Path
) -> Path:
    """The figure of the module doc (one column per flight), written atomically."""
    import matplotlib  # noqa: PLC0415 (slow import, only for plots)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    used = [f for f in flights if f.name not in est.excluded]
    preds = predictions(model, used, est)
    g = model.params.environment.gravity_ms2
    n = len(used)
    fig, axes = plt.subplots(3, n, figsize=(4.2 * n, 7.5), squeeze=False, sharex="col")
    for c, (fl, fe, (before, after)) in enumerate(zip(used, est.flights, preds, strict=True)):
        s, e = fl.start, fl.stop + 1
        t = fl.t_s[s:e] - fl.t_s[s]
        off = fe.offsets
        meas = [
            np.degrees(fl.pitch_rad[s:e] - off["pitch_bias_rad"]),
            fl.alt_m[s:e] - off["alt0_m"],
            fl.acc_x_ms2[s + 1 : e] - off["accx_bias_ms2"],
        ]
        labels = ("pitch (deg)", "altitude above release (m)", "body-x specific force (m/s^2)")
        for r, (ax, y, label) in enumerate(zip(axes[:, c], meas, labels, strict=True)):
            tt = t if r < 2 else t[1:]
            ax.plot(tt, y, ".", ms=2.5, color="tab:red", label="flight computer's log")
            for X, style, name in ((before, "--", "model before"), (after, "-", "model after")):
                if r == 0:
                    yy = np.degrees(X[:, IDX_PITCH])
                elif r == 1:
                    yy = X[:, IDX_PZ]
                else:
                    yy = _specific_force_x(X, fl.dt_s, g)
                ax.plot(tt, yy, style, lw=1.0, color="tab:blue" if "after" in name else "gray",
                        label=name)  # fmt: skip
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[0, c].set_title(
            f"{Path(fl.name).name}: {fe.launch_speed_ms:.2f} m/s at {fe.launch_angle_deg:.1f} deg",
            fontsize=9,
        )
        axes[-1, c].set_xlabel("time after release (s)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fitted = ", ".join(
        f"{n} {v:.4f}+-{se:.4f}" for n, v, se in zip(est.names, est.values, est.se, strict=True)
    )
    fig.suptitle(f"b2gs fit-model: {fitted or 'nothing identified'}", fontsize=10)
    fig.tight_layout()
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=110, format=target.suffix.lstrip(".") or "png")
    plt.close(fig)
    return target


def text_lines(est: Estimate) -> list[str]:
    """The fit for a terminal."""
    lines = []
    for n, v, p, se in zip(est.names, est.values, est.prior, est.se, strict=True):
        change = 100 * (v / p - 1) if p else math.nan
        bound = "  (at its [fit] bound)" if n in est.at_bound else ""
        lines.append(f"{n:<14} {v:.5f} +- {se:.5f}  ({change:+.2f} % from {p:g}){bound}")
    for i, a in enumerate(est.names):
        for j, b in enumerate(est.names):
            if i < j:
                lines.append(f"correlation {a}/{b}: {est.correlation[i, j]:+.3f}")
    for n, why in est.unidentified.items():
        lines.append(f"{n:<14} not identified: {why}")
    for name, why in est.excluded.items():
        lines.append(f"flight {name} left out: {why}")
    for f in est.flights:
        lines.append(
            f"flight {f.name}: launch {f.launch_speed_ms:.3f} +- {f.launch_speed_se:.3f} m/s at "
            f"{f.launch_angle_deg:.2f} +- {f.launch_angle_se_deg:.2f} deg, {f.samples} ticks; "
            "residual RMS (sigmas) " + ", ".join(f"{k} {v:.2f}" for k, v in f.rms.items())
        )
    lines.append(
        f"{est.iterations} Gauss-Newton iterations in {est.seconds:.1f} s; residual variance "
        f"factor {est.s2:.3f} ({est.dof} dof); cost {est.cost_before:.4g} -> {est.cost:.4g}"
    )
    return lines
