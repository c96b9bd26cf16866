"""Long trains at a cost linear in the train: the band structure the core exploits is exact to round-off.

The core keeps the structure's one-step inverse only within a window of each running-beam DOF and
couples wheels only within a band; the static reference sums influence lines over each wheel's reach;
the metrics are taken on every step whatever is recorded. Each shortcut is checked here against the
full (dense) computation it replaces.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from trainbridge_ros import api
from trainbridge_ros.model import operators
from trainbridge_ros.model.operators import StructureOps
from trainbridge_ros.model.solver import CoupledStepper, allocate
from trainbridge_ros.model.system import build_system


def long_train(n_cars: int, **extra: object) -> api.Scenario:
    """The single span with n_cars and approach/exit tracks long enough for the whole train."""
    track = float(np.ceil((26.0 * n_cars + 20.0) / 1.25) * 1.25)
    return api.load("single_span", {"train.n_cars": n_cars, "track.approach_length_m": track,
                                    "track.exit_length_m": track, **extra})


@pytest.mark.parametrize("overrides", [{}, {"bridge.damping_model": "modal"}, {"solver.time_step_s": 2e-4}])
def test_inverse_window_holds_every_entry_above_round_off(overrides):
    system = build_system(api.load("single_span", overrides))
    ops = StructureOps(system.structure, system.scheme)
    n, w = system.structure.n_dof, ops.window
    dense = sla.cho_solve_banded((ops.upper, False), np.eye(n))
    cols = ops.run_dofs.ravel()
    for r, g in enumerate(cols):
        if g < 0:
            assert not ops.operators.inverse_window[r].any()
            continue
        rows = np.arange(g - w, g + w + 1)
        inside = (rows >= 0) & (rows < n)
        col = dense[:, g]
        got = ops.operators.inverse_window[r]
        assert np.max(np.abs(got[inside] - col[rows[inside]])) <= 1e-13 * np.abs(col).max()
        outside = np.abs(np.arange(n) - g) > w
        assert np.abs(col[outside]).max(initial=0.0) <= 1e-17 * np.abs(col).max()


def test_band_coupling_equals_dense_coupling(monkeypatch):
    """Four cars for 3000 steps: the windowed, banded core against the same core with the whole inverse
    (WINDOW_TOL = 0 grows the window to the whole structure, so every wheel pair is coupled)."""
    system = build_system(long_train(4, **{"train.speed_kmh": 250.0, "train.initial_gap_m": 2.0}))

    def advance(stepper: CoupledStepper) -> dict[str, np.ndarray]:
        out = allocate(system, 3000)
        stepper.advance(3000, out, 0, 1)
        return out

    banded = CoupledStepper(system)
    monkeypatch.setattr(operators, "WINDOW_TOL", 0.0)
    dense = CoupledStepper(system)
    # with WINDOW_TOL = 0 the window grows until every entry beyond it is exactly 0.0 in floating point (or it
    # spans the structure), so the dense stepper holds every nonzero entry of the inverse and couples every pair
    assert dense.structure_ops.window >= 4 * banded.structure_ops.window
    assert dense.wheels.band == system.vehicle.n_wheels - 1
    assert banded.wheels.band < dense.wheels.band and banded.structure_ops.window < system.structure.n_dof / 4
    a, b = advance(banded), advance(dense)
    assert system.wheel_x(a["t"][-1])[0] > system.structure.bridge_start + 10.0  # the train is on the bridge
    assert (a["p"] == 0.0).any() and a["p"].max() > 1.5 * system.vehicle.static_loads.max()  # lift-off and impact
    assert np.max(np.abs(a["deck"] - b["deck"])) <= 1e-10 * np.abs(b["deck"]).max()
    assert np.max(np.abs(a["p"] - b["p"])) <= 1e-9 * system.vehicle.static_loads.max()


def test_window_and_band_do_not_grow_with_the_train():
    """Cost per step ~ DOFs + wheels: the inverse window and the wheel band are the same for 6 and 12 cars."""
    short, long = CoupledStepper(build_system(long_train(6))), CoupledStepper(build_system(long_train(12)))
    assert long.structure_ops.window == short.structure_ops.window
    assert long.wheels.band == short.wheels.band
    assert long.structure_ops.operators.inverse_window.shape[1] == 2 * short.structure_ops.window + 1


def test_metrics_are_taken_on_every_step_whatever_is_recorded():
    sc = api.load("single_span", {"train.speed_kmh": 200.0})
    full = api.run(sc)
    thin = api.run(sc.with_overrides({"solver.record_every": 37}))
    assert len(thin.t) == len(full.t) // 37
    assert thin.metrics == full.metrics
    # the decimated history alone misses the peaks that the every-step metrics hold
    assert thin.wheel_loads.max() <= full.metrics["max_wheel_load_n"]
    # the deflection peak is read at the deck's points, nodes among them (deck_points.py): at least the nodes' peak
    assert full.metrics["max_deflection_m"] >= full.deck_deflection.max()
