"""Implicit time-stepping constants (Newmark average acceleration / HHT-alpha) and banded factors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp


@dataclass(frozen=True)
class Scheme:
    """HHT-alpha constants; alpha = 0 is Newmark average acceleration (trapezoidal rule)."""

    dt: float
    alpha: float = 0.0

    @property
    def gamma(self) -> float:
        return 0.5 - self.alpha

    @property
    def beta(self) -> float:
        return 0.25 * (1.0 - self.alpha) ** 2

    def coefficients(self) -> np.ndarray:
        """[c0..c5, alpha, gamma, dt]: a1 = c0 du - c2 v - c3 a, v1 = c1 du - c4 v - c5 a."""
        b, g, h = self.beta, self.gamma, self.dt
        return np.array([1 / (b * h * h), g / (b * h), 1 / (b * h), 1 / (2 * b) - 1, g / b - 1,
                         h * (g / (2 * b) - 1), self.alpha, g, h])

    def effective(self, M: sp.spmatrix | np.ndarray, C: sp.spmatrix | np.ndarray,
                  K: sp.spmatrix | np.ndarray) -> sp.spmatrix | np.ndarray:
        """Effective matrix A = c0 M + (1+alpha) c1 C + (1+alpha) K of the displacement update."""
        c = self.coefficients()
        return c[0] * M + (1 + self.alpha) * (c[1] * C + K)


def banded_cholesky(A: sp.spmatrix) -> np.ndarray:
    """Upper banded Cholesky factor of an SPD sparse matrix (scipy 'cholesky_banded' layout)."""
    A = sp.csr_matrix(A)
    coo = A.tocoo()
    bw = int(np.max(np.abs(coo.row - coo.col))) if coo.nnz else 0
    n = A.shape[0]
    ab = np.zeros((bw + 1, n))
    upper = coo.col >= coo.row
    ab[bw + coo.row[upper] - coo.col[upper], coo.col[upper]] = coo.data[upper]
    return sla.cholesky_banded(ab, lower=False)


def banded_inverse_columns(cb: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Columns `cols` of A^-1 as rows of a (len(cols), n) array (contiguous); zero where cols < 0."""
    n = cb.shape[1]
    valid = cols >= 0
    E = np.zeros((n, len(cols)))
    E[cols[valid], np.flatnonzero(valid)] = 1.0
    return np.ascontiguousarray(sla.cho_solve_banded((cb, False), E).T)
