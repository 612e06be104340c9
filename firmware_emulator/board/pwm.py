"""PWM timers of B2's flight computer: prescaler, auto-reload and capture/compare registers.

Configuration (TIM3 on APB1, timer clock 90 MHz; the constants are the control core's,
``firmware_emulator.core.servo``):

=====  ====  ======  =====  ======  =======================================================
timer  PSC   tick    ARR    period  channels
=====  ====  ======  =====  ======  =======================================================
TIM3   89    1 us    19999  20 ms   CH1 left hindlimb servo, CH2 right hindlimb servo,
                                    CH3 flapping-motor ESC (all 50 Hz)
TIM4   89    1 us    19999  20 ms   CH1 right wing fold servo, CH2 left wing fold servo
=====  ====  ======  =====  ======  =======================================================

With a 1 MHz counter one CCR count is one microsecond of pulse, so the firmware writes pulse
widths straight into CCR. Output is high while ``CNT < CCR`` (PWM mode 1); a CCR above ARR
holds the pin high for the whole period, which :meth:`PwmTimer.pulse_us` reports as the
period (what a servo would see).
"""

from __future__ import annotations

from firmware_emulator.board import APB1_TIMER_HZ
from firmware_emulator.core.servo import TIM3_ARR, TIM3_PSC


class PwmTimer:
    """One general-purpose timer in PWM mode 1 with up to four channels."""

    __slots__ = ("arr", "ccr", "clock_hz", "name", "psc")

    def __init__(self, name: str, clock_hz: int, psc: int, arr: int, channels: int = 4) -> None:
        if not 0 <= psc <= 0xFFFF or not 0 < arr <= 0xFFFF:
            raise ValueError(f"{name}: PSC {psc} / ARR {arr} do not fit the 16-bit registers")
        self.name = name
        self.clock_hz = clock_hz
        self.psc = psc
        self.arr = arr
        self.ccr = [0] * channels

    @property
    def tick_ns(self) -> int:
        return (self.psc + 1) * 1_000_000_000 // self.clock_hz

    @property
    def period_us(self) -> int:
        return (self.arr + 1) * (self.psc + 1) * 1_000_000 // self.clock_hz

    def write_ccr(self, channel: int, value: int) -> None:
        """Write CCRx (channel 1-based, as the reference manual numbers them)."""
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"{self.name} CCR{channel} = {value} does not fit 16 bits")
        self.ccr[channel - 1] = value

    def pulse_us(self, channel: int) -> int:
        """High time of the channel's output, microseconds."""
        ccr = min(self.ccr[channel - 1], self.arr + 1)
        return ccr * (self.psc + 1) * 1_000_000 // self.clock_hz


class PwmOutputs:
    """B2's five PWM outputs: two hindlimb servos, the flapping-motor ESC (TIM3) and the two
    wing fold servos (TIM4, another APB1 timer with the same configuration)."""

    __slots__ = ("tim3", "tim4")

    def __init__(self) -> None:
        self.tim3 = PwmTimer("TIM3", APB1_TIMER_HZ, psc=TIM3_PSC, arr=TIM3_ARR)
        self.tim4 = PwmTimer("TIM4", APB1_TIMER_HZ, psc=TIM3_PSC, arr=TIM3_ARR)

    def write_ccr(
        self, ccr_left: int, ccr_right: int, ccr_throttle: int, ccr_fold_r: int, ccr_fold_l: int
    ) -> None:
        """The core's compare values into TIM3 CCR1..3 and TIM4 CCR1..2 (1 us per count)."""
        ccr = self.tim3.ccr
        ccr[0] = ccr_left
        ccr[1] = ccr_right
        ccr[2] = ccr_throttle
        ccr4 = self.tim4.ccr
        ccr4[0] = ccr_fold_r
        ccr4[1] = ccr_fold_l

    def pulses(self) -> tuple[int, int, int, int, int]:
        """(left, right, throttle, fold right, fold left) pulse widths in us on the pins."""
        t, f = self.tim3, self.tim4
        return t.pulse_us(1), t.pulse_us(2), t.pulse_us(3), f.pulse_us(1), f.pulse_us(2)
