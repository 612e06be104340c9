"""``b2gs export`` and ``b2gs plot``: a recorded ``.tlog`` as tables or as Fig. 6."""

from __future__ import annotations

import argparse
import sys

from groundstation.fileio import shown

FORMATS = ("csv", "parquet", "mat")


def _export(args: argparse.Namespace) -> int:
    # heavy dependencies (pyarrow, scipy) load only when the command runs
    from groundstation.telemetry import export as export_mod  # noqa: PLC0415

    tables, report = export_mod.export(args.log, args.format, args.out, force=args.force)
    rows = sum(t.rows for t in tables.values())
    notes = []
    if report.undecodable:
        notes.append(f"skipped {report.undecodable} of {report.records} frames that do not decode")
    if report.truncated_bytes:
        notes.append(f"skipped a truncated last record of {report.truncated_bytes} bytes")
    print(f"exported {rows} messages of {len(tables)} types to {shown(args.out)}")
    for note in notes:
        print(f"b2gs export: warning: {note}", file=sys.stderr)
    return 0


def _plot(args: argparse.Namespace) -> int:
    from groundstation.telemetry import plots  # noqa: PLC0415  (matplotlib on demand)

    out = plots.plot_flights(args.logs, args.out, reference=args.ref, force=args.force)
    print(f"wrote {shown(out)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a .tlog to CSV, Parquet or MAT in SI units",
        description="One table per message type with time_s (log time) and the message's "
        "fields in SI units (see docs/link.md). An empty log, or one of which no frame "
        "decodes, is an error; frames that do not decode are skipped and counted.",
    )
    p.add_argument("log", metavar="LOG.tlog")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument(
        "--out",
        required=True,
        help="csv: a new directory (or a .zip); parquet: a new directory (one "
        "MESSAGE.parquet per message type); mat: a .mat file",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing output (a directory only if it holds nothing but an "
        "earlier export's MESSAGE.csv/.parquet files; never the log)",
    )
    p.set_defaults(func=_export)

    q = sub.add_parser(
        "plot",
        help="plot pitch and altitude flown against the reference (Fig. 6)",
    )
    q.add_argument("logs", nargs="+", metavar="LOG.tlog", help="one or more flights")
    q.add_argument("--ref", metavar="FILE.b2r", help="reference table (default: from the log)")
    q.add_argument("--out", required=True, metavar="FIG.png", help="FIG.png, FIG.pdf or FIG.svg")
    q.add_argument("--force", action="store_true", help="replace an existing figure")
    q.set_defaults(func=_plot)
