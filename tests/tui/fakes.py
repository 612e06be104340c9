"""A backend with fixed state, for layout snapshots only (the flows use the real backend).

Every value is a pure function of its inputs: no clock, no randomness, so the rendered frame
is the same on every run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from groundstation.errors import CommandRefused
from groundstation.tui import paramfile
from groundstation.tui.interface import Backend, BytesProgressFn, ProgressFn, Sink
from groundstation.tui.model import (
    ConnectionStatus,
    FlightInfo,
    FlightTrace,
    LateralSample,
    LogEntry,
    ManeuverInfo,
    ParamRow,
    PlanOptions,
    PlanSummary,
    PortInfo,
    ReferenceInfo,
    Ring,
    TelemetryRing,
    TelemetrySample,
    UploadOutcome,
)
from groundstation.tui.onboard import OnboardDownload, OnboardLog
from protocols import flightlog

PARAMS = (
    ParamRow("PD_KP_PITCH", 2.5, False, 0.0, 20.0, "pitch P gain", "1", 1.0, 3),
    ParamRow("PD_KD_PITCH", 0.12, False, 0.0, 5.0, "pitch D gain", "s", 0.12, 3),
    ParamRow("PD_KP_ALT", 0.8, False, 0.0, 10.0, "altitude P gain", "rad/m", 0.8, 3),
    ParamRow("PITCH_ABORT", 1.2, False, 0.1, 3.14, "abort pitch limit", "rad", 1.0472, 4),
    ParamRow("TRIG_ACC", 15.0, False, 2.0, 80.0, "launch trigger", "m/s^2", 15.0, 1),
    ParamRow("TEL_RATE", 100, True, 1, 100, "B2_CONTROL rate", "Hz", 100, 0),
)


def plan_curve(n: int = 61, duration: float = 1.5) -> PlanSummary:
    t = tuple(duration * k / (n - 1) for k in range(n))
    return PlanSummary(
        success=True,
        message="Solve_Succeeded",
        cost=0.4321,
        iterations=27,
        t=t,
        pitch=tuple(0.6 * math.sin(math.pi * x / duration) for x in t),
        alt=tuple(1.0 * (x / duration) ** 2 * (3 - 2 * x / duration) for x in t),
        tail=tuple(-0.3 * math.cos(2 * math.pi * x / duration) for x in t),
        sim_gap=0.0042,
    )


def turn_curve(n: int = 61, duration: float = 2.0) -> PlanSummary:
    """A launch-like curve plus the turn's roll, yaw and tail rotation (rad)."""
    base = plan_curve(n, duration)
    t = base.t
    return replace(
        base,
        message="feasible 90 deg turn, t_f 2.00 s",
        maneuver="banked turn",
        roll=tuple(0.35 * math.cos(math.pi * x / duration) for x in t),
        yaw=tuple(math.pi / 2 * (x / duration) for x in t),
        tail_rot=tuple(0.02 * math.sin(2 * math.pi * x / duration) for x in t),
    )


def flight_samples(n: int = 800) -> list[TelemetrySample]:
    out = []
    for k in range(n):
        t = 20.0 + k / 100.0
        ref = 0.5 * math.sin(2 * math.pi * t / 4.0)
        out.append(
            TelemetrySample(
                t=t,
                pitch=ref + 0.05 * math.sin(2 * math.pi * t),
                pitch_ref=ref,
                alt=0.6 * (1 - math.cos(2 * math.pi * t / 8.0)),
                alt_ref=0.6 * (1 - math.cos(2 * math.pi * (t - 0.1) / 8.0)),
                tail=-0.2 * ref,
                tail_rot=0.0,
                servo_left=1500 + round(200 * math.sin(2 * math.pi * t / 2.0)),
                servo_right=1500 - round(150 * math.sin(2 * math.pi * t / 2.0)),
                throttle=1700,
                state="FLYING",
            )
        )
    return out


def fake_flight(index: int, outcome: str, duration: float, offset: float) -> FlightTrace:
    n = round(duration * 100)
    t = tuple(k / 100 for k in range(n))
    ref = tuple(0.5 - 0.3 * x / duration for x in t)
    alt_ref = tuple(0.6 * math.sin(math.pi * x / duration) for x in t)
    info = FlightInfo(index, outcome, 30.0 * index, duration, n, 1.2 * index, 3.4 * index,
                      0.02 * index, 0.05 * index, 1 if outcome == "ABORT" else 0)  # fmt: skip
    return FlightTrace(
        info,
        t,
        tuple(r + offset * math.sin(7 * x) for r, x in zip(ref, t, strict=True)),
        ref,
        tuple(a - offset * x for a, x in zip(alt_ref, t, strict=True)),
        alt_ref,
    )


FLIGHTS = (fake_flight(1, "DONE", 0.8, 0.04), fake_flight(2, "ABORT", 0.5, 0.12))


class FakeBackend(Backend):
    def __init__(self, status: ConnectionStatus, *, samples: int = 0) -> None:
        self._status = status
        self.telemetry = TelemetryRing()
        self.lateral: Ring[LateralSample] = Ring(600)
        for s in flight_samples(samples) if samples else []:
            self.telemetry.append(s)
        self.sink: Sink | None = None
        self.calls: list[str] = []

    def attach(self, sink: Sink) -> None:
        self.sink = sink

    def status(self) -> ConnectionStatus:
        return self._status

    def connect(self, port: str | None = None, baud: int | None = None) -> None:
        self.calls.append(f"connect {port} {baud}")

    def disconnect(self) -> None:
        self.calls.append("disconnect")

    def close(self) -> None:
        self.calls.append("close")

    def serial_ports(self) -> Sequence[PortInfo]:
        return (PortInfo("/dev/ttyACM0", "B2 flight computer"), PortInfo("/dev/ttyUSB0", ""))

    def maneuvers(self) -> Sequence[ManeuverInfo]:
        return (
            ManeuverInfo("launch", True),
            ManeuverInfo("banked turn", True),
        )

    def plan(self, options: PlanOptions, progress: ProgressFn) -> PlanSummary:
        return turn_curve() if options.maneuver == "banked turn" else plan_curve()

    def save_plan(self, plan: PlanSummary, path: Path, *, force: bool = False) -> Path:
        self.calls.append(f"save {path} force={force}")
        return path

    def reference_info(self, path: Path) -> ReferenceInfo:
        return ReferenceInfo(path, 1234, 0x5D0C9A3B, ("time", "pitch", "alt"), 0.6)

    def upload(self, path: Path, progress: BytesProgressFn, activate: bool = True) -> UploadOutcome:
        raise CommandRefused("the fake backend uploads nothing")

    def params(self) -> Sequence[ParamRow]:
        return PARAMS

    def set_param(self, name: str, value: float) -> ParamRow:
        row = next(r for r in PARAMS if r.name == name)
        return ParamRow(name, value, row.is_int, row.minimum, row.maximum, row.description)

    def arm(self) -> None:
        self.calls.append("arm")

    def disarm(self) -> None:
        self.calls.append("disarm")

    def clear_faults(self) -> None:
        self.calls.append("clear_faults")

    def throw_launch(self) -> None:
        self.calls.append("launch")

    def start_recording(self) -> Path:
        return Path("flights/fake.tlog")

    def stop_recording(self) -> Path | None:
        return None

    def read_param_file(self, path: Path) -> Mapping[str, float]:
        return paramfile.read(path)

    def write_param_file(
        self, path: Path, values: Mapping[str, float], *, force: bool = False
    ) -> Path:
        return paramfile.write(path, values, force=force)

    def recordings(self) -> Sequence[LogEntry]:
        return (
            LogEntry(Path("flights/20260101-100000-1.tlog"), 691_200),
            LogEntry(Path("flights/20260101-093000-1.tlog"), 92_160),
        )

    def flights(self, log: Path) -> Sequence[FlightTrace]:
        return FLIGHTS

    def export_target(self, log: Path, fmt: str) -> Path:
        return log.with_suffix(f".{fmt}")

    def export(self, log: Path, fmt: str, *, force: bool = False) -> Path:
        return self.export_target(log, fmt)

    def plot_target(self, log: Path) -> Path:
        return log.with_suffix(".png")

    def plot(self, log: Path, *, force: bool = False) -> Path:
        return self.plot_target(log)

    def onboard_logs(self) -> Sequence[OnboardLog]:
        return (OnboardLog(0, "/log/000000.b2l", 19_712), OnboardLog(1, "/log/000001.b2l", 25_012))

    def onboard_log_target(self, flight: int) -> Path:
        return Path("logs") / flightlog.log_name(flight)

    def download_onboard_log(
        self, flight: int, progress: Callable[[int, int], None], *, force: bool = False
    ) -> OnboardDownload:
        raise CommandRefused("the fake backend downloads nothing")
