"""The vehicle/bridge split used by the ROS graph equals the monolithic solver (exact interface model)."""

import numpy as np
import pytest

from trainbridge_ros import api
from trainbridge_ros.model.partition import coupling_steps, run_partitioned
from trainbridge_ros.model.system import build_system


@pytest.mark.parametrize("scenario,substeps", [("single_span", 1), ("single_span", 7), ("two_span", 20)])
def test_split_matches_monolithic(scenario, substeps):
    sc = api.load(scenario)
    ref = api.run(sc)
    out = run_partitioned(build_system(sc), substeps)
    scale = ref.deck_deflection.max()
    assert np.max(np.abs(out["deck"][:, :, 0] - ref.deck_deflection)) < 1e-8 * scale
    assert np.max(np.abs(out["wheel_loads"] - ref.wheel_loads)) < 1e-6 * ref.static_loads.max()


def test_hht_split_matches_monolithic():
    sc = api.load("single_span", {"solver.scheme": "hht", "solver.hht_alpha": -0.1, "train.speed_kmh": 200.0})
    ref = api.run(sc)
    out = run_partitioned(build_system(sc), 10)
    assert np.max(np.abs(out["deck"][:, :, 0] - ref.deck_deflection)) < 1e-8 * ref.deck_deflection.max()
    assert np.max(np.abs(out["wheel_loads"] - ref.wheel_loads)) < 1e-6 * ref.static_loads.max()


def test_coupling_steps_cover_the_run():
    assert coupling_steps(45, 20) == [20, 20, 5]
    assert coupling_steps(40, 20) == [20, 20]
