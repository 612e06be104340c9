"""Any plan as files: the reference table (``.b2r``), a CSV beside it, and its figure.

:func:`write_reference` is the one way a plan becomes a reference table, whatever the
maneuver: the table is :meth:`~groundstation.planning.maneuver.Plan.reference` (100 Hz,
Q16.16, sampled from the plan's own splines), its identity the content's
(:func:`protocols.b2r.identity`), and the CSV holds the same samples before quantization,
one column per channel with its unit in the header (``time_s, pitch_rad, ...``).

Outputs follow :func:`groundstation.fileio.check_output`: an existing file is refused unless
``force``; both files are checked, then both encoded, then each written atomically, so a
refusal or an error leaves nothing behind and a reader never sees half a file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from groundstation.errors import OutputError
from groundstation.fileio import atomic_path, check_output, write_atomic
from groundstation.planning.maneuver import Maneuver, Plan
from protocols import b2r


@dataclass(frozen=True)
class WrittenReference:
    """What :func:`write_reference` wrote: the table's path, the CSV's and the table."""

    path: Path
    csv: Path
    table: b2r.ReferenceTable

    @property
    def identity(self) -> int:
        return self.table.identity


def csv_header(name: str) -> str:
    """``pitch`` -> ``pitch_rad``: the channel and its unit from :data:`b2r.KNOWN_CHANNELS`."""
    unit = b2r.KNOWN_CHANNELS.get(name, "").split(",")[0].strip()
    if not unit or unit[0].isdigit():  # "0..1, flapping motor command": no unit
        return name
    return f"{name}_{unit.replace('/', '_')}"


def csv_text(plan: Plan) -> str:
    cols = plan.reference_columns()
    lines = [",".join(csv_header(name) for name in cols)]
    for row in zip(*cols.values(), strict=True):
        lines.append(",".join(f"{v:.9g}" for v in row))
    return "\n".join(lines) + "\n"


def reference_paths(out: str | Path) -> tuple[Path, Path]:
    """``(FILE.b2r, FILE.csv)`` for an output name, which must end in ``.b2r``."""
    target = Path(out)
    if target.suffix != ".b2r":
        raise OutputError(f"reference file {target} must end in .b2r")
    return target, target.with_suffix(".csv")


def check_reference_output(out: str | Path, *, force: bool) -> tuple[Path, Path]:
    """Refuse, before any planning, outputs that could not be written (see the module)."""
    target, csv_path = reference_paths(out)
    check_output(target, force=force, what="reference")
    check_output(csv_path, force=force, what="reference CSV")
    return target, csv_path


def write_reference(plan: Plan, out: str | Path, *, force: bool = False) -> WrittenReference:
    """Write ``out`` (``.b2r``) and the CSV beside it (same name, ``.csv``)."""
    target, csv_path = check_reference_output(out, force=force)
    table = plan.reference()
    blob = b2r.encode(table)
    text = csv_text(plan)
    write_atomic(target, blob)
    write_atomic(csv_path, text)
    return WrittenReference(target, csv_path, table)


def write_plot(maneuver: Maneuver, plan: Plan, out: str | Path, *, force: bool = False) -> Path:
    """The maneuver's figure of ``plan`` as a PNG, written atomically."""
    target = Path(out)
    if target.suffix != ".png":
        raise OutputError(f"plot file {target} must end in .png")
    check_output(target, force=force, what="plot")
    with atomic_path(target) as tmp:
        maneuver.plot(plan, tmp)
    return target
