"""The ground station's MAVLink connection: one reader thread, messages pushed up.

::

    with Connection("/dev/ttyACM0", 115200) as conn:
        conn.wait_heartbeat(5.0)
        with conn.queue() as q:
            event = q.get(timeout=1.0)

The reader thread reads the port, feeds the sans-I/O codec, records every valid frame to
the optional recorder, updates the link monitor and hands frozen events to subscribers.
It also sends the 1 Hz GCS heartbeat and notices silence (LOST after 5 s). When the port
fails (USB unplugged, ``b2fc`` restarted) the error is published as a
:class:`LinkErrorEvent` and the port is reopened by its path, with exponential backoff,
until it comes back or the connection is closed.

Callbacks run in the reader thread and must not block (the TUI posts them on with
``call_from_thread``); an exception in a callback is logged with its traceback and the
callback stays subscribed.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from groundstation.errors import LinkError, LinkTimeout
from groundstation.link.clock import SYSTEM_CLOCK, Clock
from groundstation.link.codec import FC_COMPID, FC_SYSID, CodecStats, Frame, MavCodec
from groundstation.link.events import (
    Callback,
    Event,
    EventQueue,
    LinkErrorEvent,
    LinkState,
    MessageEvent,
    Subscription,
)
from groundstation.link.messages import Heartbeat, Message, SetupSigning
from groundstation.link.monitor import LOST_AFTER_S, LinkMonitor, SourceStats
from groundstation.link.transport import Transport, open_serial

log = logging.getLogger(__name__)

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
GCS_HEARTBEAT = Heartbeat(
    type=MAV_TYPE_GCS,
    autopilot=MAV_AUTOPILOT_INVALID,
    base_mode=0,
    custom_mode=0,
    system_status=MAV_STATE_ACTIVE,
)
DIRECTION_RX = 0  # .tlog link number of received frames (MAVProxy: link 0)
DIRECTION_TX = 3  # .tlog link number of sent frames (MAVProxy's choice for its own sends)


class Recorder(Protocol):
    def record(self, raw: bytes, link: int, time_us: int) -> None: ...


@dataclass(frozen=True, slots=True)
class LinkStats:
    state: LinkState
    port: str
    baud: int
    codec: CodecStats
    sources: tuple[SourceStats, ...]
    reconnects: int


TransportFactory = Callable[[str, int], Transport]


class Connection:
    """A MAVLink 2 link to the flight computer by pyserial URL or device path."""

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        *,
        clock: Clock = SYSTEM_CLOCK,
        recorder: Recorder | None = None,
        transport_factory: TransportFactory = open_serial,
        heartbeat_period_s: float | None = 1.0,
        lost_after_s: float = LOST_AFTER_S,
        reconnect: bool = True,
        backoff_s: tuple[float, float] = (0.05, 2.0),
        target: tuple[int, int] = (FC_SYSID, FC_COMPID),
    ) -> None:
        self.port = port
        self.baud = baud
        self.clock = clock
        self.target_system, self.target_component = target
        self._factory = transport_factory
        self._recorder = recorder
        self._hb_period = heartbeat_period_s
        self._reconnect = reconnect
        self._backoff = backoff_s
        self.codec = MavCodec(signing_time_us=clock.time_us)
        self.monitor = LinkMonitor(lost_after_s=lost_after_s)
        self._lock = threading.RLock()  # codec, transport and recorder
        self._subs_lock = threading.Lock()
        self._subs: list[Subscription] = []
        self._transport: Transport | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._next_hb: float | None = None
        self._reconnects = 0
        self.last_heartbeat: MessageEvent | None = None

    # ---- lifecycle -----------------------------------------------------------------

    def open(self) -> Connection:
        """Open the port (raises LinkError if it cannot) and start the reader thread."""
        if self._thread is not None:
            raise RuntimeError("connection already open")
        self._transport = self._factory(self.port, self.baud)
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, name=f"mavlink-reader {self.port}", daemon=True
        )
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the reader, close the port and publish CLOSED. Idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None
        with self._lock:
            transport, self._transport = self._transport, None
        if transport is not None:
            transport.close()
        for ev in self.monitor.closed(self.clock.monotonic()):
            self._publish(ev)

    def __enter__(self) -> Connection:
        if self._thread is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def state(self) -> LinkState:
        return self.monitor.state

    def stats(self) -> LinkStats:
        with self._lock:
            codec = CodecStats(**{k: getattr(self.codec.stats, k) for k in CodecStats.__slots__})
            return LinkStats(
                self.monitor.state,
                self.port,
                self.baud,
                codec,
                self.monitor.sources(),
                self._reconnects,
            )

    def set_recorder(self, recorder: Recorder | None) -> None:
        """Start or stop recording (both directions) without reopening the link."""
        with self._lock:
            self._recorder = recorder

    # ---- sending -------------------------------------------------------------------

    def send(self, message: Message) -> None:
        """Encode (signed if signing is on), write and record one message. Thread-safe."""
        with self._lock:
            if self._transport is None:
                raise LinkError(
                    f"{self.port} is not open (link {self.monitor.state.value}): "
                    f"waiting for the port to come back"
                )
            raw = self.codec.encode(message)
            self._transport.write(raw)
            # SETUP_SIGNING carries the key in clear: it never goes into a log
            if self._recorder is not None and not isinstance(message, SetupSigning):
                self._recorder.record(raw, DIRECTION_TX, self.clock.time_us())

    def enable_signing(self, key: bytes, *, initial_timestamp: int | None = None) -> None:
        """Sign all traffic from now on; unsigned or badly signed frames are refused."""
        with self._lock:
            self.codec.enable_signing(key, initial_timestamp=initial_timestamp)

    def disable_signing(self) -> None:
        with self._lock:
            self.codec.disable_signing()

    # ---- subscribing ---------------------------------------------------------------

    def subscribe(self, callback: Callback, types: tuple[type, ...] | None = None) -> Subscription:
        """Call ``callback(event)`` in the reader thread for each event (of ``types``)."""
        sub = Subscription(callback, types, self._unsubscribe)
        with self._subs_lock:
            self._subs.append(sub)
        return sub

    def queue(self, types: tuple[type, ...] | None = None, maxsize: int = 10_000) -> EventQueue:
        """A thread-safe queue receiving events (of ``types``); close it when done."""
        q = EventQueue(maxsize)
        q.subscription = self.subscribe(q.put, types)
        return q

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._subs_lock:
            if sub in self._subs:
                self._subs.remove(sub)

    def _publish(self, event: Event) -> None:
        with self._subs_lock:
            subs = list(self._subs)
        for sub in subs:
            if not sub.wants(event):
                continue
            try:
                sub.callback(event)
            except Exception:
                log.exception("subscriber %r raised on %r", sub.callback, type(event).__name__)

    def wait_heartbeat(self, timeout: float) -> MessageEvent:
        """The flight computer's next heartbeat; LinkTimeout naming port and baud if none."""
        with self.queue((Heartbeat,)) as q:
            deadline = self.clock.monotonic() + timeout
            while self.clock.monotonic() < deadline:
                ev = q.get(timeout=min(0.05, max(0.0, deadline - self.clock.monotonic())))
                if (
                    isinstance(ev, MessageEvent)
                    and ev.sysid == self.target_system
                    and ev.compid == self.target_component
                ):
                    return ev
        raise LinkTimeout(
            f"no MAVLink heartbeat from the flight computer within {timeout:g} s on "
            f"{self.port} at {self.baud} baud: check the port and baud"
        )

    # ---- reader thread -------------------------------------------------------------

    def _run(self) -> None:
        backoff = self._backoff[0]
        while not self._stop.is_set():
            transport = self._transport
            if transport is None:
                if self._reconnect and self._try_reopen():
                    backoff = self._backoff[0]
                    continue
                # reopening waits in real time: a port comes back in the real world
                self._stop.wait(backoff)
                backoff = min(backoff * 2.0, self._backoff[1])
                continue
            try:
                data = transport.read(4096)
            except LinkError as exc:
                self._port_failed(transport, exc)
                continue
            if data:
                self._on_bytes(data)
            self._periodic()

    def _on_bytes(self, data: bytes) -> None:
        with self._lock:
            frames = self.codec.feed(data)
            now = self.clock.monotonic()
            time_us = self.clock.time_us()
            if self._recorder is not None:
                for f in frames:
                    self._recorder.record(f.raw, DIRECTION_RX, time_us)
        for frame in frames:
            self._on_frame(frame, now)

    def _on_frame(self, frame: Frame, now: float) -> None:
        for ev in self.monitor.on_frame(frame.sysid, frame.compid, frame.seq, now):
            self._publish(ev)
        event = MessageEvent.from_frame(frame, now)
        if (
            isinstance(frame.message, Heartbeat)
            and frame.sysid == self.target_system
            and frame.compid == self.target_component
        ):
            self.last_heartbeat = event
        self._publish(event)

    def _periodic(self) -> None:
        now = self.clock.monotonic()
        for ev in self.monitor.poll(now):
            self._publish(ev)
        if self._hb_period is None:
            return
        if self._next_hb is None or now >= self._next_hb:
            self._next_hb = now + self._hb_period
            try:
                self.send(GCS_HEARTBEAT)
            except LinkError as exc:
                with self._lock:
                    transport = self._transport
                if transport is not None:
                    self._port_failed(transport, exc)

    def _port_failed(self, transport: Transport, exc: LinkError) -> None:
        with self._lock:
            if self._transport is not transport:
                return
            self._transport = None
        now = self.clock.monotonic()
        self._publish(LinkErrorEvent(exc, now))
        try:
            transport.close()
        except LinkError as close_exc:
            log.warning("closing the failed port: %s", close_exc)
        for ev in self.monitor.port_failed(str(exc), now):
            self._publish(ev)

    def _try_reopen(self) -> bool:
        try:
            transport = self._factory(self.port, self.baud)
        except LinkError:
            return False  # still gone; the first failure was published, keep trying
        with self._lock:
            if self._stop.is_set():
                transport.close()
                return False
            self._transport = transport
            self._reconnects += 1
        self.monitor.port_reopened(self.clock.monotonic())
        log.info("%s reopened", self.port)
        return True
