"""Link health from the connection's own counters: the one place the TUI turns them into rates.

The connection counts frames and bytes each way (``CodecStats``), packet loss per source
(``LinkMonitor``) and keeps the last HEARTBEAT; :class:`HealthMeter` samples those counters
on the host clock and gives rates over the last :data:`WINDOW_S` seconds. B2_CONTROL arrivals
are counted here too (the reader thread calls :meth:`HealthMeter.telemetry_arrived`), so the
Flight screen's rate is the rate the ground station receives now, and falls to 0 when the
link is lost, instead of being computed from the board times of old samples.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

from groundstation.link.connection import LinkStats
from groundstation.tui.model import LinkHealth
from protocols.wire import FC_COMPID, FC_SYSID

WINDOW_S = 2.0


@dataclass(frozen=True, slots=True)
class _Counters:
    t: float
    rx_msgs: int
    tx_msgs: int
    rx_bytes: int
    tx_bytes: int
    telemetry: int


class HealthMeter:
    """Rates of the connection's counters; thread-safe (the reader thread counts telemetry,
    the UI thread asks for :meth:`health`)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._samples: deque[_Counters] = deque()
        self._telemetry = 0
        self._last_telemetry: float | None = None

    def telemetry_arrived(self, now: float) -> None:
        with self._lock:
            self._telemetry += 1
            self._last_telemetry = now

    def health(
        self,
        stats: LinkStats,
        now: float,
        *,
        heartbeat_s: float | None,
        signing_ours: bool,
    ) -> LinkHealth:
        codec = stats.codec
        fc = [s for s in stats.sources if (s.sysid, s.compid) == (FC_SYSID, FC_COMPID)]
        with self._lock:
            cur = _Counters(
                now,
                codec.frames,
                codec.sent,
                codec.rx_bytes,
                codec.tx_bytes,
                self._telemetry,
            )
            samples = self._samples
            samples.append(cur)
            while len(samples) > 2 and now - samples[1].t >= WINDOW_S:
                samples.popleft()
            old = samples[0]
            last_telemetry = self._last_telemetry
        span = cur.t - old.t

        def rate(a: int, b: int) -> float:
            return (b - a) / span if span > 0 else 0.0

        return LinkHealth(
            heartbeat_age_s=None if heartbeat_s is None else max(now - heartbeat_s, 0.0),
            telemetry_age_s=None if last_telemetry is None else max(now - last_telemetry, 0.0),
            telemetry_hz=rate(old.telemetry, cur.telemetry),
            rx_msgs_s=rate(old.rx_msgs, cur.rx_msgs),
            tx_msgs_s=rate(old.tx_msgs, cur.tx_msgs),
            rx_bytes_s=rate(old.rx_bytes, cur.rx_bytes),
            tx_bytes_s=rate(old.tx_bytes, cur.tx_bytes),
            loss=fc[0].loss_fraction if fc else 0.0,
            bad_crc=codec.bad_crc,
            bad_signature=codec.bad_signature,
            dropped_bytes=codec.dropped_bytes,
            signing_ours=signing_ours,
            reconnects=stats.reconnects,
        )
