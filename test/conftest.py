"""Shared scenario builders for the verification tests."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from trainbridge_ros import api
from trainbridge_ros.tools import import_strain

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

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


GRAPH_STARTERS = ("run_sim", "start_sim", "start_fixture")  # graph_helpers functions that start ROS processes


def pytest_configure(config: pytest.Config) -> None:
    # a suite started in the background of a non-interactive shell inherits SIGINT ignored, and an ignored signal
    # stays ignored across exec: every process the fault tests start would then shrug off their Ctrl-C. A handler
    # is reset to the default at exec, so the children start as under a terminal.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    config.addinivalue_line("markers", "graph: starts ROS processes on the private domain; "
                                       "`pytest -m 'not graph'` is the fast inner loop")
    config.addinivalue_line("markers", "ros_args(*args): --ros-args for rclpy.init in test_nodes.py")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.module is not None and any(hasattr(item.module, f) for f in GRAPH_STARTERS):
            item.add_marker(pytest.mark.graph)


@pytest.fixture(scope="session")
def synthetic_bag(tmp_path_factory) -> Path:
    """The bundled synthetic recording imported into a bag once for the session (replay and identify tests)."""
    out = tmp_path_factory.mktemp("synthetic") / "synthetic"
    assert import_strain.main([str(EXAMPLES / "SYNTHETIC_two_span_150kmh_3cars.csv"), "--meta",
                               str(EXAMPLES / "SYNTHETIC_two_span_150kmh_3cars.yaml"), "--out", str(out)]) == 0
    return out
