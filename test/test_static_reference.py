"""The static reference (influence lines summed over each wheel's reach) against the direct solve it replaces.

The direct solve puts the whole train at every position, K u = F, and reads the deck: no influence lines, no
reach, no chunks. Checked on the paper case at the shipped mesh and at the metrics' position step, and on a
ten-car train, once in one chunk of points and once in many.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from trainbridge_ros import api
from trainbridge_ros.model import static
from trainbridge_ros.model.static import load_vectors, static_reference
from trainbridge_ros.model.system import build_system


def direct_deck_deflection(system, step: float) -> np.ndarray:
    """(n_deck, n_positions) deck deflection with the train at every lead position."""
    st, veh = system.structure, system.vehicle
    x_lead = np.arange(st.bridge_start, st.bridge_end + veh.length + step, step)
    U = spla.splu(sp.csc_matrix(st.K)).solve(load_vectors(system, x_lead[:, None] + veh.wheel_offsets,
                                                          veh.static_loads))
    dofs = st.deck_w_dofs
    return np.where(dofs[:, None] >= 0, U[np.clip(dofs, 0, None)], 0.0)


def assert_matches_direct(system, step: float) -> None:
    ref = static_reference(system, step)
    W = direct_deck_deflection(system, step)
    assert np.max(np.abs(ref["envelope"] - W.max(axis=1))) <= 1e-12 * W.max()
    assert ref["max"] == pytest.approx(W.max(), rel=1e-12)
    # the deck node of the worst deflection: one where the direct solve attains it (the paper train's two bogies
    # make near-ties, within round-off, between train positions metres apart, so no position is reported)
    assert W[ref["node"]].max() == pytest.approx(W.max(), rel=1e-12)
    assert ref["x"] == system.structure.deck_x[ref["node"]]


def test_paper_case_at_the_metrics_step_equals_direct_solve():
    sc = api.load("single_span")
    assert_matches_direct(build_system(sc), sc["metrics.static_position_step_m"])


@pytest.mark.parametrize("work_entries", [static.WORK_ENTRIES, 5_000])
def test_long_train_in_one_or_many_chunks_equals_direct_solve(monkeypatch, work_entries):
    """Ten cars on the baseline mesh; 5,000 entries split each grid of points into chunks of a few hundred."""
    track = float(np.ceil((26.0 * 10 + 20.0) / 1.25) * 1.25)
    system = build_system(api.load("single_span", {"train.n_cars": 10, "track.approach_length_m": track,
                                                   "track.exit_length_m": track,
                                                   "track.rail_elements_per_segment": 1}))
    monkeypatch.setattr(static, "WORK_ENTRIES", work_entries)
    assert_matches_direct(system, 0.1)


@pytest.mark.parametrize("scenario", ["single_span", "two_span"])
def test_one_car_on_either_bridge_equals_direct_solve(scenario):
    assert_matches_direct(build_system(api.load(scenario, {"train.n_cars": 1})), 0.1)
