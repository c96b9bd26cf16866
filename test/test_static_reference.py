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
from trainbridge_ros.model.deck_points import deck_points
from trainbridge_ros.model.static import load_vectors, static_reference
from trainbridge_ros.model.system import build_system


def direct_deck_deflection(system, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(n_deck, n_positions) deck deflection with the train at every lead position, and (n_points, n_positions)
    at every deflection point of the deck (nodes and between them, deck_points.py)."""
    st, veh = system.structure, system.vehicle
    x_lead = np.arange(st.bridge_start, st.bridge_end + veh.length + step, step)
    U = spla.splu(sp.csc_matrix(st.K)).solve(load_vectors(system, x_lead[:, None] + veh.wheel_offsets,
                                                          veh.static_loads))
    U = np.vstack([U, np.zeros((1, U.shape[1]))])  # last row: constrained DOFs
    dofs = st.deck_w_dofs
    points = deck_points(st)
    gd = points.global_dofs(st.node_dofs[st.deck_nodes])
    at_points = np.einsum("pj,pjn->pn", points.shape, U[np.where(gd >= 0, gd, -1)])
    return U[np.where(dofs >= 0, dofs, -1)], at_points


def assert_matches_direct(system, step: float) -> None:
    ref = static_reference(system, step)
    W, at_points = direct_deck_deflection(system, step)
    assert np.max(np.abs(ref["envelope"] - W.max(axis=1))) <= 1e-12 * W.max()
    # the worst value over the deck's points, read between nodes only near the peak node: the worst of all points
    assert ref["max"] == pytest.approx(at_points.max(), rel=1e-12) and ref["max"] >= W.max() * (1 - 1e-12)
    points = deck_points(system.structure)
    at = np.flatnonzero(np.isclose(points.x, ref["x"], rtol=0, atol=1e-12))
    assert at.size == 1 and at_points[at[0]].max() == pytest.approx(at_points.max(), rel=1e-12)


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
