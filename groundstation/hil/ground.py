"""The ground station's side of a HIL flight, pumped from the lockstep loop.

A flight needs the telemetry link to do what ``b2gs`` does on the bench: wait for the flight
computer's heartbeat, read its parameters, upload the reference by MAVLink FTP (CRC checked),
activate it, arm, then watch. The link layer's services (:mod:`groundstation.link`) are
sans-I/O state machines, so here they are run from the lockstep driver's ``after_tick`` hook
in the driver's own thread, on the virtual clock:

* after each tick the telemetry pty is drained (the flight computer writes a tick's telemetry
  before the bytes that complete its HIL answer, so by then everything of that tick is
  there), every frame is recorded with the tick's virtual time and handed to the running
  service, whose answers are written (and recorded) at the same virtual time;
* the 1 Hz ground-station heartbeat is sent on the virtual clock too.

Nothing here depends on the host's timing, which is what makes two runs with the same seed
log the same bytes. A :class:`~groundstation.link.connection.Connection` (reader thread,
host-time arrival) serves the interactive tools instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from groundstation.errors import HilError, LinkError, LinkTimeout
from groundstation.hil.port import FdPort
from groundstation.link.b2_messages import B2Control, B2FcStatus
from groundstation.link.codec import FC_COMPID, FC_SYSID, MavCodec
from groundstation.link.connection import GCS_HEARTBEAT
from groundstation.link.events import MessageEvent
from groundstation.link.messages import Heartbeat, Message, StatusText
from groundstation.link.monitor import SequenceLoss
from groundstation.link.service import Outgoing, Service
from groundstation.telemetry.tlog import LINK_RX, LINK_TX

#: .tlog timestamps are Unix microseconds: virtual time counts from this fixed epoch
#: (2026-01-01T00:00:00Z), so logs are reproducible and still sort and plot like real ones.
VIRTUAL_EPOCH_US = 1_767_225_600_000_000


class Recorder(Protocol):
    def record(self, raw: bytes, link: int, time_us: int) -> None: ...


class SyncLink:
    """MAVLink over a pty, single-threaded: ``pump(now)`` reads, ``send`` writes; both record."""

    def __init__(
        self,
        port: FdPort,
        *,
        recorder: Recorder | None = None,
        heartbeat_period_s: float | None = 1.0,
        epoch_us: int = VIRTUAL_EPOCH_US,
    ) -> None:
        self.port = port
        self.recorder = recorder
        self.codec = MavCodec()
        self.seq = SequenceLoss()  # the flight computer's frames
        self.epoch_us = epoch_us
        self.now_us = 0
        self._hb_period_us = None if heartbeat_period_s is None else round(heartbeat_period_s * 1e6)
        self._next_hb_us = 0

    @property
    def now_s(self) -> float:
        return self.now_us / 1e6

    def send(self, message: Message) -> None:
        raw = self.codec.encode(message)
        self.port.write(raw)
        if self.recorder is not None:
            self.recorder.record(raw, LINK_TX, self.epoch_us + self.now_us)

    def pump(self, now_us: int) -> list[MessageEvent]:
        """Everything received up to now, recorded at ``now_us``; sends the heartbeat if due."""
        self.now_us = now_us
        frames = self.codec.feed(self.port.read_available())
        events = []
        for f in frames:
            if self.recorder is not None:
                self.recorder.record(f.raw, LINK_RX, self.epoch_us + now_us)
            if (f.sysid, f.compid) == (FC_SYSID, FC_COMPID):
                self.seq.add(f.seq)
            events.append(MessageEvent.from_frame(f, self.now_s))
        if self._hb_period_us is not None and now_us >= self._next_hb_us:
            self._next_hb_us = now_us + self._hb_period_us
            self.send(GCS_HEARTBEAT)
        return events

    def lost_frames(self) -> int:
        """Frames of the flight computer lost for good: missing from the sequence numbers
        with ``REORDER_WINDOW`` later frames received (one overtaken by a reply just before
        the count is read is not loss yet)."""
        return self.seq.confirmed


M = TypeVar("M", bound=Message)


class WaitFor(Service[M]):
    """Done at the flight computer's first ``kind`` message that ``accept`` takes;
    LinkTimeout after ``timeout_s`` of virtual time, naming ``what`` was awaited and (with
    ``describe``) the last such message heard."""

    def __init__(
        self,
        kind: type[M],
        what: str,
        timeout_s: float,
        accept: Callable[[M], bool] | None = None,
        describe: Callable[[M], str] | None = None,
    ) -> None:
        self.kind, self.what, self.timeout = kind, what, timeout_s
        self.accept, self.describe = accept, describe
        self.done = False
        self.deadline = None
        self._got: M | None = None
        self._last: M | None = None

    def start(self, now: float) -> Outgoing:
        self.deadline = now + self.timeout
        return []

    def handle(self, event: MessageEvent, now: float) -> Outgoing:
        m = event.message
        if (
            self.done
            or not isinstance(m, self.kind)
            or (event.sysid, event.compid)
            != (
                FC_SYSID,
                FC_COMPID,
            )
        ):
            return []
        self._last = m
        if self.accept is None or self.accept(m):
            self._got = m
            self.done = True
            self.deadline = None
        return []

    def poll(self, now: float) -> Outgoing:
        if not self.done and self.deadline is not None and now >= self.deadline:
            self.done = True
        return []

    def result(self) -> M:
        if self._got is None:
            heard = ""
            if self.describe is not None:
                last = self._last
                heard = f" ({'none heard' if last is None else 'last: ' + self.describe(last)})"
            raise LinkTimeout(
                f"no {self.what} within {self.timeout:g} s of virtual time on the telemetry "
                f"link{heard}"
            )
        return self._got


class WaitHeartbeat(WaitFor[Heartbeat]):
    """Done at the flight computer's first heartbeat; LinkTimeout after ``timeout_s``."""

    def __init__(self, timeout_s: float = 5.0) -> None:
        super().__init__(Heartbeat, "heartbeat from the flight computer", timeout_s)


@dataclass
class FcObserver:
    """What the ground station learns from the telemetry while flying."""

    status: B2FcStatus | None = None
    texts: list[tuple[float, str]] = field(default_factory=list)
    control: list[tuple[float, B2Control]] = field(default_factory=list)

    def observe(self, ev: MessageEvent) -> None:
        if (ev.sysid, ev.compid) != (FC_SYSID, FC_COMPID):
            return
        m = ev.message
        if isinstance(m, B2FcStatus):
            self.status = m
        elif isinstance(m, StatusText):
            self.texts.append((ev.time_s, m.text))
        elif isinstance(m, B2Control):
            self.control.append((ev.time_s, m))

    @property
    def state(self) -> int | None:
        return None if self.status is None else self.status.state


Step = tuple[str, Service[Any]]


class GroundSession:
    """Runs services one after the other, one pump per tick; results by step name."""

    def __init__(self, link: SyncLink, steps: list[Step] | None = None) -> None:
        self.link = link
        self.steps: list[Step] = list(steps or [])
        self.results: dict[str, Any] = {}
        self.observer = FcObserver()
        self._started = False
        self.on_done: Callable[[str, Any], None] | None = None

    @property
    def idle(self) -> bool:
        return not self.steps

    def add(self, name: str, service: Service[Any]) -> None:
        self.steps.append((name, service))

    def _send_all(self, out: Outgoing) -> None:
        for m in out:
            self.link.send(m)

    def on_tick(self, now_us: int) -> None:
        try:
            events = self.link.pump(now_us)
        except LinkError as exc:
            raise HilError(f"telemetry link failed at t = {now_us / 1e6:.2f} s: {exc}") from exc
        now = self.link.now_s
        for ev in events:
            self.observer.observe(ev)
        while self.steps:
            name, svc = self.steps[0]
            if not self._started:
                self._started = True
                self._send_all(svc.start(now))
            for ev in events:
                if svc.done:
                    break
                self._send_all(svc.handle(ev, now))
            if not svc.done:
                self._send_all(svc.poll(now))
            if not svc.done:
                return
            self.steps.pop(0)
            self._started = False
            events = []  # the next service starts fresh at the next tick's messages
            result = svc.result()  # raises the service's error (timeout, refusal)
            self.results[name] = result
            if self.on_done is not None:
                self.on_done(name, result)
