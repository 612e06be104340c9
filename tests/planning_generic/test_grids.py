"""One transcription's blocks serve every grid; the final time can be pinned per solve; the
slow steps of a build are announced through ``progress``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import ParameterError
from groundstation.trajopt import derivcache
from groundstation.trajopt.collocation import HermiteSimpson, LinearGuess
from groundstation.trajopt.ocp import FreeTime
from groundstation.trajopt.result import Progress, Step
from tests.planning_generic.problems import double_integrator


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("B2GS_CACHE_DIR", str(tmp_path))
    return tmp_path


def _min_time(upper: float = 10.0):  # type: ignore[no-untyped-def]
    ocp = double_integrator(FreeTime(guess=1.0, lower=0.1, upper=upper))
    ocp.bound_controls(lower=[-2.0], upper=[2.0])
    ocp.running_cost(lambda x, u, t: 0.01 * u[0] ** 2)
    ocp.terminal_cost(lambda xf, tf: tf)
    return ocp


def test_the_blocks_do_not_depend_on_the_knot_count(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ocp = _min_time()
    events: list[object] = []
    coarse = HermiteSimpson(11, jit=True, progress=events.append).solve(ocp, check=True)
    steps = [e.text for e in events if isinstance(e, Step)]
    assert any(t.startswith("deriving the interval block") for t in steps), steps
    assert any(t.startswith("compiling") for t in steps), steps
    assert any(isinstance(e, Progress) for e in events)
    entries = sorted(p.name for p in (cache / "derivatives").iterdir())
    libraries = sorted(p.name for p in (cache / "jit").iterdir())

    def no_derive(*args: object) -> None:
        raise AssertionError("a new grid derived a block again")

    monkeypatch.setattr(derivcache, "derive", no_derive)
    events.clear()
    fine = HermiteSimpson(41, jit=True, progress=events.append).solve(ocp, coarse, check=True)
    assert not [e for e in events if isinstance(e, Step)]  # nothing derived or compiled
    assert sorted(p.name for p in (cache / "derivatives").iterdir()) == entries
    assert sorted(p.name for p in (cache / "jit").iterdir()) == libraries
    assert fine.tf == pytest.approx(2 * np.sqrt(0.5), rel=5e-3)  # bang-bang, d = 1, |a| <= 2


def test_solve_can_pin_a_free_final_time_without_changing_the_layout() -> None:
    ocp = _min_time()
    hs = HermiteSimpson(21)
    layout = hs.build(ocp).layout
    before = (layout.lbx.copy(), layout.ubx.copy())
    pinned = hs.solve(ocp, LinearGuess([0, 0], [1, 0]), tf=2.5, check=True)
    assert pinned.tf == 2.5 and pinned.t[-1] == 2.5
    np.testing.assert_array_equal(layout.lbx, before[0])
    np.testing.assert_array_equal(layout.ubx, before[1])
    free = hs.solve(ocp, pinned, check=True)  # the same transcription, tf free again
    assert free.tf < 2.0
    with pytest.raises(ParameterError, match="tf=20"):
        hs.solve(ocp, pinned, tf=20.0)
    with pytest.raises(ParameterError, match="pins a free final time"):
        HermiteSimpson(11).solve(double_integrator(1.0), tf=0.5)
