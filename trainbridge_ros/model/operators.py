"""Constant per-run operators of each subsystem: factorised effective matrices and their products.

Nothing here grows faster than the structure's DOFs times a fixed window: the structure's one-step
inverse is kept only within `window` DOFs of each running-beam DOF (it decays below round-off there;
the window is found, not assumed), and the vehicle's effective matrix is a band of independent cars.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import core
from .deck_points import deck_points
from .integrator import Scheme, band_storage
from .structure import Structure
from .system import System
from .vehicle import Vehicle

WINDOW_TOL = 1e-18  # entries of a column of A^-1 below this fraction of its largest are dropped (round-off)
FIRST_WINDOW = 32  # DOFs; doubled until the columns have decayed below WINDOW_TOL inside it
CHUNK_COLUMNS = 64  # running-beam DOFs solved together when building the window


def csr_parts(A: sp.spmatrix | np.ndarray) -> core.Csr:
    """A in CSR form, explicit zeros dropped, int64 indices."""
    m = sp.csr_matrix(A)
    m.eliminate_zeros()
    return core.Csr(m.data, m.indices.astype(np.int64), m.indptr.astype(np.int64))


def shared_row_spans(A: sp.spmatrix, B: sp.spmatrix) -> core.RowSpanPair:
    """A and B row by row over the span of columns either has a nonzero in (zeros inside the span kept)."""
    a, b = sp.csr_matrix(A), sp.csr_matrix(B)
    pattern = sp.csr_matrix((abs(a) + abs(b)) != 0)
    n = pattern.shape[0]
    rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
    start, stop = np.full(n, n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    np.minimum.at(start, rows, pattern.indices)
    np.maximum.at(stop, rows, pattern.indices + 1)
    start = np.where(stop > 0, start, 0)
    length = stop - start
    width = int(length.max(initial=0))
    cols = np.minimum(start[:, None] + np.arange(width)[None, :], max(n - 1, 0))
    inside = np.arange(width)[None, :] < length[:, None]
    row_ids = np.broadcast_to(np.arange(n)[:, None], cols.shape)
    data_a = np.where(inside, np.asarray(a[row_ids.ravel(), cols.ravel()]).reshape(cols.shape), 0.0)
    data_b = np.where(inside, np.asarray(b[row_ids.ravel(), cols.ravel()]).reshape(cols.shape), 0.0)
    return core.RowSpanPair(np.ascontiguousarray(data_a), np.ascontiguousarray(data_b), start, length)


def row_layout(upper: np.ndarray) -> np.ndarray:
    """rows[j, m] = U[j, j + m] from scipy's upper band storage, zero past the end (core's row-layout solvers)."""
    w, n = upper.shape[0] - 1, upper.shape[1]
    rows = np.zeros((n, w + 1))
    for m in range(w + 1):
        rows[: n - m, m] = upper[w - m, m:]
    return np.ascontiguousarray(rows)


def row_widths(rows: np.ndarray) -> np.ndarray:
    """(n,) the last nonzero offset m of each row of a row-layout factor (0 for a diagonal row). Outside the
    envelope of A the banded Cholesky factor is exactly zero (no term reaches there), so this is its profile."""
    nonzero = rows[:, 1:] != 0.0
    last = rows.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    return np.where(nonzero.any(axis=1), last, 0).astype(np.int64)


def inverse_window(ab: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, int]:
    """Columns `cols` of A^-1 within `window` DOFs of their own index: (len(cols), 2 window + 1), window.

    ab is A in upper band storage. Each chunk of columns is solved on the principal block of A that
    reaches 2 window DOFs beyond it; the window is accepted when every column has decayed below
    WINDOW_TOL of its largest entry between window and 2 window DOFs away (so the block's cut-off, two
    decays further out, is below round-off too), otherwise doubled. Cost and memory grow with
    len(cols) * window, not with the structure squared.
    """
    w, n = ab.shape[0] - 1, ab.shape[1]
    window = min(FIRST_WINDOW, n)
    order = np.argsort(cols)
    while True:
        out = np.zeros((len(cols), 2 * window + 1))
        decayed = True
        for start in range(0, len(cols), CHUNK_COLUMNS):
            idx = order[start:start + CHUNK_COLUMNS]
            idx = idx[cols[idx] >= 0]
            if not idx.size:
                continue
            g = cols[idx]
            lo, hi = max(0, int(g.min()) - 2 * window), min(n, int(g.max()) + 2 * window + 1)
            block = ab[:, lo:hi].copy()
            for r in range(w):  # entries coupling to DOFs before lo are outside the block
                block[r, : w - r] = 0.0
            E = np.zeros((hi - lo, len(idx)))
            E[g - lo, np.arange(len(idx))] = 1.0
            X = sla.cho_solve_banded((sla.cholesky_banded(block), False), E)
            dist = np.abs(np.arange(lo, hi)[:, None] - g[None, :])
            scale = np.abs(X).max(axis=0)
            if np.any(np.where(dist > window, np.abs(X), 0.0).max(axis=0) > WINDOW_TOL * scale):
                decayed = False
                break
            rows = g[None, :] - window + np.arange(2 * window + 1)[:, None]  # (2 window + 1, len(idx))
            inside = (rows >= lo) & (rows < hi)
            vals = np.where(inside, X[np.clip(rows - lo, 0, hi - lo - 1), np.arange(len(idx))[None, :]], 0.0)
            out[idx] = vals.T
        if decayed:
            return out, window
        window = min(2 * window, n)  # at n nothing lies beyond the window: the loop ends


def check_element_spread(run_dofs: np.ndarray) -> None:
    """Raise ValueError unless every running-beam element's free DOFs lie within core.INVERSE_PAD of each other
    (the structure numbers its nodes along x, so at most one deck node comes between two rail nodes)."""
    dofs = np.concatenate([run_dofs[:-1], run_dofs[1:]], axis=1).astype(float)
    dofs[dofs < 0] = np.nan
    free = ~np.all(np.isnan(dofs), axis=1)
    spread = np.nanmax(dofs[free], axis=1) - np.nanmin(dofs[free], axis=1)
    if spread.size and spread.max() > core.INVERSE_PAD:
        raise ValueError(f"a running-beam element spans {int(spread.max())} DOFs; the step kernels allow "
                         f"{core.INVERSE_PAD} (core.INVERSE_PAD)")


class StructureOps:
    """Banded Cholesky of the structure's effective matrix, its inverse near the running beam, M/C/K."""

    def __init__(self, st: Structure, scheme: Scheme) -> None:
        self.st, self.scheme = st, scheme
        self.coeffs = scheme.coefficients()
        ab = band_storage(scheme.effective(st.M, st.C, st.K))
        self.upper = sla.cholesky_banded(ab, lower=False)
        self.dinv = 1.0 / self.upper[-1]
        # the factor as the core's step kernels take it: row layout unless the band is wider than the core keeps
        self.cb = row_layout(self.upper) if self.upper.shape[0] - 1 <= core.ROW_BAND_MAX else self.upper
        self.run_dofs = st.run_dofs.astype(np.int64)
        window_cols, self.window = inverse_window(ab, self.run_dofs.ravel())
        distinct_rows, row_of = np.unique(window_cols, axis=0, return_inverse=True)
        check_element_spread(self.run_dofs)
        pad = core.INVERSE_PAD
        deck_dofs = st.node_dofs[st.deck_nodes].astype(np.int64)
        self.deck_points = deck_points(st)
        self.operators = core.StructureOperators(
            factor=self.cb, factor_width=row_widths(self.cb) if self.cb is not self.upper else np.zeros(0, np.int64),
            dinv=self.dinv, mass_damping=shared_row_spans(st.M, st.C), stiffness=csr_parts(st.K),
            run_x=np.ascontiguousarray(st.run_x, dtype=float), run_dofs=self.run_dofs,
            interior_flexibility=np.ascontiguousarray(st.run_interior_flexibility, dtype=float),
            inverse_window=window_cols, inverse_rows=np.pad(distinct_rows, ((0, 0), (pad, pad))),
            inverse_row=row_of.reshape(-1).astype(np.int64), window=self.window,
            deck_w_dofs=st.deck_w_dofs.astype(np.int64), deck_dofs=deck_dofs,
            deck_point_dofs=self.deck_points.global_dofs(deck_dofs), deck_point_shape=self.deck_points.shape)

    def coupling_distance(self) -> float:
        """Largest wheel spacing [m] at which two wheels' elements can share a window entry."""
        st = self.st
        dof_x = np.empty(st.n_dof)
        valid = st.node_dofs >= 0
        dof_x[st.node_dofs[valid]] = np.broadcast_to(st.node_x[:, None], st.node_dofs.shape)[valid]
        reach = dof_x[np.minimum(np.arange(st.n_dof) + self.window, st.n_dof - 1)] - dof_x
        return float(reach.max() + 2 * np.diff(st.run_x).max())


class VehicleOps:
    """Inverse of the vehicle's effective matrix, car by car (exactly banded), and its sparse M/C/K."""

    def __init__(self, veh: Vehicle, scheme: Scheme) -> None:
        self.coeffs = scheme.coefficients()
        self.veh = veh
        self.wheel_dofs = veh.wheel_dofs.astype(np.int64)
        self.body_dofs = veh.body_dofs.astype(np.int64)
        self.inverse, self.inverse_band = block_inverse(scheme.effective(veh.M, veh.C, veh.K))
        # one-step flexibility at the wheels, (1 + alpha) S A_v^-1 S^T, dense (n_w, n_w); zero for a force
        wheel = self.wheel_dofs >= 0
        self.wheel_flexibility = np.zeros((veh.n_wheels, veh.n_wheels))
        wd, w = self.wheel_dofs[wheel], self.inverse_band
        offset = wd[None, :] - wd[:, None]
        near = np.abs(offset) <= w
        block = np.where(near, self.inverse[wd[:, None], np.clip(w + offset, 0, 2 * w)], 0.0)
        self.wheel_flexibility[np.ix_(wheel, wheel)] = (1.0 + self.coeffs.alpha) * block

    def operators(self, band: int) -> core.VehicleOperators:
        """The kernels' view, with the wheel flexibility in centred band storage of half-width `band`."""
        veh = self.veh
        return core.VehicleOperators(
            inverse=self.inverse, inverse_t=np.ascontiguousarray(self.inverse.T),
            inverse_band=self.inverse_band, mass=csr_parts(veh.M),
            damping=csr_parts(veh.C), stiffness=csr_parts(veh.K),
            gravity=np.ascontiguousarray(veh.f_gravity, dtype=float), wheel_dofs=self.wheel_dofs,
            body_dofs=self.body_dofs, flexibility=centred_band(self.wheel_flexibility, band))


def block_inverse(A: np.ndarray) -> tuple[np.ndarray, int]:
    """A^-1 in centred band storage (n, 2 w + 1) and w, inverted block by block (the connected groups of
    DOFs: independent cars), so it is exact, and as narrow as the widest block."""
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 1)), 0
    n_blocks, label = connected_components(sp.csr_matrix(A != 0), directed=False)
    blocks = [np.flatnonzero(label == b) for b in range(n_blocks)]
    w = max(int(b.max() - b.min()) for b in blocks)
    out = np.zeros((n, 2 * w + 1))
    for b in blocks:
        inv = np.linalg.inv(A[np.ix_(b, b)])
        out[b[:, None], w + b[None, :] - b[:, None]] = inv
    return out, w


def centred_band(A: np.ndarray, band: int) -> np.ndarray:
    """B[i, band + j - i] = A[i, j] for |i - j| <= band (zero outside the matrix)."""
    n = A.shape[0]
    B = np.zeros((n, 2 * band + 1))
    for k in range(-band, band + 1):
        i = np.arange(max(0, -k), min(n, n - k))
        B[i, band + k] = A[i, i + k]
    return B


def contact_band(wheel_x0: np.ndarray, distance: float, vehicle_flexibility: np.ndarray) -> int:
    """Half-bandwidth in wheel index of the contact coupling: wheels within `distance` of each other
    (through the structure) or coupled through a car."""
    n = len(wheel_x0)
    i, j = np.nonzero((np.abs(wheel_x0[:, None] - wheel_x0[None, :]) <= distance) | (vehicle_flexibility != 0.0))
    return int(np.abs(i - j).max()) if n else 0


def wheel_set(system: System, structure: StructureOps, vehicle: VehicleOps, tol: float) -> core.Wheels:
    """The kernels' view of the wheels and the contact law."""
    c = system.contact
    band = contact_band(system.wheel_x0, structure.coupling_distance(), vehicle.wheel_flexibility)
    return core.Wheels(x0=np.ascontiguousarray(system.wheel_x0, dtype=float), speed=float(system.speed), kind=c.kind,
                       coefficient=float(c.coefficient), tension=bool(c.allow_tension),
                       prescribed=np.ascontiguousarray(system.vehicle.static_loads, dtype=float),
                       irr_x=np.ascontiguousarray(system.irr_x, dtype=float),
                       irr_r=np.ascontiguousarray(system.irr_r, dtype=float), band=band, tol=float(tol))
