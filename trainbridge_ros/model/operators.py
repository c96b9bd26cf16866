"""Constant per-run operators of each subsystem: factorised effective matrices and their products."""

from __future__ import annotations

import hashlib

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from . import core
from .integrator import Scheme, banded_cholesky, banded_inverse_columns
from .structure import Structure
from .vehicle import Vehicle


def csr_parts(A: sp.spmatrix | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(data, indices, indptr) of a matrix in CSR form, explicit zeros dropped, int64 indices."""
    m = sp.csr_matrix(A)
    m.eliminate_zeros()
    return m.data, m.indices.astype(np.int64), m.indptr.astype(np.int64)


def shared_csr(A: sp.spmatrix, B: sp.spmatrix) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(data_A, data_B, indices, indptr) of A and B on the union of their sparsity patterns."""
    pattern = sp.csr_matrix((abs(sp.csr_matrix(A)) + abs(sp.csr_matrix(B))) != 0)
    pattern.sort_indices()
    rows, cols = np.repeat(np.arange(pattern.shape[0]), np.diff(pattern.indptr)), pattern.indices
    data_a = np.asarray(sp.csr_matrix(A)[rows, cols]).ravel()
    data_b = np.asarray(sp.csr_matrix(B)[rows, cols]).ravel()
    return data_a, data_b, pattern.indices.astype(np.int64), pattern.indptr.astype(np.int64)


def row_layout(upper: np.ndarray) -> np.ndarray:
    """rows[j, m] = U[j, j + m] from scipy's upper band storage, zero past the end (band_solve_fixed)."""
    w, n = upper.shape[0] - 1, upper.shape[1]
    rows = np.zeros((n, w + 1))
    for m in range(w + 1):
        rows[: n - m, m] = upper[w - m, m:]
    return np.ascontiguousarray(rows)


class StructureOps:
    """Banded Cholesky of the structure's effective matrix, its columns at the running-beam DOFs, M/C/K."""

    def __init__(self, st: Structure, scheme: Scheme) -> None:
        self.st, self.scheme = st, scheme
        self.coeffs = scheme.coefficients()
        self.upper = banded_cholesky(scheme.effective(st.M, st.C, st.K))
        self.dinv = 1.0 / self.upper[-1]
        # the factor as the core's step kernels take it: row layout when the band fits band_solve_fixed
        self.cb = row_layout(self.upper) if self.upper.shape[0] - 1 == core.BAND else self.upper
        self.mc_csr = shared_csr(st.M, st.C)
        self.k_csr = csr_parts(st.K)
        self.run_dofs = st.run_dofs.astype(np.int64)
        self.a_cols_t = banded_inverse_columns(self.upper, st.run_dofs.ravel())
        self.deck_w_dofs = st.deck_w_dofs.astype(np.int64)
        self.deck_dofs = st.node_dofs[st.deck_nodes].astype(np.int64)

    def fingerprint(self, n_steps: int) -> str:
        """Short hash of everything the impulse responses depend on: a vehicle side built from another
        scenario (or code) is detected instead of silently producing wrong contact forces."""
        h = hashlib.sha1()
        for arr in (self.st.M.data, self.st.C.data, self.st.K.data, self.st.run_x, self.coeffs,
                    np.array([n_steps], dtype=float)):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        return h.hexdigest()[:12]

    def impulse_responses(self, n_steps: int) -> np.ndarray:
        """Y[s, p, q]: running-beam DOF p, s steps after a unit force on running-beam DOF q (p, q local)."""
        st, c = self.st, self.coeffs
        c0, c1, c2, c3, c4, c5, alpha, gamma, dt = c
        ap = 1.0 + alpha
        cols = st.run_dofs.ravel()
        valid = cols >= 0
        E = np.zeros((st.n_dof, len(cols)))
        E[cols[valid], np.flatnonzero(valid)] = 1.0
        U, V, A = np.zeros_like(E), np.zeros_like(E), np.zeros_like(E)
        Y = np.zeros((n_steps, len(cols), len(cols)))
        M, C, K = st.M, st.C, st.K
        for s in range(n_steps):
            b = M @ (c0 * U + c2 * V + c3 * A) + C @ (ap * (c1 * U + c4 * V + c5 * A) + alpha * V) + alpha * (K @ U)
            if s == 0:
                b += ap * E
            elif s == 1:
                b -= alpha * E
            U_new = sla.cho_solve_banded((self.upper, False), b)
            A_new = c0 * (U_new - U) - c2 * V - c3 * A
            V = V + dt * ((1 - gamma) * A + gamma * A_new)
            U, A = U_new, A_new
            Y[s][np.ix_(valid, valid)] = U[cols[valid]][:, valid]
        return Y


class VehicleOps:
    """Inverse of the vehicle's effective matrix and its sparse M/C/K."""

    def __init__(self, veh: Vehicle, scheme: Scheme) -> None:
        self.coeffs = scheme.coefficients()
        self.av_inv = np.linalg.inv(scheme.effective(veh.M, veh.C, veh.K)) if veh.n_dof else np.zeros((0, 0))
        self.vcsr = tuple(csr_parts(A) for A in (veh.M, veh.C, veh.K))
        self.wheel_dofs = veh.wheel_dofs.astype(np.int64)
        self.body_dofs = veh.body_dofs.astype(np.int64)
