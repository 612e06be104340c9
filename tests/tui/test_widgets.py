"""The pure parts of the TUI: braille raster, connection bar text, telemetry ring, and the
coalescing of progress messages."""

from __future__ import annotations

import threading
from dataclasses import replace
from pathlib import Path

from groundstation.tui.messages import PlanProgressed, UploadProgressed
from groundstation.tui.model import (
    ConnectionStatus,
    LinkHealth,
    PlanProgress,
    TelemetryRing,
    TelemetrySample,
)
from groundstation.tui.widgets.connection_bar import render_status
from groundstation.tui.widgets.plot import BRAILLE_BASE, Series, data_range, fmt, raster


def dots(cell_char: str) -> int:
    return 0 if cell_char == " " else ord(cell_char) - BRAILLE_BASE


def test_horizontal_line_lights_one_dot_row() -> None:
    # 4 cells x 2 rows = 8 x 8 dots; y = 0 in [-1, 1] maps to dot row round(3.5) = 4 (row 1,
    # dot row 0 of that cell: bits 0x01 left, 0x08 right)
    cells = raster([Series("h", [0.0, 1.0], [0.0, 0.0])], 4, 2, (0.0, 1.0), (-1.0, 1.0))
    assert [c.char for c in cells[0]] == [" "] * 4
    assert [dots(c.char) for c in cells[1]] == [0x09] * 4
    assert all(c.color == "white" for c in cells[1])


def test_vertical_extent_and_clipping() -> None:
    # a line from the bottom-left to the top-right corner touches both corner dots
    cells = raster([Series("d", [0.0, 1.0], [0.0, 1.0], "red")], 3, 3, (0.0, 1.0), (0.0, 1.0))
    assert dots(cells[2][0].char) & 0x40  # bottom-left dot of the bottom-left cell
    assert dots(cells[0][2].char) & 0x08  # top-right dot of the top-right cell
    # values outside the range are clipped to the border, not dropped
    clipped = raster([Series("c", [0.0], [5.0])], 2, 1, (0.0, 1.0), (0.0, 1.0))
    assert dots(clipped[0][0].char) == 0x01


def test_non_finite_points_break_the_line_and_last_series_wins() -> None:
    nan = float("nan")
    cells = raster(
        [Series("a", [0.0, 0.5, 1.0], [0.0, nan, 0.0], "red")], 8, 1, (0.0, 1.0), (-1.0, 1.0)
    )
    lit = [i for i, c in enumerate(cells[0]) if c.char != " "]
    assert lit == [0, 7]  # the two end points only: the NaN cut the segment
    both = raster(
        [Series("a", [0, 1], [0, 0], "red"), Series("b", [0, 1], [0, 0], "blue")],
        2,
        1,
        (0.0, 1.0),
        (-1.0, 1.0),
    )
    assert {c.color for c in both[0]} == {"blue"}


def test_ranges_and_labels() -> None:
    assert data_range([Series("a", [1, 2], [3, 3])], "y") == (2.7, 3.3)  # flat: widened 10%
    assert data_range([], "x") == (0.0, 1.0)
    assert fmt(1700.0) == "1700" and fmt(-30.21) == "-30.2" and fmt(1e-9) == "0"
    assert len(fmt(123456.0)) <= 6


def test_connection_bar_says_everything_in_80_columns() -> None:
    status = ConnectionStatus(
        port="/dev/pts/7",
        link="lost",
        fc_state="REFERENCE_LOADED",
        faults=0x41,
        ref_id=0x5D0C9A3B,
        signing=True,
        recording=Path("flights/x.tlog"),
        hil=True,
        health=LinkHealth(
            heartbeat_age_s=6.2,
            telemetry_hz=0.0,
            loss=0.125,
            bad_crc=3,
            rx_msgs_s=0.0,
            tx_msgs_s=1.0,
            tx_bytes_s=21.0,
        ),
    )
    text = render_status(status).plain
    first, second = text.split("\n")
    for part in ("/dev/pts/7@115200", "LOST", "HIL", "REF LOADED?", "ref 5d0c9a3b", "SIGNED"):
        assert part in first, part  # "?": the last state heard, not confirmed while LOST
    assert "REC" in first
    for part in ("faults PITCH_LIMIT|ROLL_LIMIT", "hb 6.2s", "loss 12.5%", "crc 3", "tx 21B/s"):
        assert part in second, part
    assert len(first) <= 80 and len(second) <= 80
    wide = render_status(status, 120).plain.split("\n")[1]
    assert "tx 1/s 21B/s" in wide and "tel 0Hz" in wide  # the message rates when they fit
    idle = render_status(ConnectionStatus()).plain
    assert "no port" in idle and "DISCONNECTED" in idle and "unsigned" in idle
    assert "rec off" in idle and "ctrl+o connects" in idle
    connected = render_status(replace(status, link="connected")).plain
    assert "REF LOADED?" not in connected and "REF LOADED" in connected


def sample(t: float) -> TelemetrySample:
    return TelemetrySample(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1500, 1500, 1000, "IDLE")


def test_ring_keeps_the_newest_and_counts_everything() -> None:
    ring = TelemetryRing(maxlen=100)

    def writer(offset: int) -> None:
        for k in range(1000):
            ring.append(sample(offset + k))

    threads = [threading.Thread(target=writer, args=(i * 10_000,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    seq, items = ring.snapshot()
    assert seq == 4000 and len(items) == 100
    seq, last = ring.snapshot(3)
    assert len(last) == 3 and last == items[-3:]


def test_progress_messages_coalesce() -> None:
    a = PlanProgressed(PlanProgress(1, 2.0, 0.1, 0.1))
    b = PlanProgressed(PlanProgress(2, 1.0, 0.01, 0.01))
    assert b.can_replace(a)
    assert UploadProgressed(10, 20).can_replace(UploadProgressed(5, 20))
    assert not UploadProgressed(10, 20).can_replace(a)
