from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.firmware.ground import B2fc, Peer, running


@pytest.fixture
def fc(tmp_path: Path) -> Iterator[tuple[B2fc, Peer, Peer]]:
    """A running ``b2fc --pty --hil-pty`` (real time) on a fresh flash dir, killed on teardown."""
    with running(tmp_path / "flash") as handles:
        yield handles


@pytest.fixture
def fc_lockstep(tmp_path: Path) -> Iterator[tuple[B2fc, Peer, Peer]]:
    """The same with ``--lockstep``: its clock moves only with the plant's HIL pairs."""
    with running(tmp_path / "flash", lockstep=True) as handles:
        yield handles
