"""``b2gs export`` and ``b2gs plot``: a recorded ``.tlog`` as tables or as Fig. 6."""

from __future__ import annotations

import argparse
from pathlib import Path

FORMATS = ("csv", "parquet", "mat")


def _export(args: argparse.Namespace) -> int:
    # heavy dependencies (pyarrow, scipy) load only when the command runs
    from groundstation.telemetry import export as export_mod  # noqa: PLC0415

    log = Path(args.log)
    if not log.is_file():
        raise FileNotFoundError(f"log {log} does not exist")
    tables, report = export_mod.export(log, args.format, args.out)
    rows = sum(t.rows for t in tables.values())
    note = ""
    if report.truncated_bytes:
        note = f" (skipped a truncated last record of {report.truncated_bytes} bytes)"
    print(f"exported {rows} messages of {len(tables)} types to {args.out}{note}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from groundstation.telemetry import plots  # noqa: PLC0415  (matplotlib on demand)

    for log in args.logs:
        if not Path(log).is_file():
            raise FileNotFoundError(f"log {log} does not exist")
    out = plots.plot_flights(args.logs, args.out, reference=args.ref)
    print(f"wrote {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a .tlog to CSV, Parquet or MAT in SI units",
        description="One table per message type with time_s (log time) and the message's "
        "fields in SI units (see docs/link.md).",
    )
    p.add_argument("log", metavar="LOG.tlog")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument(
        "--out",
        required=True,
        help="csv: a directory (or a .zip); parquet: a directory; mat: a .mat file",
    )
    p.set_defaults(func=_export)

    q = sub.add_parser(
        "plot",
        help="plot pitch and altitude flown against the reference (Fig. 6)",
    )
    q.add_argument("logs", nargs="+", metavar="LOG.tlog", help="one or more flights")
    q.add_argument("--ref", metavar="FILE.b2r", help="reference table (default: from the log)")
    q.add_argument("--out", required=True, metavar="FIG.png")
    q.set_defaults(func=_plot)
