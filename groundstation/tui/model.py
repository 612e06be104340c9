"""What the TUI knows about the world: frozen state records, backend events and the telemetry
rings; what the screens may ask for them is :class:`groundstation.tui.interface.Backend`.

Nothing here talks MAVLink or imports the link, planning, HIL or telemetry packages: the one
adapter that does is :mod:`groundstation.tui.backend`. A :class:`Ring` is written by the link's
reader thread and read by the UI's timer: it is cheap and thread-safe.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Generic, Literal, TypeVar

from protocols.wire import FcState

LinkState = Literal["disconnected", "connecting", "connected", "lost", "reconnected"]

#: B2_FC_STATE names by value (the dialect's enum, ``protocols.wire.FcState``).
FC_STATES: dict[int, str] = {s.value: s.name for s in FcState}
#: States in which the motor may run (``FcState.armed``).
ARMED_STATES = frozenset(s.name for s in FcState if s.armed)


@dataclass(frozen=True)
class LinkHealth:
    """The link's health as the connection bar and the Messages screen show it. Rates are
    over the last :data:`groundstation.tui.backend.health.WINDOW_S` seconds of host time."""

    heartbeat_age_s: float | None = None  # since the flight computer's last HEARTBEAT
    telemetry_age_s: float | None = None  # since the last B2_CONTROL
    telemetry_hz: float = 0.0  # B2_CONTROL per second, by arrival (host clock)
    rx_msgs_s: float = 0.0
    tx_msgs_s: float = 0.0
    rx_bytes_s: float = 0.0
    tx_bytes_s: float = 0.0
    loss: float = 0.0  # fraction 0..1 of the flight computer's frames missing (sequence numbers)
    bad_crc: int = 0
    bad_signature: int = 0
    dropped_bytes: int = 0
    signing_ours: bool = False  # the ground station signs and checks signatures
    reconnects: int = 0


@dataclass(frozen=True)
class ConnectionStatus:
    """Everything the connection bar shows. ``session`` counts the flight computers this app
    has talked to: it changes on every connect, reconnect after LOST and disconnect, and every
    screen drops what the previous session confirmed."""

    port: str | None = None
    baud: int = 115200
    link: LinkState = "disconnected"
    fc_state: str | None = None  # FC_STATES name, None before the first B2_FC_STATUS
    faults: int = 0
    ref_id: int = 0  # identity of the FC's active reference (protocols.b2r), 0: none
    signing: bool = False  # the flight computer reports signing on (B2_FC_STATUS)
    recording: Path | None = None
    hil: bool = False
    #: in HIL, where the simulated robot is: "held" (in the hand), "throw", "free" (in the
    #: air) or "landed" (on the floor); None without a plant
    robot: str | None = None
    session: int = 0
    health: LinkHealth = field(default_factory=LinkHealth)

    @property
    def connected(self) -> bool:
        return self.link in ("connected", "reconnected")

    @property
    def armed(self) -> bool:
        """The flight computer's last confirmed state is ARMED or FLYING."""
        return self.fc_state in ARMED_STATES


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
    t_ref: float = 0.0  # time since the launch trigger (B2_CONTROL t_ref), s; 0 before it


@dataclass(frozen=True)
class LateralSample:
    """One B2_LATERAL tick (the bank loop, 10 Hz) in SI units."""

    t: float  # board time, s
    roll: float
    roll_ref: float
    yaw: float
    yaw_ref: float
    active: bool


T = TypeVar("T")


class Ring(Generic[T]):
    """The latest samples, written by the link thread, read by the UI timer.

    ``seq`` counts every sample ever appended, so the UI can tell whether anything is new and
    how many samples arrived between two refreshes (it never processes them one by one).
    """

    def __init__(self, maxlen: int = 3000) -> None:
        self._buf: deque[T] = deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self._seq = 0

    def append(self, sample: T) -> None:
        with self._lock:
            self._buf.append(sample)
            self._seq += 1

    def clear(self) -> None:
        with self._lock:
            self._buf.clear()
            self._seq += 1  # a view that drew the old samples redraws

    @property
    def seq(self) -> int:
        return self._seq

    def snapshot(self, last: int | None = None) -> tuple[int, tuple[T, ...]]:
        """``(seq, samples)`` with the newest ``last`` samples (all when ``None``)."""
        with self._lock:
            if last is None or last >= len(self._buf):
                return self._seq, tuple(self._buf)
            return self._seq, tuple(islice(self._buf, len(self._buf) - last, None))


TelemetryRing = Ring[TelemetrySample]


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
    #: what the planner's checks say before the plan is saved: accuracy bounds missed, the
    #: flight computer's limits exceeded (each names the bound or the parameter)
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class UploadOutcome:
    path: Path
    size: int
    crc32: int  # CalcFileCRC32 of the transfer, equal to the file's
    identity: int  # the table's identity (protocols.b2r); confirmed active when activated
    activated: bool


@dataclass(frozen=True)
class ParamRow:
    """A parameter as the flight computer last confirmed it (PARAM_VALUE, REAL32 in
    engineering units), with what its metadata says about it (empty when it says nothing)."""

    name: str
    value: float
    is_int: bool = False
    minimum: float | None = None
    maximum: float | None = None
    description: str = ""
    units: str = ""
    default: float | None = None
    decimals: int | None = None
    read_only: bool = False
    reboot_required: bool = False

    def format_value(self, value: float) -> str:
        if self.is_int and float(value).is_integer():
            return str(int(value))
        if self.decimals is not None:
            return f"{value:.{self.decimals}f}"
        return f"{value:.6g}"

    def formatted(self) -> str:
        return self.format_value(self.value)

    @property
    def changed(self) -> bool:
        """The value differs from the default (beyond the REAL32 rounding of the default)."""
        if self.default is None:
            return False
        return not math.isclose(self.value, self.default, rel_tol=1e-6, abs_tol=1e-9)

    def range_text(self) -> str:
        if self.minimum is None and self.maximum is None:
            return "-"  # the flight computer checks its own ranges and says so when it refuses
        lo = "" if self.minimum is None else self.format_value(self.minimum)
        hi = "" if self.maximum is None else self.format_value(self.maximum)
        return f"{lo} .. {hi}"


@dataclass(frozen=True)
class ReferenceInfo:
    """A ``.b2r`` file as the Upload screen describes it before sending it."""

    path: Path
    size: int
    identity: int
    channels: tuple[str, ...]
    duration_s: float


@dataclass(frozen=True)
class PortInfo:
    """A serial port the port picker offers (``serial.tools.list_ports``) or a recent one."""

    device: str
    description: str = ""


@dataclass(frozen=True)
class FlightInfo:
    """One flight of a log: from the launch trigger to DONE or ABORT (or the log's end)."""

    index: int  # 1-based, in log order
    outcome: str  # "DONE", "ABORT" or "unfinished"
    start_s: float  # board time of the trigger
    duration_s: float  # trigger to the end state
    samples: int
    pitch_rms_deg: float  # tracking error, measured minus reference
    pitch_max_deg: float
    alt_rms_m: float
    alt_max_m: float
    faults: int = 0  # B2_FC_STATUS faults at the end (0: none seen)


@dataclass(frozen=True)
class FlightTrace:
    """One flight's samples for the review plot, time since its trigger."""

    info: FlightInfo
    t: tuple[float, ...]
    pitch: tuple[float, ...]
    pitch_ref: tuple[float, ...]
    alt: tuple[float, ...]
    alt_ref: tuple[float, ...]
    roll: tuple[float, ...] = ()  # B2_LATERAL (a turn), at its own times
    roll_ref: tuple[float, ...] = ()
    yaw: tuple[float, ...] = ()
    yaw_ref: tuple[float, ...] = ()
    t_lat: tuple[float, ...] = ()


@dataclass(frozen=True)
class LogEntry:
    path: Path
    size: int
    note: str = ""


# ------------------------------------------------------------------ events from the backend
@dataclass(frozen=True)
class LinkEvent:
    """The link changed state; ``detail`` says why. ``session`` is the new
    :attr:`ConnectionStatus.session`: every screen resets when it changes."""

    link: LinkState
    detail: str = ""
    session: int = 0


@dataclass(frozen=True)
class StatusTextEvent:
    severity: int  # MAV_SEVERITY: 0 emergency .. 7 debug
    text: str
    source: str = "FC"


@dataclass(frozen=True)
class ParamEvent:
    """A PARAM_VALUE arrived (a confirmation or an unsolicited change)."""

    row: ParamRow


@dataclass(frozen=True)
class FcStateEvent:
    old: str | None
    new: str


@dataclass(frozen=True)
class FaultEvent:
    """B2_FC_STATUS.faults changed (``protocols.wire.Fault`` bits)."""

    old: int
    new: int


Event = LinkEvent | StatusTextEvent | ParamEvent | FcStateEvent | FaultEvent
