"""The active reference table as the control loop reads it: raw Q16.16 int32 columns.

Built once per activation from a decoded :class:`protocols.b2r.ReferenceTable` (that is the
reference store's job, not the tick's). Channels stored with other fractional bits are
requantized to Q16.16 at load time (ASR / saturating LSL). Optional channels the table lacks
(``pitch_rate``, ``climb``, ``tail_rot``) are columns of zeros, which makes the D terms
``-Kd * measured_rate`` and the tail rotation 0.

A *lateral* reference (the banked turn) has ``roll`` and ``yaw``; its fold channels
(``fold_r``, ``fold_l``: planned wing lengths, m) are stored as *retraction*, ``FOLD_OPEN -
length`` (QSUB, at load time), so an absent fold channel is a column of zeros: the wing open.

Indexing uses integer time only: sample ``(ticks * tick_us) // sample_period_us`` where
``ticks`` counts control ticks since the launch trigger; past the end the last sample is held
and the reference is *finished* once that index reaches ``n_samples``.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emulator.core.fixedpoint import qsub, requantize
from firmware_emulator.core.servo import FOLD_OPEN_Q16
from protocols.b2r import REQUIRED_CHANNELS, ReferenceTable
from protocols.errors import ReferenceFormatError

Q = 16
OPTIONAL_CHANNELS = ("pitch_rate", "climb", "tail_rot")
MAX_SAMPLES = 65_536  # indices 0..65535 fit B2_CONTROL.ref_index


@dataclass(frozen=True, slots=True)
class RefView:
    ref_id: int
    sample_period_us: int
    n_samples: int
    pitch: tuple[int, ...]
    alt: tuple[int, ...]
    tail: tuple[int, ...]
    throttle: tuple[int, ...]
    pitch_rate: tuple[int, ...]
    climb: tuple[int, ...]
    tail_rot: tuple[int, ...]
    roll: tuple[int, ...] = ()  # lateral channels: () when the table lacks them
    yaw: tuple[int, ...] = ()
    retract_r: tuple[int, ...] = ()  # Q16.16 m short of the open wing
    retract_l: tuple[int, ...] = ()
    lateral: bool = False  # roll and yaw present: the bank loop flies it

    def lateral_column(self, name: str) -> tuple[int, ...]:
        """A lateral channel, zeros when absent (never empty)."""
        col: tuple[int, ...] = getattr(self, name)
        return col if col else (0,) * self.n_samples


def ref_view(table: ReferenceTable) -> RefView:
    """Columns of ``table`` for the core; raises ReferenceFormatError without a required one."""
    names = {c.name for c in table.channels}
    missing = [c for c in REQUIRED_CHANNELS if c not in names]
    if missing:
        raise ReferenceFormatError(f"reference lacks required channels {missing}")
    if table.n_samples < 1:
        raise ReferenceFormatError("reference has no samples")
    if table.n_samples > MAX_SAMPLES:
        raise ReferenceFormatError(
            f"reference has {table.n_samples} samples; B2_CONTROL.ref_index (uint16) allows "
            f"{MAX_SAMPLES}"
        )
    if table.sample_period_us <= 0:
        raise ReferenceFormatError(f"sample period {table.sample_period_us} us is not positive")

    def col(name: str) -> tuple[int, ...]:
        if name not in names:
            return (0,) * table.n_samples
        i = table.channel_index(name)
        fb = table.channels[i].fmt.frac_bits
        return tuple(requantize(row[i], fb, Q) for row in table.raw)

    def retraction(name: str) -> tuple[int, ...]:
        return tuple(qsub(FOLD_OPEN_Q16, v) for v in col(name)) if name in names else ()

    lateral = "roll" in names and "yaw" in names
    return RefView(
        ref_id=table.identity,
        sample_period_us=table.sample_period_us,
        n_samples=table.n_samples,
        pitch=col("pitch"),
        alt=col("alt"),
        tail=col("tail"),
        throttle=col("throttle"),
        pitch_rate=col("pitch_rate"),
        climb=col("climb"),
        tail_rot=col("tail_rot"),
        roll=col("roll") if lateral else (),
        yaw=col("yaw") if lateral else (),
        retract_r=retraction("fold_r"),
        retract_l=retraction("fold_l"),
        lateral=lateral,
    )
