"""What the TUI knows about the world: frozen state records, backend events, the telemetry ring
and the :class:`Backend` interface the screens call.

Nothing here talks MAVLink or imports the link, planning, HIL or telemetry packages: the one
adapter that does is :mod:`groundstation.tui.backend`. Tests of the screens' layout use a fake
:class:`Backend` with fixed state; the flows use the real one.

Threading contract: every blocking :class:`Backend` method is called from a Textual thread
worker, never from the event loop. :meth:`Backend.status` and the :class:`TelemetryRing` are
cheap and thread-safe: the UI polls them on a timer (10-20 Hz). Discrete events (link lost, a
STATUSTEXT, a confirmed parameter) go to the ``sink`` given to :meth:`Backend.attach`, which
the app turns into ``post_message`` calls (thread-safe).
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

LinkState = Literal["disconnected", "connecting", "connected", "lost", "reconnected"]

#: B2_FC_STATE names by value (the dialect's enum, without the prefix).
FC_STATES: dict[int, str] = {
    0: "BOOT",
    1: "IDLE",
    2: "REFERENCE_LOADED",
    3: "ARMED",
    4: "FLYING",
    5: "DONE",
    6: "ABORT",
}


@dataclass(frozen=True)
class ConnectionStatus:
    """Everything the connection bar shows."""

    port: str | None = None
    baud: int = 115200
    link: LinkState = "disconnected"
    packet_loss: float = 0.0  # fraction 0..1 of expected frames missing
    fc_state: str | None = None  # FC_STATES name, None before the first B2_FC_STATUS
    faults: int = 0
    ref_id: int = 0  # identity of the FC's active reference (protocols.b2r), 0: none
    signing: bool = False
    recording: Path | None = None
    hil: bool = False

    @property
    def connected(self) -> bool:
        return self.link in ("connected", "reconnected")


@dataclass(frozen=True)
class TelemetrySample:
    """One B2_CONTROL tick in SI units (seconds, radians, metres, microseconds)."""

    t: float  # board time, s
    pitch: float
    pitch_ref: float
    alt: float
    alt_ref: float
    tail: float
    tail_rot: float
    servo_left: int
    servo_right: int
    throttle: int
    state: str


class TelemetryRing:
    """The latest telemetry samples, written by the link thread, read by the UI timer.

    ``seq`` counts every sample ever appended, so the UI can tell whether anything is new and
    how many samples arrived between two refreshes (it never processes them one by one).
    """

    def __init__(self, maxlen: int = 3000) -> None:
        self._buf: deque[TelemetrySample] = deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self._seq = 0

    def append(self, sample: TelemetrySample) -> None:
        with self._lock:
            self._buf.append(sample)
            self._seq += 1

    def clear(self) -> None:
        with self._lock:
            self._buf.clear()

    @property
    def seq(self) -> int:
        return self._seq

    def snapshot(self, last: int | None = None) -> tuple[int, tuple[TelemetrySample, ...]]:
        """``(seq, samples)`` with the newest ``last`` samples (all when ``None``)."""
        with self._lock:
            items = tuple(self._buf) if last is None else tuple(self._buf)[-last:]
            return self._seq, items


@dataclass(frozen=True)
class ManeuverInfo:
    name: str
    available: bool
    note: str = ""


@dataclass(frozen=True)
class PlanOptions:
    """The options the Plan screen sets; each sets the maneuver's option of the same name."""

    maneuver: str = "launch"
    altitude: float = 1.0  # m above the launch point at the end of the maneuver
    speed: float = 9.0  # m/s launch speed (the paper's hand launch)
    knots: int | None = None  # None: the planner chooses (and refines) the grid
    yaw: float = 90.0  # deg, banked turn: final yaw (positive right)
    roll0: float = 20.0  # deg, banked turn: initial bank (positive right wing down)


@dataclass(frozen=True)
class PlanProgress:
    """A solver iteration, or with ``note`` a long step starting (compiling, a search solve)."""

    iteration: int
    cost: float
    inf_pr: float
    inf_du: float
    note: str = ""


@dataclass(frozen=True)
class PlanSummary:
    """A finished plan, reduced to what the Plan screen shows; ``handle`` is the planner's own
    object, kept opaque for :meth:`Backend.save_plan`."""

    success: bool
    message: str
    cost: float
    iterations: int
    t: tuple[float, ...]
    pitch: tuple[float, ...]
    alt: tuple[float, ...]
    tail: tuple[float, ...]
    sim_gap: float | None = None
    handle: object = field(default=None, compare=False, repr=False)
    maneuver: str = "launch"
    roll: tuple[float, ...] = ()  # the turn's extra channels at the knots (rad, empty else)
    yaw: tuple[float, ...] = ()
    tail_rot: tuple[float, ...] = ()
    accuracy: tuple[str, ...] = ()  # each stated accuracy bound against the plan, one line each


@dataclass(frozen=True)
class UploadOutcome:
    path: Path
    size: int
    crc32: int  # CalcFileCRC32 of the transfer, equal to the file's
    identity: int  # the table's identity (protocols.b2r); confirmed active when activated
    activated: bool


@dataclass(frozen=True)
class ParamRow:
    """A parameter as the flight computer last confirmed it (PARAM_VALUE)."""

    name: str
    value: float
    is_int: bool = False
    minimum: float | None = None
    maximum: float | None = None
    description: str = ""

    def formatted(self) -> str:
        return str(int(self.value)) if self.is_int else f"{self.value:.6g}"


@dataclass(frozen=True)
class LogEntry:
    path: Path
    size: int
    note: str = ""


# ------------------------------------------------------------------ events from the backend
@dataclass(frozen=True)
class LinkEvent:
    """The link changed state; ``detail`` says why (for a notification)."""

    link: LinkState
    detail: str = ""


@dataclass(frozen=True)
class StatusTextEvent:
    severity: int  # MAV_SEVERITY: 0 emergency .. 7 debug
    text: str


@dataclass(frozen=True)
class ParamEvent:
    """A PARAM_VALUE arrived (a confirmation or an unsolicited change)."""

    row: ParamRow


@dataclass(frozen=True)
class FcStateEvent:
    old: str | None
    new: str


Event = LinkEvent | StatusTextEvent | ParamEvent | FcStateEvent
Sink = Callable[[Event], None]
ProgressFn = Callable[[PlanProgress], None]
BytesProgressFn = Callable[[int, int], None]


class Backend(ABC):
    """What the screens may ask of the layers below. Blocking methods run in thread workers and
    raise :class:`groundstation.errors.B2Error` subclasses (or ``OSError``) with a message the
    UI shows as it is."""

    telemetry: TelemetryRing

    @abstractmethod
    def attach(self, sink: Sink) -> None:
        """Where to send discrete events (called once, before :meth:`connect`)."""

    @abstractmethod
    def status(self) -> ConnectionStatus:
        """Current connection state (non-blocking, thread-safe)."""

    @abstractmethod
    def connect(self, port: str | None = None, baud: int | None = None) -> None:
        """Open the link (and in HIL mode start the flight computer and the plant)."""

    @abstractmethod
    def disconnect(self) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Release everything (app exit); must not raise."""

    # planning
    @abstractmethod
    def maneuvers(self) -> Sequence[ManeuverInfo]: ...

    @abstractmethod
    def plan(self, options: PlanOptions, progress: ProgressFn) -> PlanSummary: ...

    @abstractmethod
    def save_plan(self, plan: PlanSummary, path: Path) -> Path: ...

    # upload
    @abstractmethod
    def upload(self, path: Path, progress: BytesProgressFn, activate: bool = True) -> UploadOutcome:
        """Upload a ``.b2r`` by FTP, compare the FC's CRC32 with the file's, then activate."""

    # parameters
    @abstractmethod
    def params(self) -> Sequence[ParamRow]:
        """Fetch the whole parameter list from the FC."""

    @abstractmethod
    def set_param(self, name: str, value: float) -> ParamRow:
        """Set one parameter; returns the value the FC echoed."""

    # flight
    @abstractmethod
    def arm(self) -> None: ...

    @abstractmethod
    def disarm(self) -> None: ...

    @abstractmethod
    def clear_faults(self) -> None: ...

    @abstractmethod
    def throw_launch(self) -> None:
        """HIL only: throw the simulated hand launch."""

    # logs
    @abstractmethod
    def start_recording(self) -> Path: ...

    @abstractmethod
    def stop_recording(self) -> Path | None: ...

    @abstractmethod
    def recordings(self) -> Sequence[LogEntry]: ...

    @abstractmethod
    def export(self, log: Path, fmt: str) -> Path: ...

    @abstractmethod
    def plot(self, log: Path) -> Path: ...
