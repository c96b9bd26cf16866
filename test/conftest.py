"""Shared scenario builders for the verification tests."""

from __future__ import annotations

import pytest

from trainbridge_ros import api

BARE_BEAM = {
    "track.enabled": False,
    "train.n_cars": 1,
    "train.initial_gap_m": 0.0,
    "train.run_out_m": 0.0,
    "bridge.damping_model": "none",
}


def bare_beam(**extra: object) -> api.Scenario:
    """The Table 1 span alone (no track), rigid supports, undamped, with the given overrides."""
    return api.load("single_span", {**BARE_BEAM, **extra})


@pytest.fixture
def single_span() -> api.Scenario:
    return api.load("single_span")
