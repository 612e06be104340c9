"""Every plan becomes a reference table one way: protocols.b2r round trip, identity, CSV,
and the output policy (an existing file is refused unless forced, nothing half-written)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import OutputError
from groundstation.planning.exports import csv_header, write_reference
from groundstation.planning.maneuver import Plan
from protocols import b2r


def test_reference_round_trips(launch_plan: Plan) -> None:
    r = launch_plan.result
    table = b2r.decode(b2r.encode(launch_plan.reference()))
    b2r.validate_for_flight(table)
    assert table.sample_period_us == 10_000
    assert [c.name for c in table.channels] == [
        "time", "pitch", "pitch_rate", "alt", "climb", "tail", "throttle",
    ]  # fmt: skip
    assert table.n_samples == int(np.floor(r.tf / 0.01 + 1e-9)) + 1
    t = 0.01 * np.arange(table.n_samples)
    assert np.allclose(table.column("time"), t, atol=2**-17)
    spline = r.state(t)
    for ch, i in (("pitch", 0), ("alt", 2), ("tail", 3), ("pitch_rate", 4), ("climb", 6)):
        assert np.max(np.abs(np.array(table.column(ch)) - spline[:, i])) <= 2**-17 + 1e-12
    assert set(table.column("throttle")) == {1.0}
    # the same plan gives the same bytes, and so the same identity (the content's CRC)
    assert b2r.encode(launch_plan.reference()) == b2r.encode(launch_plan.reference())
    assert table.identity == b2r.identity(b2r.encode(launch_plan.reference()))


def test_write_reference_writes_both_files_and_refuses_to_replace(
    launch_plan: Plan, tmp_path: Path
) -> None:
    out = tmp_path / "launch.b2r"
    written = write_reference(launch_plan, out)
    assert written.path == out and written.csv == tmp_path / "launch.csv"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["launch.b2r", "launch.csv"]
    table = b2r.decode(out.read_bytes())
    assert written.identity == table.identity
    with written.csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == table.n_samples
    assert list(rows[0]) == ["time_s", "pitch_rad", "pitch_rate_rad_s", "alt_m", "climb_m_s",
                             "tail_rad", "throttle"]  # fmt: skip
    cols = launch_plan.reference_columns()
    assert float(rows[-1]["alt_m"]) == pytest.approx(cols["alt"][-1], abs=1e-8)
    assert np.allclose([float(x["pitch_rad"]) for x in rows], table.column("pitch"), atol=2e-5)
    before = out.read_bytes()
    (tmp_path / "launch.csv").write_text("mine")
    with pytest.raises(OutputError, match="exists"):
        write_reference(launch_plan, out)
    assert out.read_bytes() == before and (tmp_path / "launch.csv").read_text() == "mine"
    write_reference(launch_plan, out, force=True)
    assert (tmp_path / "launch.csv").read_text().startswith("time_s,")


def test_csv_headers_carry_the_units() -> None:
    assert [csv_header(c) for c in ("time", "pitch_rate", "throttle", "fold_r", "other")] == [
        "time_s", "pitch_rate_rad_s", "throttle", "fold_r_m", "other",
    ]  # fmt: skip
