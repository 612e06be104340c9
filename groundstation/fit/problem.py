"""The fit's least-squares problem: unknowns, residuals, constraints and their Jacobians.

For every flight, the body state at each control tick from the first tick after release to
the end of the flown reference is a variable (a shooting node); consecutive nodes are tied by
the model's tick (:mod:`.model`: the planner's model driven by the logged commands), and the
nodes to the logged readings::

    residuals   r = (model's reading - logged reading) / sigma
    defects     X[j+1] - Phi(X[j], actuators[j], u[j], k) = 0       (every tick)
    pins        p_x(0) = p_z(0) = 0                                  (the release point)

Unknowns: the chosen scale factors ``k`` (common to all flights); per flight the nodes (the
first one holds the launch: pitch, pitch rate, velocity, so the launch speed and angle are
per-flight unknowns) and five offsets (:data:`OFFSETS`): the barometer's altitude of the
release point and the biases of the pitch, the gyro and the two accelerometer axes.

Readings per tick: pitch (the EKF's), pitch rate (gyro y), altitude (the paper's barometric
formula of the logged pressure, its noise and quantization mapped through the formula), and
from the second node on the body-axis specific force ``R(pitch)^T (dv/dt - g)`` (x and z),
``dv/dt`` being the mean acceleration over the tick, which is what the VN-100's filtered
output is. The sigmas are the VN-100's datasheet figures (:class:`Noise`).

Priors (residuals too): each bias against the datasheet's turn-on spread, and each scale
factor against its prior value with a standard deviation as wide as its ``[fit]`` range, so
weak that a parameter the flights see is not moved by it, while one they do not see keeps its
value instead of making the problem singular (and is then found unidentifiable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from groundstation.fit.data import FlightData
from groundstation.fit.model import (
    IDX_PITCH,
    IDX_PX,
    IDX_PZ,
    IDX_Q,
    IDX_VX,
    IDX_VZ,
    NB,
    NK,
    FitModel,
)
from groundstation.hil.sensors import BARO_EXPONENT, BARO_SCALE_M, P0_HPA, SensorParams
from groundstation.planning.longitudinal import SCALES

#: per-flight offsets after the nodes: baro altitude of the release point, then biases
OFFSETS = ("alt0_m", "pitch_bias_rad", "gyro_bias_rads", "accx_bias_ms2", "accz_bias_ms2")
NO = len(OFFSETS)


@dataclass(frozen=True)
class Noise:
    """The readings' standard deviations (``SensorParams``: the VN-100 datasheet figures,
    documented in ``groundstation.hil.sensors``), and the biases' priors."""

    pitch_rad: float
    gyro_rads: float
    acc_ms2: float
    pressure_hpa: float
    pitch_bias_rad: float
    gyro_bias_rads: float
    acc_bias_ms2: float

    @classmethod
    def vn100(cls, p: SensorParams | None = None) -> Noise:
        p = p or SensorParams()
        # white noise plus the quantization's uniform error (variance q^2 / 12)
        pressure = math.hypot(p.baro_noise_hpa, p.baro_resolution_hpa / math.sqrt(12.0))
        return cls(
            math.radians(p.pitch_noise_deg),
            p.gyro_noise_rads,
            p.accel_noise_ms2,
            pressure,
            math.radians(p.pitch_bias_sd_deg),
            p.gyro_bias_sd_rads,
            p.accel_bias_sd_ms2,
        )


def altitude_sigma_m(noise: Noise, pressure_hpa: float) -> float:
    """The pressure's noise as altitude through the paper's formula, at ``pressure_hpa``."""
    dh_dp = BARO_SCALE_M * BARO_EXPONENT * (pressure_hpa / P0_HPA) ** (BARO_EXPONENT - 1) / P0_HPA
    return noise.pressure_hpa * dh_dp


class Layout:
    """Where each unknown sits in the variable vector ``w``."""

    def __init__(self, flights: Sequence[FlightData], nk: int) -> None:
        self.nk = nk
        self.node_base: list[int] = []
        self.off_base: list[int] = []
        n = nk
        for f in flights:
            self.node_base.append(n)
            n += NB * f.nodes
            self.off_base.append(n)
            n += NO
        self.n = n

    def node(self, f: int, j: int, i: int) -> int:
        return self.node_base[f] + NB * j + i

    def offset(self, f: int, i: int) -> int:
        return self.off_base[f] + i


class Problem:
    """Residuals, constraints and their Jacobians for a set of flights (see module doc)."""

    def __init__(
        self,
        model: FitModel,
        flights: Sequence[FlightData],
        free: Sequence[int],
        noise: Noise,
        actuators: Sequence[np.ndarray] | None = None,
    ) -> None:
        """``free``: indices into ``SCALES`` of the scale factors estimated; ``actuators``:
        each flight's :meth:`FitModel.actuators` (computed here when not given)."""
        self.model = model
        self.flights = list(flights)
        self.free = list(free)
        self.noise = noise
        fit = model.params.fit
        names = [SCALES[i] for i in self.free]
        self.prior = model.scales
        self.lower = np.array([getattr(fit, f"{n}_min") for n in names])
        self.upper = np.array([getattr(fit, f"{n}_max") for n in names])
        self.prior_sd = self.upper - self.lower  # the weak prior (module doc)
        self.lay = Layout(flights, len(self.free))
        self.g = model.params.environment.gravity_ms2
        acts = actuators or [model.actuators(f.u, f.dt_s) for f in flights]
        self.xa = [xa[:, f.start : f.stop + 1] for xa, f in zip(acts, flights, strict=True)]
        self.alt_sigma = [altitude_sigma_m(noise, float(np.mean(f.pressure_hpa))) for f in flights]
        n_ticks = sum(f.nodes - 1 for f in flights)
        self._jac = model.tick_jac.map(n_ticks)
        self._tick = model.tick.map(n_ticks)
        self.u_all = np.hstack([f.u[:, f.start : f.stop] for f in flights])
        self.xa_all = np.hstack([xa[:, :-1] for xa in self.xa])
        self.dt = flights[0].dt_s

    # --- the variable vector -----------------------------------------------------------
    def k_full(self, w: np.ndarray) -> np.ndarray:
        """All scale factors at ``w`` (the ones not estimated at the prior)."""
        k = self.prior.copy()
        k[self.free] = w[: self.lay.nk]
        return k

    def nodes(self, w: np.ndarray, f: int) -> np.ndarray:
        b = self.lay.node_base[f]
        return w[b : b + NB * self.flights[f].nodes].reshape(-1, NB)

    def offsets(self, w: np.ndarray, f: int) -> np.ndarray:
        b = self.lay.off_base[f]
        return w[b : b + NO]

    # --- evaluation ------------------------------------------------------------------------
    def simulate(self, x0: np.ndarray, f: int, k: np.ndarray) -> np.ndarray:
        """Nodes of flight ``f`` by single shooting from the body state ``x0``."""
        fl = self.flights[f]
        out = np.zeros((fl.nodes, NB))
        out[0] = x0
        xa = self.xa[f]
        for j in range(fl.nodes - 1):
            nxt = self.model.tick(out[j], xa[:, j], fl.u[:, fl.start + j], k, fl.dt_s)
            out[j + 1] = np.asarray(nxt).ravel()[:NB]
        return out

    def evaluate(
        self, w: np.ndarray, *, jacobians: bool
    ) -> tuple[np.ndarray, np.ndarray, sp.csr_matrix | None, sp.csr_matrix | None]:
        """``(r, c, J, C)`` at ``w`` (J, C only with ``jacobians``)."""
        k = self.k_full(w)
        xs = np.vstack([self.nodes(w, f)[:-1] for f in range(len(self.flights))]).T
        kk = np.tile(k[:, None], (1, xs.shape[1]))
        if jacobians:
            nxt, a_blocks, b_blocks = self._jac(xs, self.xa_all, self.u_all, kk, self.dt)
            a_all = np.asarray(a_blocks).reshape(NB, -1, NB)  # [row, tick, col]
            b_all = np.asarray(b_blocks).reshape(NB, -1, NK)
        else:
            nxt = self._tick(xs, self.xa_all, self.u_all, kk, self.dt)
        nxt = np.asarray(nxt)[:NB]
        r_parts, c_parts = [], []
        jr_rows: list[np.ndarray] = []
        jr_cols: list[np.ndarray] = []
        jr_vals: list[np.ndarray] = []
        jc_rows: list[np.ndarray] = []
        jc_cols: list[np.ndarray] = []
        jc_vals: list[np.ndarray] = []
        r0 = c0 = 0
        col = 0
        for f, fl in enumerate(self.flights):
            X = self.nodes(w, f)
            off = self.offsets(w, f)
            r, rows, cols, vals = self._readings(f, X, off, r0)
            r_parts.append(r)
            jr_rows.append(rows)
            jr_cols.append(cols)
            jr_vals.append(vals)
            r0 += r.size
            n_def = fl.nodes - 1
            pred = nxt[:, col : col + n_def].T
            defect = X[1:] - pred
            pins = np.array([X[0, IDX_PX], X[0, IDX_PZ]])
            c_parts += [defect.ravel(), pins]
            if jacobians:
                rows, cols, vals = self._defect_jac(
                    f, a_all[:, col : col + n_def], b_all[:, col : col + n_def], c0
                )
                jc_rows.append(rows)
                jc_cols.append(cols)
                jc_vals.append(vals)
            c0 += defect.size + 2
            col += n_def
        nk = self.lay.nk
        r_parts.append((w[:nk] - self.prior[self.free]) / self.prior_sd)
        jr_rows.append(r0 + np.arange(nk))
        jr_cols.append(np.arange(nk))
        jr_vals.append(1.0 / self.prior_sd)
        r = np.concatenate(r_parts)
        c = np.concatenate(c_parts)
        if not jacobians:
            return r, c, None, None
        n = self.lay.n
        J = sp.csr_matrix(
            (np.concatenate(jr_vals), (np.concatenate(jr_rows), np.concatenate(jr_cols))),
            shape=(r.size, n),
        )
        C = sp.csr_matrix(
            (np.concatenate(jc_vals), (np.concatenate(jc_rows), np.concatenate(jc_cols))),
            shape=(c.size, n),
        )
        return r, c, J, C

    def _readings(
        self, f: int, X: np.ndarray, off: np.ndarray, r0: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Residuals of flight ``f`` and their Jacobian entries (rows from ``r0``)."""
        fl, nz, lay = self.flights[f], self.noise, self.lay
        s, e = fl.start, fl.stop + 1
        n = fl.nodes
        dt, g = fl.dt_s, self.g
        node = lambda i: lay.node(f, 0, i) + NB * np.arange(n)  # noqa: E731
        ofs = [lay.offset(f, i) for i in range(NO)]
        res, rows, cols, vals = [], [], [], []
        row = r0

        def add(r: np.ndarray, entries: list[tuple[np.ndarray | int, np.ndarray | float]]) -> None:
            nonlocal row
            idx = row + np.arange(r.size)
            res.append(r)
            for c, v in entries:
                cc = np.broadcast_to(np.asarray(c), r.shape)
                vv = np.broadcast_to(np.asarray(v, dtype=float), r.shape)
                rows.append(idx)
                cols.append(cc)
                vals.append(vv)
            row += r.size

        sp_, sq, sa, sh = nz.pitch_rad, nz.gyro_rads, nz.acc_ms2, self.alt_sigma[f]
        add((X[:, IDX_PITCH] + off[1] - fl.pitch_rad[s:e]) / sp_,
            [(node(IDX_PITCH), 1 / sp_), (ofs[1], 1 / sp_)])  # fmt: skip
        add((X[:, IDX_Q] + off[2] - fl.gyro_rads[s:e]) / sq,
            [(node(IDX_Q), 1 / sq), (ofs[2], 1 / sq)])  # fmt: skip
        add((X[:, IDX_PZ] + off[0] - fl.alt_m[s:e]) / sh,
            [(node(IDX_PZ), 1 / sh), (ofs[0], 1 / sh)])  # fmt: skip
        th = X[1:, IDX_PITCH]
        c, sn = np.cos(th), np.sin(th)
        ax = (X[1:, IDX_VX] - X[:-1, IDX_VX]) / dt
        az = (X[1:, IDX_VZ] - X[:-1, IDX_VZ]) / dt + g
        fx = c * ax + sn * az
        fz = sn * ax - c * az
        nj, pj = node(0)[1:], node(0)[:-1]
        add((fx + off[3] - fl.acc_x_ms2[s + 1 : e]) / sa, [
            (nj + IDX_PITCH, (-sn * ax + c * az) / sa),
            (nj + IDX_VX, c / (dt * sa)), (pj + IDX_VX, -c / (dt * sa)),
            (nj + IDX_VZ, sn / (dt * sa)), (pj + IDX_VZ, -sn / (dt * sa)),
            (ofs[3], 1 / sa),
        ])  # fmt: skip
        add((fz + off[4] - fl.acc_z_ms2[s + 1 : e]) / sa, [
            (nj + IDX_PITCH, (c * ax + sn * az) / sa),
            (nj + IDX_VX, sn / (dt * sa)), (pj + IDX_VX, -sn / (dt * sa)),
            (nj + IDX_VZ, -c / (dt * sa)), (pj + IDX_VZ, c / (dt * sa)),
            (ofs[4], 1 / sa),
        ])  # fmt: skip
        priors = (nz.pitch_bias_rad, nz.gyro_bias_rads, nz.acc_bias_ms2, nz.acc_bias_ms2)
        for i, sd in enumerate(priors, start=1):
            add(np.array([off[i] / sd]), [(ofs[i], 1 / sd)])
        return (
            np.concatenate(res),
            np.concatenate(rows),
            np.concatenate(cols),
            np.concatenate(vals),
        )

    def _defect_jac(
        self, f: int, a: np.ndarray, b: np.ndarray, c0: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jacobian entries of flight ``f``'s defects ``X[j+1] - Phi(X[j])`` and pins."""
        lay = self.lay
        n_def = a.shape[1]
        base = lay.node_base[f]
        j = np.arange(n_def)
        ri = np.arange(NB)
        # identity on X[j+1]
        rows: list[np.ndarray] = [c0 + NB * j[:, None] + ri[None, :]]
        cols: list[np.ndarray] = [base + NB * (j[:, None] + 1) + ri[None, :]]
        vals: list[np.ndarray] = [np.ones((n_def, NB))]
        # -A_j on X[j]: a[row, j, col]
        rr = c0 + NB * j[:, None, None] + ri[None, :, None]
        cc = base + NB * j[:, None, None] + ri[None, None, :]
        rows.append(np.broadcast_to(rr, (n_def, NB, NB)))
        cols.append(np.broadcast_to(cc, (n_def, NB, NB)))
        vals.append(-np.transpose(a, (1, 0, 2)))
        # -B_j on the free k
        if self.free:
            bk = b[:, :, self.free]  # (NB, n_def, nk)
            kk = np.arange(len(self.free))
            rows.append(np.broadcast_to(c0 + NB * j[:, None, None] + ri[None, :, None],
                                        (n_def, NB, len(self.free))))  # fmt: skip
            cols.append(np.broadcast_to(kk[None, None, :], (n_def, NB, len(self.free))))
            vals.append(-np.transpose(bk, (1, 0, 2)))
        pin0 = c0 + NB * n_def
        rows.append(np.array([pin0, pin0 + 1]))
        cols.append(np.array([base + IDX_PX, base + IDX_PZ]))
        vals.append(np.ones(2))
        return (
            np.concatenate([x.ravel() for x in rows]),
            np.concatenate([x.ravel() for x in cols]),
            np.concatenate([x.ravel() for x in vals]),
        )

    # --- initial guess ------------------------------------------------------------------
    def initial(self) -> np.ndarray:
        """Every flight by single shooting from its launch as the log shows it (the pitch
        and gyro at the first node, the speed the throw's acceleration reached, along the
        pitch), offsets from the first readings."""
        k = self.prior
        w = np.zeros(self.lay.n)
        w[: self.lay.nk] = k[self.free]
        for f, fl in enumerate(self.flights):
            th = fl.pitch_rad[fl.start]
            v = fl.throw_speed_ms
            x0 = np.array([th, 0.0, 0.0, fl.gyro_rads[fl.start], v * math.cos(th),
                           v * math.sin(th)])  # fmt: skip
            X = self.simulate(x0, f, k)
            b = self.lay.node_base[f]
            w[b : b + X.size] = X.ravel()
            w[self.lay.offset(f, 0)] = fl.alt_m[fl.start]
        return w

    def rms(self, r: np.ndarray) -> list[dict[str, float]]:
        """Residual RMS per flight and reading, in sigmas (the layout of :meth:`evaluate`)."""
        out, r0 = [], 0
        for fl in self.flights:
            n = fl.nodes
            sizes = {"pitch": n, "gyro": n, "altitude": n, "acc_x": n - 1, "acc_z": n - 1}
            d = {}
            for name, size in sizes.items():
                seg = r[r0 : r0 + size]
                d[name] = float(np.sqrt(np.mean(seg * seg))) if size else 0.0
                r0 += size
            r0 += len(OFFSETS) - 1  # the bias priors
            out.append(d)
        return out
