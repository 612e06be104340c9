"""Bit-level emulator of B2's STM32F429 flight computer (integer-only firmware core)."""
