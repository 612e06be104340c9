"""The reference table round-trips through protocols.b2r."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from groundstation.planning.launch import LaunchPlan
from groundstation.planning.reference_export import (
    reference_bytes,
    reference_columns,
    write_reference,
)
from protocols import b2r


def test_reference_round_trips(launch_plan: LaunchPlan) -> None:
    r = launch_plan.result
    table = b2r.decode(reference_bytes(launch_plan))
    b2r.validate_for_flight(table)
    assert table.sample_period_us == 10_000
    assert [c.name for c in table.channels] == [
        "time",
        "pitch",
        "pitch_rate",
        "alt",
        "climb",
        "tail",
        "throttle",
    ]
    assert table.n_samples == int(np.floor(r.tf / 0.01 + 1e-9)) + 1
    t = 0.01 * np.arange(table.n_samples)
    assert np.allclose(table.column("time"), t, atol=2**-17)
    spline = r.state(t)
    for ch, i in (("pitch", 0), ("alt", 2), ("tail", 3), ("pitch_rate", 4), ("climb", 6)):
        assert np.max(np.abs(np.array(table.column(ch)) - spline[:, i])) <= 2**-17 + 1e-12
    assert set(table.column("throttle")) == {1.0}
    # the same plan gives the same bytes, and so the same identity
    assert reference_bytes(launch_plan) == reference_bytes(launch_plan)
    assert table.identity == b2r.identity(reference_bytes(launch_plan))


def test_write_reference_writes_both_files(launch_plan: LaunchPlan, tmp_path: Path) -> None:
    out = tmp_path / "launch.b2r"
    b2r_path, csv_path = write_reference(launch_plan, out)
    assert b2r_path == out and csv_path == tmp_path / "launch.csv"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["launch.b2r", "launch.csv"]
    table = b2r.decode(out.read_bytes())
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == table.n_samples
    cols = reference_columns(launch_plan)
    assert float(rows[-1]["alt_m"]) == np.round(cols["alt"][-1], 6)
    assert np.allclose([float(x["pitch_rad"]) for x in rows], table.column("pitch"), atol=2e-5)
