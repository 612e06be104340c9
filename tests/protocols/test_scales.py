from __future__ import annotations

import pytest

from protocols.scales import INT32_MAX, INT32_MIN, Q16_16, QFormat, from_q, to_q


def test_q16_16_edges() -> None:
    assert Q16_16.name == "Q16.16"
    assert to_q(1.0) == 65536
    assert to_q(-0.5 / 65536) == -1  # half away from zero
    assert to_q(0.4 / 65536) == 0
    assert to_q(Q16_16.max_value) == INT32_MAX
    assert to_q(Q16_16.min_value) == INT32_MIN
    assert from_q(INT32_MIN) == -32768.0


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 32768.0, -32768.01])
def test_to_q_refuses(value: float) -> None:
    with pytest.raises(ValueError, match=r"Q16\.16|not finite"):
        to_q(value)


def test_qformat_validates_bits() -> None:
    with pytest.raises(ValueError, match=r"0\.\.31"):
        QFormat(32)
