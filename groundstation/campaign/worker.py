"""A campaign's flight in a worker: on the ``b2fc`` this worker thread keeps, as a table row.

:func:`fly_row` is what executors run (top level, so it pickles). Each worker thread keeps
one :class:`~groundstation.hil.session.HilSession` (one ``b2fc``, rebooted between flights,
the reference uploaded once) and its plants (:func:`plants.plant_for`), so a flight costs its
lockstep ticks and a reboot. The ``b2fc`` ends with its worker however the worker ends
(:mod:`groundstation.hil.fcproc`, the stdin watchdog).

Outcomes become rows, never exceptions: a refusal by the flight computer (an arming refused,
say) is ``REFUSED`` with its reason and the session flies on; a flight computer that stalled
or died is flown again once on a fresh ``b2fc`` and is ``FAILED`` (with the error) if it
fails again; a plant that diverged is ``FAILED`` at once. Anything else is a bug and
propagates with its traceback.
"""

from __future__ import annotations

import atexit
import math
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np

from groundstation.campaign import plants
from groundstation.campaign.space import FlightSpec
from groundstation.campaign.table import Row, Trace
from groundstation.errors import CommandRefused, HilError, LinkError
from groundstation.hil.flight import fly
from groundstation.hil.flight_result import FlightResult
from groundstation.hil.reference import Reference, from_bytes
from groundstation.hil.session import HilSession

_local = threading.local()
_sessions: list[HilSession] = []  # every session of this process, closed at exit
_lock = threading.Lock()
_CLK_TCK = os.sysconf("SC_CLK_TCK")


def _close_all() -> None:
    with _lock:
        for s in _sessions:
            s.close()
        _sessions.clear()


atexit.register(_close_all)


def _reference(data: bytes) -> Reference:
    refs: dict[bytes, Reference] | None = getattr(_local, "refs", None)
    if refs is None or data not in refs:
        refs = _local.refs = {data: from_bytes(data, "campaign reference")}
    return refs[data]


def _session(spec: FlightSpec) -> HilSession:
    s: HilSession | None = getattr(_local, "session", None)
    if s is not None and s.broken:
        _drop()
        s = None
    if s is None:
        cfg = spec.config
        s = HilSession(command=cfg.b2fc, reply_timeout_s=cfg.reply_timeout_s,
                       setup_timeout_s=cfg.setup_timeout_s).start()  # fmt: skip
        _local.session = s
        with _lock:
            _sessions.append(s)
    return s


def _drop() -> None:
    """Stop this thread's session (its b2fc), if it has one."""
    s: HilSession | None = getattr(_local, "session", None)
    _local.session = None
    if s is not None:
        s.close()
        with _lock:
            if s in _sessions:
                _sessions.remove(s)


def _cpu_s(session: HilSession) -> float:
    """CPU seconds of this thread and of the session's b2fc so far."""
    cpu = time.thread_time()
    pid = session.fc.pid if session.fc is not None else None
    if pid is not None:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
        except FileNotFoundError:  # it has just exited: the flight fails anyway
            return cpu
        cpu += (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime
    return cpu


def log_name(spec: FlightSpec) -> str:
    """``flight-SEED.tlog``; at a point of a sweep (where seeds repeat) with its key."""
    return f"flight-{spec.seed:04d}{'-' + spec.key[:8] if spec.point else ''}.tlog"


def fly_row(spec: FlightSpec, ref_data: bytes, log_dir: str | None = None) -> Row:
    """Fly ``spec`` on this thread's ``b2fc``; the flight's table row (see the module)."""
    ref = _reference(ref_data)
    plant = plants.plant_for(ref, dict(spec.plant), spec.config.integrator)
    log = None
    if log_dir is not None:  # on a worker of another machine, made there
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        log = str(Path(log_dir) / log_name(spec))
    for attempt in (1, 2):
        try:
            session = _session(spec)  # a b2fc that will not start fails here
            cpu0 = _cpu_s(session)
            res = fly(ref, spec.config, plant=plant, session=session, log_path=log)
        except CommandRefused as exc:
            return failed_row(spec, "REFUSED", str(exc), attempt)
        except (HilError, LinkError) as exc:
            _drop()
            if attempt == 2:
                return failed_row(spec, "FAILED", str(exc), attempt)
            continue
        except FloatingPointError as exc:  # the plant diverged: the same again if flown again
            _drop()
            return failed_row(spec, "FAILED", f"the plant diverged: {exc}", attempt)
        return flown_row(spec, ref, res, _cpu_s(session) - cpu0, attempt)
    raise AssertionError("unreachable: the second attempt returns")


def _inputs(spec: FlightSpec) -> dict[str, object]:
    cfg = spec.config
    values: dict[str, object] = {
        "key": spec.key,
        "reference": spec.reference,
        "seed": cfg.seed,
        "speed_ms": cfg.speed_ms,
        "angle_offset_deg": cfg.angle_offset_deg,
        "throw_duration_s": cfg.throw_duration_s,
        "delay_s": cfg.delay_s,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    values.update({f"fc.{n}": float(v) for n, v in cfg.fc_params})
    values.update({f"plant.{n}": float(v) for n, v in spec.plant})
    return values


def failed_row(spec: FlightSpec, outcome: str, reason: str, attempts: int) -> Row:
    return Row({**_inputs(spec), "outcome": outcome, "end": "", "reason": reason,
                "success": False, "attempts": attempts})  # fmt: skip


def _nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


def flown_row(spec: FlightSpec, ref: Reference, res: FlightResult, cpu_s: float,
              attempts: int) -> Row:  # fmt: skip
    tk, launch = res.tracking, res.launch
    done = res.fc_state == "DONE"
    airborne = res.trigger_s is not None and (
        res.landed_s is None or res.landed_s >= res.trigger_s + ref.duration_s
    )
    values = {
        **_inputs(spec),
        "launch_speed_ms": launch.speed_ms,
        "launch_angle_deg": math.degrees(launch.angle_rad),
        "launch_throw_s": launch.duration_s,
        "launch_delay_s": launch.delay_s,
        "outcome": res.fc_state,
        "end": res.outcome,
        "reason": res.fc_texts[-1] if res.fc_texts else "",
        "success": done and airborne,
        "trigger_s": _nan(res.trigger_s),
        "release_s": _nan(res.release_s),
        "trigger_delay_s": _nan(res.trigger_to_release_s),
        "landed_s": _nan(res.landed_s),
        "window_s": tk.window_s,
        "rms_pitch_deg": tk.rms_pitch_deg,
        "max_pitch_deg": tk.max_pitch_deg,
        "rms_alt_m": tk.rms_alt_m,
        "max_alt_m": tk.max_alt_m,
        "rms_pitch_avg_deg": tk.rms_pitch_avg_deg,
        "rms_alt_avg_m": tk.rms_alt_avg_m,
        **_lateral(res),
        "fc_faults": res.fc_faults,
        "servo_end_stop_s": res.servo_end_stop_s,
        "servo_rate_limit_s": res.servo_rate_limit_s,
        "throttle_max": res.throttle_max,
        "telemetry_frames": res.telemetry_frames,
        "telemetry_lost": res.telemetry_lost,
        "fc_tx_dropped": res.fc_tx_dropped,
        "sim_s": res.sim_s,
        "wall_s": res.wall_s,
        "total_wall_s": res.total_wall_s,
        "cpu_s": cpu_s,
        "attempts": attempts,
    }
    trace = None
    if res.trigger_s is not None:
        sel = res.t >= res.trigger_s

        def f32(x: np.ndarray) -> np.ndarray:
            return x[sel].astype(np.float32)

        lateral = None
        if ref.lateral:
            lateral = {"roll": f32(res.roll), "yaw": f32(res.yaw), "px": f32(res.px),
                       "py": f32(res.py), "pz": f32(res.pz)}  # fmt: skip
        trace = Trace(f32(res.t - res.trigger_s), f32(res.pitch), f32(res.alt), lateral)
    return Row(values, trace)


def _lateral(res: FlightResult) -> dict[str, float]:
    lat = res.lateral
    if lat is None:
        return {}
    return {"rms_roll_deg": lat.rms_roll_deg, "rms_roll_avg_deg": lat.rms_roll_avg_deg,
            "max_abs_roll_deg": lat.max_abs_roll_deg, "rms_yaw_deg": lat.rms_yaw_deg,
            "final_yaw_deg": lat.final_yaw_deg, "final_yaw_ref_deg": lat.final_yaw_ref_deg,
            "final_yaw_error_deg": lat.final_yaw_error_deg}  # fmt: skip
