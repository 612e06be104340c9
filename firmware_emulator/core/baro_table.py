"""Generator of the barometric altitude table (data "in flash"; floats allowed here only).

The firmware turns pressure into altitude with the formula the paper uses (Section IV),
``h = 44330 * (1 - (p / p0) ** 0.1903)`` with ``p0 = 1013.25 hPa``, by linear interpolation
in a table of that formula sampled every 1 hPa from 300 to 1200 hPa (901 int32 entries,
3.6 KB of flash). In the C firmware the table is a ``const int32_t`` array emitted by this
generator at build time; here :func:`make_table` runs once at import and the result is a
tuple of ints. Nothing in the control path calls it again.

Entries are Q16.16 metres, rounded half away from zero (``protocols.scales.to_q``).
"""

from __future__ import annotations

from protocols.scales import to_q

P0_HPA = 1013.25
EXPONENT = 0.1903
H_SCALE_M = 44330.0

#: Table span and step, in whole hPa. The step is one hPa so that, with pressure in Q12.20
#: hPa, the table index is the integer part and the interpolation weight the 20-bit fraction.
P_MIN_HPA = 300
P_MAX_HPA = 1200


def altitude_m(p_hpa: float) -> float:
    """The float reference formula (paper, Section IV)."""
    return H_SCALE_M * (1.0 - (p_hpa / P0_HPA) ** EXPONENT)


def make_table(p_min_hpa: int = P_MIN_HPA, p_max_hpa: int = P_MAX_HPA) -> tuple[int, ...]:
    """Q16.16 altitudes at p_min, p_min + 1, ..., p_max hPa."""
    if not 0 < p_min_hpa < p_max_hpa:
        raise ValueError(f"bad table span {p_min_hpa}..{p_max_hpa} hPa")
    return tuple(to_q(altitude_m(float(p))) for p in range(p_min_hpa, p_max_hpa + 1))
