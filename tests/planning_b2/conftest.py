"""Shared, expensive fixtures: one launch plan per session (a few seconds once compiled)."""

from __future__ import annotations

import pytest

from groundstation.planning.launch import plan_launch
from groundstation.planning.launch_problem import LaunchOptions
from groundstation.planning.maneuver import Plan


@pytest.fixture(scope="session")
def launch_plan() -> Plan:
    return plan_launch(LaunchOptions(tf_guess_s=1.0))
