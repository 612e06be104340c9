"""Shared, expensive fixtures: one launch plan per session (about 5 s once compiled)."""

from __future__ import annotations

import pytest

from groundstation.planning.launch import LaunchOptions, LaunchPlan, plan_launch


@pytest.fixture(scope="session")
def launch_plan() -> LaunchPlan:
    return plan_launch(LaunchOptions(tf_guess_s=1.0))
