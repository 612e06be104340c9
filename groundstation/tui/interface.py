"""The :class:`Backend` interface: what the screens may ask of the layers below, and the
callbacks they pass it.

The one implementation over the link, planning, HIL and telemetry layers is
:class:`groundstation.tui.backend.LinkBackend`. Tests of the screens' layout use a fake
:class:`Backend` with fixed state; the flows use the real one.

Threading contract: every blocking :class:`Backend` method is called from a Textual thread
worker, never from the event loop. :meth:`Backend.status` and the
:class:`~groundstation.tui.model.TelemetryRing` are cheap and thread-safe: the UI polls them
on a timer (10-20 Hz). Discrete events (link lost, a STATUSTEXT, a confirmed parameter) go to
the ``sink`` given to :meth:`Backend.attach`, which the app turns into ``post_message`` calls
(thread-safe).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from groundstation.tui.model import (
    ConnectionStatus,
    Event,
    FlightTrace,
    LateralSample,
    LogEntry,
    ManeuverInfo,
    ParamRow,
    PlanOptions,
    PlanProgress,
    PlanSummary,
    PortInfo,
    ReferenceInfo,
    Ring,
    TelemetryRing,
    UploadOutcome,
)
from groundstation.tui.onboard import OnboardLogs

Sink = Callable[[Event], None]
ProgressFn = Callable[[PlanProgress], None]
BytesProgressFn = Callable[[int, int], None]


class Backend(OnboardLogs, ABC):
    """What the screens may ask of the layers below. Blocking methods run in thread workers and
    raise :class:`groundstation.errors.B2Error` subclasses (or ``OSError``) with a message the
    UI shows as it is. Methods that write a file refuse an existing one unless ``force``
    (:class:`groundstation.errors.OutputError`); the UI asks before it passes ``force``."""

    telemetry: TelemetryRing
    lateral: Ring[LateralSample]

    @abstractmethod
    def attach(self, sink: Sink) -> None:
        """Where to send discrete events (called once, before :meth:`connect`)."""

    @abstractmethod
    def status(self) -> ConnectionStatus:
        """Current connection state and link health (non-blocking, thread-safe)."""

    @abstractmethod
    def connect(self, port: str | None = None, baud: int | None = None) -> None:
        """Open the link (and in HIL mode start the flight computer and the plant)."""

    @abstractmethod
    def disconnect(self) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Release everything (app exit); must not raise."""

    @abstractmethod
    def serial_ports(self) -> Sequence[PortInfo]:
        """The serial ports of this machine (``serial.tools.list_ports``)."""

    # planning
    @abstractmethod
    def maneuvers(self) -> Sequence[ManeuverInfo]: ...

    @abstractmethod
    def plan(self, options: PlanOptions, progress: ProgressFn) -> PlanSummary: ...

    @abstractmethod
    def save_plan(self, plan: PlanSummary, path: Path, *, force: bool = False) -> Path: ...

    # upload
    @abstractmethod
    def reference_info(self, path: Path) -> ReferenceInfo:
        """Read and check a ``.b2r`` locally (nothing is sent)."""

    @abstractmethod
    def upload(self, path: Path, progress: BytesProgressFn, activate: bool = True) -> UploadOutcome:
        """Upload a ``.b2r`` by FTP, compare the FC's CRC32 with the file's, then activate."""

    # parameters
    @abstractmethod
    def params(self) -> Sequence[ParamRow]:
        """Fetch the whole parameter list (with its metadata) from the FC."""

    @abstractmethod
    def set_param(self, name: str, value: float) -> ParamRow:
        """Set one parameter; returns the value the FC echoed."""

    @abstractmethod
    def read_param_file(self, path: Path) -> Mapping[str, float]:
        """A parameter file (MAVProxy ``.parm`` or QGroundControl ``.params``)."""

    @abstractmethod
    def write_param_file(
        self, path: Path, values: Mapping[str, float], *, force: bool = False
    ) -> Path:
        """Write ``values`` in the format the suffix names (``.params``: QGroundControl's,
        anything else MAVProxy's ``.parm``)."""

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
    def flights(self, log: Path) -> Sequence[FlightTrace]:
        """The log split into flights (launch trigger to DONE or ABORT), each with its trace."""

    @abstractmethod
    def export_target(self, log: Path, fmt: str) -> Path:
        """Where :meth:`export` writes (to ask before replacing it)."""

    @abstractmethod
    def export(self, log: Path, fmt: str, *, force: bool = False) -> Path: ...

    @abstractmethod
    def plot_target(self, log: Path) -> Path: ...

    @abstractmethod
    def plot(self, log: Path, *, force: bool = False) -> Path: ...
