"""Everything a campaign checks before its first flight, each failure one line naming it.

* the size: more flights than ``max_flights`` need ``--yes``;
* the plant parameters: known names, values that make a plant (:func:`plants.check`);
* the flight computer parameters: a ``b2fc`` is started here, its parameters read, and every
  value the sweep will set is set once on it: an unknown name or a value it refuses (out of
  range, not an integer for an INT32) is named now rather than in a thousand rows;
* the output directory (:func:`open_directory`): a new one, or a campaign's (resumed), or one
  without our files; ``--force`` starts the campaign afresh.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from groundstation.campaign import plants
from groundstation.campaign.space import FC_PREFIX, PLANT_PREFIX, Sweep
from groundstation.campaign.table import FLIGHTS, PARTS, TRACES
from groundstation.errors import CommandRefused, InputError, OutputError
from groundstation.fileio import write_atomic
from groundstation.hil.launch_profile import HandLaunch
from groundstation.hil.reference import Reference
from groundstation.hil.sensors import SensorModel, SensorParams
from groundstation.hil.session import HilSession, unknown_parameter
from groundstation.hil.vehicle import Vehicle

MARK = "campaign.json"
#: our files in an output directory (the figures are made anew by every run)
OURS = (MARK, FLIGHTS, TRACES, PARTS)


def check_size(sweep: Sweep, max_flights: int, yes: bool) -> None:
    if sweep.n_flights > max_flights and not yes:
        raise InputError(
            f"the sweep is {sweep.n_flights} flights ({sweep.n_points} points x {sweep.runs} "
            f"runs), more than --max-flights {max_flights}; pass --yes to fly them"
        )


def check_plant(sweep: Sweep) -> None:
    names = sweep.names(PLANT_PREFIX)
    if names:
        values = [
            {n[len(PLANT_PREFIX) :]: v for n, v in p.items() if n.startswith(PLANT_PREFIX)}
            for p in sweep.points()
        ]
        plants.check(values)


def check_fc(sweep: Sweep, ref: Reference, command: Sequence[str] | None = None) -> None:
    """Set every value the sweep gives a flight computer parameter on a ``b2fc`` started
    here (see the module docstring)."""
    values: dict[str, list[float]] = {n: [v] for n, v in sweep.base.fc_params}
    for a in sweep.axes:
        if a.name.startswith(FC_PREFIX):
            values.setdefault(a.name[len(FC_PREFIX) :], []).extend(a.values)
    if not values:
        return
    plant = plants.plant_for(ref, {}, sweep.base.integrator)
    with HilSession(command=command) as session:
        launch = HandLaunch(ref.launch_angle_rad)
        rng = np.random.default_rng(0)
        plant.set_state(plant.rest_state())
        sensors = SensorModel(SensorParams(), rng, gravity=plant.gravity)
        session.hold(Vehicle(plant, launch), sensors)
        session.prepare(ref)  # reads the parameters (and loads the reference)
        for name, vals in values.items():
            if name not in session.params:
                raise InputError(unknown_parameter(name, session.params))
            for v in vals:
                try:
                    session.set_params({name: v})
                except (CommandRefused, ValueError) as exc:
                    raise InputError(f"fc.{name} = {v:g}: {exc}") from exc


def open_directory(out: Path, *, force: bool, describe: dict[str, object]) -> bool:
    """Make ``out`` the campaign's directory; True when it resumes a campaign there."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {out} exists and is not a directory")
    if not out.parent.is_dir():
        raise OutputError(f"output {out}: directory {out.parent} does not exist")
    mark = out / MARK
    resume = mark.exists() and not force
    if not resume:
        present = [n for n in OURS if (out / n).exists()]
        if present and not force:
            raise OutputError(
                f"output {out} holds {', '.join(present)} but no {MARK}; pass --force to "
                "replace them"
            )
        for n in present:
            p = out / n
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    out.mkdir(exist_ok=True)
    write_atomic(mark, json.dumps(describe, indent=2, default=str) + "\n")
    return resume
