"""Load-cell thrust fit of the pronation amplitude (paper section II.C, Fig. 3).

**Data file** (CSV, one header row, 1 kHz)::

    time_s,fx_n,flap_hz
    0.000,0.135,0
    ...

* ``time_s``: seconds, uniformly sampled (the JR3 recording runs at 1000 Hz);
* ``fx_n``: net x force (forward, inertial frame) measured on the sensor, newtons, as recorded
  (sensor bias and quantization to the 0.005 N resolution included);
* ``flap_hz``: the flapping frequency commanded during that sample; ``0`` marks the
  no-flapping segment used to remove the bias. Samples of equal frequency form a segment.

**Processing**: subtract the mean of the ``flap_hz == 0`` samples, low-pass with a 6th-order
Butterworth at 50 Hz run forwards and backwards (zero phase, ``sosfiltfilt``), drop
:data:`EDGE_S` seconds at both ends of each segment (motor spin-up, filter edges), then average
over the largest whole number of flap cycles left. The flapping wings' inertial reaction is
periodic and averages out over whole cycles; what remains is the thrust.

**Model**: the body clamped (``q_y = p_x = p_z = 0`` and at rest), wings flapping and
pronating along their references at the segment's frequency; the mean over one cycle of the
x generalized aerodynamic force ``Gamma_px`` (uniform samples over one period, exact for a
periodic integrand up to round-off). The pronation amplitude is fitted by least squares over
all frequencies (coarse scan, then bounded scalar minimisation).
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from scipy import optimize, signal

from groundstation.errors import InputError, ParameterError
from groundstation.fileio import atomic_path, read_input, shown, write_atomic
from groundstation.planning.longitudinal import LongitudinalModel, build_model
from groundstation.planning.params import B2Params
from groundstation.planning.pfl import wing_references

SAMPLE_RATE_HZ = 1000.0
CUTOFF_HZ = 50.0
FILTER_ORDER = 6
EDGE_S = 0.2
RESOLUTION_N = 0.005
COLUMNS = ("time_s", "fx_n", "flap_hz")
SAMPLES_PER_CYCLE = 240
DEFAULT_DATA = Path(__file__).with_name("data") / "loadcell_synthetic.csv"


@dataclass(frozen=True)
class LoadCellData:
    time_s: np.ndarray
    fx_n: np.ndarray
    flap_hz: np.ndarray


@dataclass(frozen=True)
class ThrustFit:
    """Result of :func:`fit_pronation`: fitted amplitude, per-frequency data and model means."""

    amplitude_deg: float
    frequencies_hz: tuple[float, ...]
    measured_n: tuple[float, ...]
    model_n: tuple[float, ...]
    rms_residual_n: float
    bias_n: float


def read_csv(path: str | Path) -> LoadCellData:
    """Read a load-cell CSV (see the module docstring); refuses missing columns and bad rows."""
    p = Path(path)
    try:
        text = read_input(p, what="load-cell file").decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"load-cell file {shown(p)} is not UTF-8 (byte {exc.start})") from None
    if "\0" in text:
        raise InputError(f"load-cell file {shown(p)} holds NUL bytes: not a CSV")
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ParameterError(f"{p}: missing column(s) {missing}; expected {list(COLUMNS)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                rows.append([float(row[c]) for c in COLUMNS])
            except (TypeError, ValueError):
                raise ParameterError(f"{p}:{line}: not a number in {row}") from None
    if len(rows) < 10:
        raise ParameterError(f"{p}: only {len(rows)} samples")
    arr = np.asarray(rows)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{p}: contains NaN or infinite values")
    return LoadCellData(arr[:, 0], arr[:, 1], arr[:, 2])


def write_csv(data: LoadCellData, path: str | Path) -> None:
    """Write ``data`` in the documented format (atomically)."""
    lines = [",".join(COLUMNS)]
    for t, fx, fz in zip(data.time_s, data.fx_n, data.flap_hz, strict=True):
        lines.append(f"{t:.3f},{fx:.3f},{fz:g}")
    write_atomic(path, "\n".join(lines) + "\n")


def _segments(flap_hz: np.ndarray) -> list[tuple[int, int, float]]:
    """Contiguous runs of equal frequency as ``(start, stop, hz)``."""
    edges = np.flatnonzero(np.diff(flap_hz) != 0) + 1
    bounds = np.concatenate([[0], edges, [flap_hz.size]])
    return [(int(a), int(b), float(flap_hz[a])) for a, b in itertools.pairwise(bounds)]


def mean_forces(data: LoadCellData) -> tuple[float, dict[float, float]]:
    """``(bias, {frequency: mean net x force})`` after bias removal, filtering and averaging."""
    dt = np.diff(data.time_s)
    fs = 1.0 / float(np.median(dt))
    if not math.isclose(fs, SAMPLE_RATE_HZ, rel_tol=0.01):
        raise ParameterError(f"load-cell data sampled at {fs:.1f} Hz; expected {SAMPLE_RATE_HZ:g}")
    if np.any(data.flap_hz < 0):
        raise ParameterError("flap_hz must be >= 0")
    still = data.flap_hz == 0
    if not np.any(still):
        raise ParameterError("no flap_hz == 0 segment to remove the sensor bias")
    bias = float(np.mean(data.fx_n[still]))
    sos = signal.butter(FILTER_ORDER, CUTOFF_HZ, fs=fs, output="sos")
    filtered = signal.sosfiltfilt(sos, data.fx_n - bias)
    edge = round(EDGE_S * fs)
    sums: dict[float, list[float]] = {}
    for start, stop, hz in _segments(data.flap_hz):
        if hz == 0:
            continue
        a, b = start + edge, stop - edge
        n_cycle = fs / hz
        cycles = int((b - a) / n_cycle)
        if cycles < 1:
            raise ParameterError(
                f"the {hz:g} Hz segment is too short for one whole cycle after trimming "
                f"{EDGE_S} s at each end"
            )
        n = round(cycles * n_cycle)
        sums.setdefault(hz, []).extend(filtered[a : a + n].tolist())
    if not sums:
        raise ParameterError("no flapping segment (flap_hz > 0) in the data")
    return bias, {hz: float(np.mean(v)) for hz, v in sorted(sums.items())}


def _clamped_function(model: LongitudinalModel, n: int = SAMPLES_PER_CYCLE) -> ca.Function:
    q = ca.SX.sym("q", 6)
    qd = ca.SX.sym("qd", 6)
    return ca.Function("clamped", [q, qd], [model.gamma(q, qd)[1]]).map(n)


def _clamped_states(
    params: B2Params, hz: float, amplitude_deg: float, n: int
) -> tuple[np.ndarray, ...]:
    w = 2 * math.pi * hz
    t = np.arange(n) / (n * hz)
    fl, ps = params.flapping, params.pronation
    deg = math.pi / 180
    q = np.zeros((6, n))
    qd = np.zeros((6, n))
    qdd = np.zeros((6, n))
    for row, (amp, ph, off) in (
        (3, (fl.amplitude_deg, fl.phase_deg, fl.offset_deg)),
        (4, (amplitude_deg, ps.phase_deg, ps.offset_deg)),
    ):
        arg = w * t + ph * deg
        q[row] = amp * deg * np.sin(arg) + off * deg
        qd[row] = amp * deg * w * np.cos(arg)
        qdd[row] = -amp * deg * w * w * np.sin(arg)
    return t, q, qd, qdd


class ClampedThrust:
    """Mean x force of the clamped model, as a function of frequency and pronation amplitude."""

    def __init__(self, params: B2Params, n: int = SAMPLES_PER_CYCLE) -> None:
        self.params = params
        self.model = build_model(params)
        self.n = n
        self._f = _clamped_function(self.model, n)

    def mean(self, hz: float, amplitude_deg: float) -> float:
        _, q, qd, _ = _clamped_states(self.params, hz, amplitude_deg, self.n)
        return float(np.mean(np.asarray(self._f(q, qd))))

    def series(self, hz: float, amplitude_deg: float, t: np.ndarray) -> np.ndarray:
        """Instantaneous x force the robot puts on the sensor: aerodynamic thrust minus the
        wings' inertial reaction (``Gamma_x - h_x - D_xa q_a''`` with the body held)."""
        p = self.params.with_values(
            pronation={"amplitude_deg": amplitude_deg}, flapping={"frequency_hz": hz}
        )
        out = np.empty(t.size)
        for k, tk in enumerate(t):
            fl, dfl, ddfl, ps, dps, ddps = wing_references(p, float(tk))
            q = np.array([0, 0, 0, fl, ps, 0.0])
            qd = np.array([0, 0, 0, dfl, dps, 0.0])
            qdd = np.array([0, 0, 0, ddfl, ddps, 0.0])
            tau = np.asarray(self.model.inverse(q, qd, qdd)).ravel()
            out[k] = -tau[1]  # the clamp supplies tau[1]; the sensor feels its opposite
        return out


def fit_pronation(
    data: LoadCellData, params: B2Params, *, bounds_deg: tuple[float, float] = (0.0, 80.0)
) -> ThrustFit:
    """Fit ``pronation.amplitude_deg`` so the clamped model's mean thrust matches the data."""
    bias, measured = mean_forces(data)
    model = ClampedThrust(params)
    freqs = list(measured)
    target = np.array([measured[f] for f in freqs])

    def sse(a: float) -> float:
        pred = np.array([model.mean(f, a) for f in freqs])
        return float(np.sum((pred - target) ** 2))

    grid = np.linspace(bounds_deg[0], bounds_deg[1], 33)
    values = [sse(a) for a in grid]
    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = optimize.minimize_scalar(sse, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
    a = float(res.x)
    pred = [model.mean(f, a) for f in freqs]
    rms = float(np.sqrt(np.mean((np.array(pred) - target) ** 2)))
    return ThrustFit(a, tuple(freqs), tuple(target.tolist()), tuple(pred), rms, bias)


def synthesize(
    params: B2Params,
    *,
    amplitude_deg: float,
    frequencies_hz: tuple[float, ...] = (4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0),
    segment_s: float = 2.0,
    still_s: float = 1.0,
    bias_n: float = 0.137,
    noise_n: float = 0.01,
    vibration_n: float = 0.05,
    vibration_hz: float = 180.0,
    seed: int = 2,
) -> LoadCellData:
    """A synthetic recording made from the model with a known pronation amplitude: sensor
    bias, white noise, motor vibration above the 50 Hz cut-off, quantized to 0.005 N."""
    rng = np.random.default_rng(seed)
    model = ClampedThrust(params)
    fs = SAMPLE_RATE_HZ
    chunks_t, chunks_f, chunks_hz = [], [], []
    t0 = 0.0
    for hz in (0.0, *frequencies_hz):
        dur = still_s if hz == 0 else segment_s
        n = round(dur * fs)
        t_local = np.arange(n) / fs
        force = np.zeros(n) if hz == 0 else model.series(hz, amplitude_deg, t_local)
        if hz > 0:
            force = force + vibration_n * np.sin(2 * np.pi * vibration_hz * t_local)
        chunks_t.append(t0 + t_local)
        chunks_f.append(force)
        chunks_hz.append(np.full(n, hz))
        t0 += n / fs
    fx = np.concatenate(chunks_f) + bias_n + noise_n * rng.standard_normal(int(t0 * fs + 0.5))
    fx = np.round(fx / RESOLUTION_N) * RESOLUTION_N
    return LoadCellData(np.concatenate(chunks_t), fx, np.concatenate(chunks_hz))


def plot_fit(fit: ThrustFit, params: B2Params, path: str | Path) -> Path:
    """Fig. 3: mean net x force against flapping frequency, data (red) and model (blue)."""
    import matplotlib  # noqa: PLC0415 (slow import, only for plots)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    model = ClampedThrust(params)
    f = np.linspace(min(fit.frequencies_hz), max(fit.frequencies_hz), 40)
    curve = [model.mean(x, fit.amplitude_deg) for x in f]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(fit.frequencies_hz, fit.measured_n, "o", color="tab:red", label="load cell")
    ax.plot(f, curve, "-", color="tab:blue", label=f"model, pronation {fit.amplitude_deg:.1f} deg")
    ax.set_xlabel("flapping frequency (Hz)")
    ax.set_ylabel("mean net x force (N)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return target
