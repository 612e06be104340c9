"""Regenerate ``loadcell_synthetic.csv``: the clamped B2 model with a known pronation amplitude.

The recording mimics the paper's load-cell set-up (section II.C): 1 kHz, a 1 s no-flapping
segment for the bias, then 2 s at each of 4..10 Hz; sensor bias 0.137 N, white noise 0.01 N,
a 180 Hz motor vibration of 0.05 N (above the 50 Hz filter) and quantization to the JR3's
0.005 N resolution. The true amplitude is :data:`TRUE_AMPLITUDE_DEG`; ``b2gs fit-thrust`` on
the file recovers it (tests/planning_b2/test_thrust_fit.py).

    python groundstation/planning/data/make_loadcell_csv.py [OUT.csv]
"""

from __future__ import annotations

import sys
from pathlib import Path

from groundstation.planning.params import B2Params
from groundstation.planning.thrust_fit import DEFAULT_DATA, synthesize, write_csv

TRUE_AMPLITUDE_DEG = 30.0


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else DEFAULT_DATA
    write_csv(synthesize(B2Params(), amplitude_deg=TRUE_AMPLITUDE_DEG), out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
