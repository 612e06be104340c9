"""The emulated STM32F429 board around the firmware: clock, UARTs, PWM timers, flash.

Numbers of the part (STM32F429II, as on B2):

* Cortex-M4F at 180 MHz (SYSCLK from the PLL; AHB 180 MHz, APB1 45 MHz, APB2 90 MHz, so the
  timer clocks are 90 MHz on APB1 and 180 MHz on APB2).
* 192 KB of contiguous SRAM (SRAM1 112 KB + SRAM2 16 KB + SRAM3 64 KB; the 64 KB CCM is
  not counted). :data:`RAM_BUDGET` says where it goes.
* 2 MB of flash; the emulator keeps the firmware's data sectors as files in a directory.
"""

from __future__ import annotations

# The reference store's size is a wire fact (the largest table the ground may send): it is
# defined in protocols/ and reserved here, in the RAM budget.
from protocols.wire import REF_STORE_BYTES

SYSCLK_HZ = 180_000_000
APB1_TIMER_HZ = 90_000_000
APB2_TIMER_HZ = 180_000_000
SRAM_BYTES = 192 * 1024

#: The flash partition that holds ``/ref/`` (two 128 KB sectors of the F429's 2 MB): the
#: sum of every file's size there, bytes, and how many files and directories it may hold.
REF_PARTITION_BYTES = 256 * 1024
REF_PARTITION_ENTRIES = 32
#: The flash partition of the flight logs (``/log/``: four 128 KB sectors), bytes.
LOG_PARTITION_BYTES = 512 * 1024
#: RAM of the flight logger: 0.5 s of ARMED ticks before the trigger and three 1,000-byte
#: write blocks (``services/flightlog.py``).
LOG_RAM_BYTES = 8000
#: The FTP server: its request and reply buffers, the open session, a burst, the resend
#: cache (``services/ftp``, ``RAM_BYTES`` there itemises it).
FTP_RAM_BYTES = 2 * 1024
#: DMA circular RX buffer of each UART, bytes.
UART_RX_DMA_BYTES = 512
#: Bounded TX queue of the telemetry UART, bytes.
TELEM_TX_QUEUE_BYTES = 2048
#: Bounded TX queue of the HIL UART, bytes.
HIL_TX_QUEUE_BYTES = 1024

#: Where the 192 KB go (bytes). Checked by the tests to fit in SRAM_BYTES.
RAM_BUDGET: dict[str, int] = {
    "main stack (MSP)": 8 * 1024,
    "interrupt stack headroom": 4 * 1024,
    "reference store (active table)": REF_STORE_BYTES,
    "FTP: session, burst, request/reply buffers, 4 senders' last replies": FTP_RAM_BYTES,
    "telemetry UART RX DMA ring": UART_RX_DMA_BYTES,
    "HIL UART RX DMA ring": UART_RX_DMA_BYTES,
    "telemetry UART TX queue": TELEM_TX_QUEUE_BYTES,
    "HIL UART TX queue": HIL_TX_QUEUE_BYTES,
    "MAVLink parsers (2 x 280 B frame buffer + state)": 1024,
    "parameter RAM copy (64 x 24 B)": 64 * 24,
    "control core state (PD, filter window <= 64, trigger, SM)": 1024,
    "signing key + link timestamps": 256,
    "flight log: pre-trigger ring + write blocks": LOG_RAM_BYTES,
    "heap / .bss / .data slack": 0,  # filled below
}
RAM_BUDGET["heap / .bss / .data slack"] = SRAM_BYTES - sum(RAM_BUDGET.values())
