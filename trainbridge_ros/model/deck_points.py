"""Where the deck's deflection is read for the peak of Eq. 10: every deck node and POINTS_PER_ELEMENT - 1
points between each pair, from the element's own Hermite shape functions (the FE field, not a finer mesh).

Eq. 10 takes the maximum over x, and it need not fall on a node: at 310 km/h on the paper's span it lies
0.33 m from midspan, half-way between the nodes 0.657 m apart, and the nodes alone gave 11.315 mm for the
field's 11.412 mm (impact factor 0.621 for 0.634; the 10-element field read this way is within 0.01 % of
an 80-element mesh's). Eight points per element keep the sampling loss of a span-long deflection shape
below 0.02 % even on the shortest element.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .beam import hermite
from .structure import Structure

POINTS_PER_ELEMENT = 8


@dataclass(frozen=True)
class DeckPoints:
    """Evaluation points of the deck deflection: x [m] (n_p,), the deck nodes (n_p, 2) of the element each
    lies on (a node's own point uses its node twice with a zero shape on the second), Hermite values (n_p, 4)
    for (w_a, theta_a, w_b, theta_b), and the point of each deck node (n_deck,)."""

    x: np.ndarray
    nodes: np.ndarray
    shape: np.ndarray
    node_point: np.ndarray

    def values(self, w: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Deflection at the points (..., n_p) from deck-node deflections and slopes (..., n_deck)."""
        a, b = self.nodes[:, 0], self.nodes[:, 1]
        s = self.shape
        return w[..., a] * s[:, 0] + theta[..., a] * s[:, 1] + w[..., b] * s[:, 2] + theta[..., b] * s[:, 3]

    def global_dofs(self, deck_dofs: np.ndarray) -> np.ndarray:
        """(n_p, 4) structure DOFs of (w_a, theta_a, w_b, theta_b), -1 where constrained (deck_dofs: (n_deck, 2))."""
        return np.concatenate([deck_dofs[self.nodes[:, 0]], deck_dofs[self.nodes[:, 1]]], axis=1)


def deck_points(structure: Structure, per_element: int = POINTS_PER_ELEMENT) -> DeckPoints:
    """The points of a deck whose nodes, sorted by x, are joined by elements one after the other (one beam)."""
    x_nodes = structure.deck_x
    xs, nodes, shapes, node_point = [], [], [], []
    for k, x in enumerate(x_nodes):
        node_point.append(len(xs))
        xs.append(x)
        nodes.append((k, k))
        shapes.append((1.0, 0.0, 0.0, 0.0))
        if k + 1 < len(x_nodes):
            length = x_nodes[k + 1] - x
            for j in range(1, per_element):
                xi = j / per_element
                xs.append(x + xi * length)
                nodes.append((k, k + 1))
                shapes.append(tuple(hermite(xi, length)))
    return DeckPoints(np.array(xs), np.array(nodes, dtype=np.int64), np.array(shapes), np.array(node_point))
