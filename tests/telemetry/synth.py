"""Synthetic flight logs: frames packed by pymavlink, recorded by our TlogWriter."""

from __future__ import annotations

import math
from pathlib import Path

from groundstation.telemetry.tlog import LINK_RX, LINK_TX, TlogWriter
from protocols import dialect

T0_US = 1_700_000_000_000_000
Q = 65536


def pitch_ref(t: float) -> float:
    return 0.35 + 0.1 * math.sin(2 * math.pi * 3 * t)


def alt_ref(t: float) -> float:
    return 1.5 * t


def make_log(path: Path, n_flying: int = 100, *, pitch_offset: float = 0.02) -> list[bytes]:
    """A log: GCS heartbeat (sent), FC heartbeat, statustext, param, ``n_flying`` B2_CONTROL
    ticks at 100 Hz in FLYING (t_ref from 10 ms), then B2_FC_STATUS DONE. Returns the frames."""
    m = dialect.load()
    fc = m.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = m.MAVLink(None, srcSystem=255, srcComponent=190)
    frames: list[tuple[int, int, bytes]] = []

    def add(mav: object, msg: object, link: int, t_us: int) -> None:
        frames.append((t_us, link, bytes(msg.pack(mav))))  # type: ignore[attr-defined]
        mav.seq = (mav.seq + 1) % 256  # type: ignore[attr-defined]

    add(gcs, m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), LINK_TX, T0_US)
    add(fc, m.MAVLink_heartbeat_message(1, 3, 0, 0, 3, 3), LINK_RX, T0_US + 1000)
    add(fc, m.MAVLink_statustext_message(6, b"armed", 0, 0), LINK_RX, T0_US + 2000)
    add(fc, m.MAVLink_param_value_message(b"PD_KP_PITCH", 0.0, 6, 1, 0), LINK_RX, T0_US + 3000)
    for k in range(n_flying):
        t = (k + 1) * 0.01
        pm, pr = pitch_ref(t) + pitch_offset, pitch_ref(t)
        am, ar = alt_ref(t) - 0.05, alt_ref(t)
        msg = m.MAVLink_b2_control_message(
            10_000 + 10 * k,
            round(t * 1000),
            k,
            round(pm * Q),
            round(pr * Q),
            round(am * Q),
            round(ar * Q),
            round((pr - pm) * Q),
            round((ar - am) * Q),
            round(0.1 * Q),
            0,
            1550,
            1550,
            1800,
            4,
            0,
        )
        add(fc, msg, LINK_RX, T0_US + 10_000 + 10_000 * k)
    status = m.MAVLink_b2_fc_status_message(20_000, 42, 10_000, 0, 0, 0, 0, 0, 0, 5, 0)
    add(fc, status, LINK_RX, T0_US + 10_000 * (n_flying + 2))
    with TlogWriter(path) as rec:
        for t_us, link, raw in frames:
            rec.record(raw, link, t_us)
    return [raw for _, _, raw in frames]
