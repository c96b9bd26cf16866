"""The deck's deflection read between nodes (deck_points.py): exact for the FE field, and the peak of Eq. 10
converged at the shipped 10 deck elements where the nodes alone were 0.8 % low at 310 km/h."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from trainbridge_ros import api
from trainbridge_ros.model.deck_points import POINTS_PER_ELEMENT, deck_points
from trainbridge_ros.model.static import load_vectors
from trainbridge_ros.model.system import build_system


def static_field(elements: int, wheel_x_from_bridge_start: float):
    """Deck deflection at the deck points of a mesh with `elements` per span under one 100 kN wheel."""
    system = build_system(api.load("single_span", {"bridge.elements_per_span": elements}))
    st = system.structure
    x = np.array([[st.bridge_start + wheel_x_from_bridge_start]])
    u = np.append(spla.spsolve(sp.csc_matrix(st.K), load_vectors(system, x, np.array([1e5]))[:, 0]), 0.0)
    points = deck_points(st)
    gd = points.global_dofs(st.node_dofs[st.deck_nodes])
    return points.x - st.bridge_start, (points.shape * u[np.where(gd >= 0, gd, -1)]).sum(axis=1)


def test_points_lie_on_the_deck_and_the_nodes_among_them():
    st = build_system(api.load("single_span")).structure
    points = deck_points(st)
    assert np.all(np.diff(points.x) > 0) and points.x[0] == st.deck_x[0] and points.x[-1] == st.deck_x[-1]
    assert np.array_equal(points.x[points.node_point], st.deck_x)
    assert len(points.x) == (len(st.deck_x) - 1) * POINTS_PER_ELEMENT + 1


def test_static_field_between_nodes_equals_a_mesh_eight_times_finer():
    """No load acts between deck nodes (the rail loads the deck through pads at nodes), so the static field is
    cubic in each element and the Hermite values are the beam's own: the 80-element mesh's nodes agree."""
    x10, w10 = static_field(10, 2.0)
    x80, w80 = static_field(80, 2.0)
    on_fine = np.isclose(x80[:, None], x10[None, :], rtol=0, atol=1e-9)
    i80, i10 = np.nonzero(on_fine)
    assert len(i10) == len(x10)
    assert np.max(np.abs(w10[i10] - w80[i80])) <= 1e-9 * np.abs(w80).max()


@pytest.mark.parametrize("speed", [150.0, 310.0])
def test_impact_factor_converged_at_the_shipped_deck_mesh(speed):
    """The peak of Eq. 10 at 10 deck elements against 40 (measured: 80 within 0.01 % of 40 at the points)."""
    shipped = api.run(api.load("single_span", {"train.speed_kmh": speed})).metrics
    fine = api.run(api.load("single_span", {"train.speed_kmh": speed, "bridge.elements_per_span": 40})).metrics
    assert shipped["max_deflection_m"] == pytest.approx(fine["max_deflection_m"], rel=2e-4)
    assert shipped["impact_factor"] == pytest.approx(fine["impact_factor"], rel=5e-4)
