"""Static responses: the equilibrium the run starts from, and the static reference of Eq. 10."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .beam import hermite
from .deck_points import deck_points
from .system import System


def point_shapes(system: System, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Free-DOF indices (n, 4; -1 if constrained) and Hermite values (n, 4) of running-beam points x."""
    st = system.structure
    xs, run_dofs = st.run_x, st.run_dofs
    e = np.clip(np.searchsorted(xs, x) - 1, 0, len(xs) - 2)
    length = xs[e + 1] - xs[e]
    xi = np.clip((x - xs[e]) / length, 0.0, 1.0)
    shapes = hermite(xi, length).T
    dofs = np.empty((len(x), 4), dtype=run_dofs.dtype)
    dofs[:, :2], dofs[:, 2:] = run_dofs[e], run_dofs[e + 1]
    return dofs, np.where(dofs >= 0, shapes, 0.0)


def load_vectors(system: System, wheel_x: np.ndarray, loads: np.ndarray) -> np.ndarray:
    """Nodal force vectors (n_dof, n_cases) of wheel loads at positions wheel_x (n_cases, n_wheels)."""
    n_cases, n_w = wheel_x.shape
    dofs, shapes = point_shapes(system, wheel_x.ravel())
    F = np.zeros((system.structure.n_dof + 1, n_cases))  # last row absorbs constrained DOFs
    cases = np.repeat(np.arange(n_cases), n_w)[:, None].repeat(4, axis=1)
    np.add.at(F, (np.where(dofs >= 0, dofs, -1), cases), shapes * np.tile(loads, n_cases)[:, None])
    return F[:-1]


def interior_flexibility_at(system: System, x: np.ndarray) -> np.ndarray:
    """Element-interior flexibility [m/N] of running-beam points x: l^3 (xi (1 - xi))^3 / (3 EI), or zero
    (core.interior_flexibilities, the same formula in the step kernels)."""
    st = system.structure
    xs = st.run_x
    e = np.clip(np.searchsorted(xs, x) - 1, 0, len(xs) - 2)
    xi = np.clip((x - xs[e]) / (xs[e + 1] - xs[e]), 0.0, 1.0)
    return st.run_interior_flexibility[e] * (xi * (1.0 - xi)) ** 3


def interpolate_run(system: System, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Running-beam deflection at points x from a displacement vector u."""
    dofs, shapes = point_shapes(system, x)
    return (shapes * u[np.clip(dofs, 0, None)]).sum(axis=1)


def initial_state(system: System) -> dict[str, np.ndarray]:
    """Static equilibrium of train and structure at t = 0 (velocities and accelerations zero)."""
    st, veh = system.structure, system.vehicle
    P = veh.static_loads.copy()
    u = spla.spsolve(sp.csc_matrix(st.K), load_vectors(system, system.wheel_x0[None, :], P)[:, 0])
    z = np.zeros(veh.n_dof)
    if veh.n_dof:
        r = (interpolate_run(system, u, system.wheel_x0) + interior_flexibility_at(system, system.wheel_x0) * P
             + np.interp(system.wheel_x0, system.irr_x, system.irr_r))
        zw = r + system.contact.penetration(P)
        wd = veh.wheel_dofs
        free = np.setdiff1d(np.arange(veh.n_dof), wd)
        z[wd] = zw
        z[free] = np.linalg.solve(veh.K[np.ix_(free, free)], veh.f_gravity[free] - veh.K[np.ix_(free, wd)] @ zw)
    zeros = np.zeros_like
    return {"u": u, "v": zeros(u), "a": zeros(u), "z": z, "zd": zeros(z), "zdd": zeros(z), "P": P,
            "P_older": P.copy()}


INFLUENCE_TOL = 1e-18  # influence-line values below this fraction of the largest are treated as zero
WORK_ENTRIES = 1_000_000  # points x deck nodes of influence lines evaluated together: bounds the work arrays (8 MB)
SAME_POINT_ULPS = 16  # wheel offsets within this many ulps of a whole number of steps apart share their points


def influence_at(system: System, Z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(len(x), n_deck) influence lines at running-beam points x: N(x) Z, the shape values as one sparse
    matrix of four entries a row (Z: (n_dof + 1, n_deck), its last row zero for constrained DOFs)."""
    n_dof = system.structure.n_dof
    wd, shapes = point_shapes(system, x)
    N = sp.csr_matrix((shapes.ravel(), np.where(wd >= 0, wd, n_dof).ravel(), np.arange(0, wd.size + 1, 4)),
                      shape=(len(x), n_dof + 1))
    return N @ Z


def shared_grids(offsets: np.ndarray, step: float, tol: float) -> list[tuple[float, list[int], list[int]]]:
    """Classes of wheels that stand on one grid of points: (reference offset, wheels, shifts), wheel w at lead
    position i standing at the grid's point i + shift (its offset is the reference + shift steps, within tol [m]).

    The shipped cars' axle spacings are whole multiples of the position step, so a train has one class per
    residue of its car length (two at the default 0.02 m step), however many cars.
    """
    classes: list[tuple[float, list[int], list[int]]] = []
    for w, offset in enumerate(offsets):
        for reference, wheels, shifts in classes:
            k = round((offset - reference) / step)
            if abs(offset - reference - k * step) <= tol:
                wheels.append(w)
                shifts.append(k)
                break
        else:
            classes.append((float(offset), [w], [0]))
    return classes


NEAR_PEAK = 0.02  # elements next to a node within this fraction of the peak node's value are read between nodes


def static_reference(system: System, step: float) -> dict[str, np.ndarray | float]:
    """Deck deflection with the train standing at every position along its path (static wheel loads).

    Returns the envelope per deck node, and the worst value over the deck's deflection points and where
    it is (deck_points.py: the maximum over x of Eq. 10 may lie between nodes). The points between nodes
    are read only in the elements next to a node within NEAR_PEAK of the peak node: the field between two
    nodes exceeds the larger of them by far less (0.8 % in the worst dynamic case measured).
    """
    st = system.structure
    dofs = st.deck_w_dofs
    E = np.zeros((st.n_dof, len(dofs)))
    E[dofs[dofs >= 0], np.flatnonzero(dofs >= 0)] = 1.0
    lu = spla.splu(sp.csc_matrix(st.K))  # one factor for both sets of points
    envelope = deflection_envelopes(system, lu, E, step)
    points = deck_points(st)
    near = np.flatnonzero(envelope >= (1.0 - NEAR_PEAK) * envelope.max())
    elements = np.union1d(near[near > 0] - 1, near[near < len(envelope) - 1])  # element k joins nodes k, k + 1
    between = np.flatnonzero(np.isin(points.nodes[:, 0], elements) & (points.nodes[:, 0] != points.nodes[:, 1]))
    candidates = np.concatenate([points.node_point, between])
    values = envelope
    if len(between):
        E = np.zeros((st.n_dof + 1, len(between)))
        gd = points.global_dofs(st.node_dofs[st.deck_nodes])[between]
        np.add.at(E, (np.where(gd >= 0, gd, st.n_dof), np.arange(len(between))[:, None]), points.shape[between])
        values = np.concatenate([envelope, deflection_envelopes(system, lu, E[:-1], step)])
    best = int(np.argmax(values))
    return {"envelope": envelope, "max": float(values[best]), "x": float(points.x[candidates[best]])}


def deflection_envelopes(system: System, lu: spla.SuperLU, E: np.ndarray, step: float) -> np.ndarray:
    """Largest static deflection of each column of E (n_dof, n_cols: a unit load's nodal vector at a deck point)
    with the train standing at every position along its path, step apart (lu: the factor of K).

    By reciprocity the deflection at the point of column c under the train is sum_w P_w I_c(x_w), with the
    influence line I_c(x) = N(x) K^-1 e_c: one solve per column, then every wheel only over the
    positions where it stands within the influence lines' reach (they decay away from the bridge), so
    the cost grows with the train, not with the train squared. Wheels a whole number of steps apart stand
    on the same points: the influence lines are evaluated once on each class's grid (shared_grids) and each
    wheel adds its shifted slice (the points agree to a few ulps of the coordinates: results equal to
    round-off).
    """
    st, veh = system.structure, system.vehicle
    x_lead = np.arange(st.bridge_start, st.bridge_end + veh.length + step, step)
    n_cols = E.shape[1]
    Z = np.vstack([lu.solve(E), np.zeros((1, n_cols))])  # last row: constrained
    run_w = st.run_dofs[:, 0]
    reach = np.abs(Z[np.where(run_w >= 0, run_w, -1)]).max(axis=1)
    inside = np.flatnonzero(reach > INFLUENCE_TOL * reach.max())
    run_x = st.run_x
    x_lo = run_x[max(inside.min() - 1, 0)]
    x_hi = run_x[min(inside.max() + 1, len(run_x) - 1)]
    # each wheel's positions inside the reach: a contiguous run
    first = np.searchsorted(x_lead, x_lo - veh.wheel_offsets, side="left")
    counts = np.maximum(np.searchsorted(x_lead, x_hi - veh.wheel_offsets, side="right") - first, 0)
    W = np.zeros((len(x_lead), n_cols))  # (n_positions, n_cols)
    tol = SAME_POINT_ULPS * np.spacing(max(np.abs(run_x).max(), np.abs(veh.wheel_offsets).max(initial=0.0)))
    points_per_chunk = max(1, WORK_ENTRIES // max(n_cols, 1))
    for offset, wheels, shifts in shared_grids(veh.wheel_offsets, step, tol):
        runs = [(w, k) for w, k in zip(wheels, shifts, strict=True) if counts[w] > 0]
        if not runs:
            continue
        lo = min(first[w] + k for w, k in runs)
        hi = max(first[w] + k + counts[w] for w, k in runs)
        for start in range(lo, hi, points_per_chunk):  # a chunk of the grid at a time, however long the train
            stop = min(hi, start + points_per_chunk)
            lines = influence_at(system, Z, st.bridge_start + step * np.arange(start, stop) + offset)
            for w, k in runs:
                a, b = max(first[w] + k, start), min(first[w] + k + counts[w], stop)
                if a < b:
                    W[a - k:b - k] += lines[a - start:b - start] * veh.static_loads[w]
    return W.max(axis=0)
