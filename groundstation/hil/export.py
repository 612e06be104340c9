"""The plant's side of a flight as CSV: truth per tick next to the reference it followed.

Columns: ``t_s`` (virtual time since the first HIL sample), ``t_ref_s`` (time since the
launch trigger, empty before it), the true ``pitch_deg``, the VN-100's ``pitch_meas_deg``,
``px_m``, ``pz_m`` (planner frame, origin at release), ``alt_m`` (above the barometer's
zero, the hand before the throw), ``tail_deg``, ``throttle``, and the reference's
``pitch_ref_deg`` and ``alt_ref_m`` at ``t_ref_s`` (empty outside the reference). A turn
(a lateral reference) adds ``roll_deg``, ``yaw_deg``, ``py_m`` and the reference's
``roll_ref_deg``, ``yaw_ref_deg``. The ``.tlog`` holds what the flight computer itself
measured and commanded.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from groundstation.hil.analysis import reference_at
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.reference import Reference

COLUMNS = (
    "t_s", "t_ref_s", "pitch_deg", "pitch_meas_deg", "px_m", "pz_m", "alt_m", "tail_deg",
    "throttle",
    "pitch_ref_deg", "alt_ref_m",
)  # fmt: skip
LATERAL_COLUMNS = ("roll_deg", "yaw_deg", "py_m", "roll_ref_deg", "yaw_ref_deg")


def write_flight_csv(res: FlightResult, ref: Reference, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    t_ref = res.t - res.trigger_s if res.trigger_s is not None else np.full(res.t.size, np.nan)
    inside = (t_ref >= 0) & (t_ref <= ref.duration_s)
    p_ref, a_ref = reference_at(ref, np.where(inside, t_ref, 0.0))
    lat_ref = None
    if ref.roll is not None and ref.yaw is not None:
        t_in = np.where(inside, t_ref, 0.0)
        lat_ref = (np.interp(t_in, ref.t, ref.roll), np.interp(t_in, ref.t, ref.yaw))
    with out.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS + (LATERAL_COLUMNS if lat_ref is not None else ()))
        for i in range(res.t.size):
            ok = bool(inside[i])
            more = []
            if lat_ref is not None:
                r_ref, y_ref = lat_ref
                more = [
                    f"{math.degrees(res.roll[i]):.4f}", f"{math.degrees(res.yaw[i]):.4f}",
                    f"{res.py[i]:.5f}",
                    f"{math.degrees(r_ref[i]):.4f}" if ok else "",
                    f"{math.degrees(y_ref[i]):.4f}" if ok else "",
                ]  # fmt: skip
            w.writerow([
                f"{res.t[i]:.3f}",
                f"{t_ref[i]:.3f}" if not math.isnan(t_ref[i]) else "",
                f"{math.degrees(res.pitch[i]):.4f}",
                f"{math.degrees(res.pitch_meas[i]):.4f}",
                f"{res.px[i]:.5f}",
                f"{res.pz[i]:.5f}",
                f"{res.alt[i]:.5f}",
                f"{math.degrees(res.tail[i]):.4f}",
                f"{res.throttle[i]:.3f}",
                f"{math.degrees(p_ref[i]):.4f}" if ok else "",
                f"{a_ref[i]:.5f}" if ok else "",
                *more,
            ])  # fmt: skip
    return out
