"""Packet loss from sequence numbers: gaps count, reordering does not."""

from __future__ import annotations

from groundstation.link.monitor import REORDER_WINDOW, LinkMonitor


def _feed(seqs: list[int]) -> tuple[int, int]:
    mon = LinkMonitor()
    for k, seq in enumerate(seqs):
        mon.on_frame(1, 1, seq % 256, now=k * 0.01)
    (src,) = mon.sources()
    return src.received, src.lost


def test_in_order_across_the_wrap_is_lossless() -> None:
    assert _feed(list(range(250, 262))) == (12, 0)


def test_a_gap_counts_its_missing_frames() -> None:
    assert _feed([1, 2, 3, 7, 8]) == (5, 3)


def test_a_priority_frame_overtaking_the_queue_is_not_loss() -> None:
    # the FC packs telemetry 10..12, then an ACK (13) overtakes them on the wire
    assert _feed([9, 13, 10, 11, 12, 14, 15]) == (7, 0)


def test_late_frames_beyond_the_window_stay_lost() -> None:
    seqs = [0, 2, *range(3, 3 + REORDER_WINDOW + 2), 1]
    received, lost = _feed(seqs)
    assert received == len(seqs)
    assert lost == 1  # seq 1 came too late to be taken for reordering


def test_duplicates_and_restarts_are_not_loss() -> None:
    assert _feed([5, 6, 6, 7]) == (4, 0)
    assert _feed([100, 101, 0, 1, 2]) == (5, 0)
