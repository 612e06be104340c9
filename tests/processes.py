"""Waiting on processes the tests did not start (no polling: a pidfd is readable at exit)."""

from __future__ import annotations

import os
import select


def exits_within(pid: int, timeout_s: float) -> bool:
    """Whether process ``pid`` (not necessarily our child) ends within ``timeout_s``."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        return bool(select.select([fd], [], [], timeout_s)[0])
    finally:
        os.close(fd)
