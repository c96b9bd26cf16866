"""The compiled inner loop: one implicit step of the coupled structure–vehicle–contact system.

Every step: a linear predictor of both subsystems (one banded solve each), the contact forces from
Newton's method on the wheels' penetrations using the structure's and the vehicle's exact one-step
flexibilities, then the correction with those forces (one banded solve each). Wheels interact only
through nearby rail and deck (the structure's one-step inverse decays within a few metres, and the
cars are not coupled), so the contact coupling is a band in the wheel index and the cost per step is
proportional to structure DOFs + wheels. numba compiles it because per-step interpreter overhead, not
arithmetic, would otherwise dominate.

Arrays travel in the module-level named tuples below (numba compiles them as typed tuples), so two
same-shaped arrays cannot be swapped by position.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from .contact import ContactKind

# --- constants and types -------------------------------------------------------------------------------

MAX_NEWTON = 40
BAND = 5  # half-bandwidth of the track+deck matrices as assembled (Rayleigh damping); see band_solve_fixed
# widest half-bandwidth kept in row layout (band_solve_rows); wider factors (modal deck damping couples every
# deck DOF) keep scipy's upper layout. Also the zero padding the structure's work vectors carry.
ROW_BAND_MAX = 24
# zero entries either side of each distinct row of the structure's inverse window: one element's DOFs lie within
# this many of each other, so structure_correct can read a wheel's four rows over one common span
INVERSE_PAD = 8


class Coefficients(NamedTuple):
    """Newmark / HHT-alpha constants: a1 = c0 du - c2 v - c3 a, v1 = c1 du - c4 v - c5 a."""

    c0: float
    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    alpha: float
    gamma: float
    dt: float


class Csr(NamedTuple):
    """A sparse matrix in CSR form."""

    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray


class RowSpanPair(NamedTuple):
    """Two sparse matrices (mass, damping) stored row by row over one span of columns: row i holds columns
    start[i] .. start[i] + length[i] - 1, densely (a band of varying width: no column indices to gather)."""

    data_a: np.ndarray  # (n, max length)
    data_b: np.ndarray
    start: np.ndarray  # (n,)
    length: np.ndarray  # (n,)


class StructureOperators(NamedTuple):
    """Constant operators of the track + deck structure.

    factor: Cholesky factor of the effective matrix A, row layout (n, w + 1) for band_solve_fixed (w = BAND)
    or band_solve_rows (w <= ROW_BAND_MAX), else scipy's upper band layout for band_solve;
    inverse_window[r, o] = A^-1[g_r - window + o, g_r] for the running-beam local DOF r at global DOF g_r
    (entries beyond `window` DOFs are below round-off).
    """

    factor: np.ndarray
    factor_width: np.ndarray  # (n,) last nonzero m of each row of a row-layout factor (band_solve_rows)
    dinv: np.ndarray
    mass_damping: RowSpanPair
    stiffness: Csr
    run_x: np.ndarray
    run_dofs: np.ndarray  # (n_run, 2) global DOF of (w, theta), -1 if constrained
    interior_flexibility: np.ndarray  # (n_run - 1,) l^3 / (3 EI) of each running-beam element [m/N], 0: off
    inverse_window: np.ndarray  # (2 n_run, 2 window + 1)
    # the distinct rows of inverse_window (the open track repeats bay after bay: most rows are equal bit for bit)
    # and the one of each running-beam local DOF; the step kernels read these, so the rows the wheels use stay
    # in cache
    inverse_rows: np.ndarray  # (n_distinct, INVERSE_PAD + 2 window + 1 + INVERSE_PAD), zero padded
    inverse_row: np.ndarray  # (2 n_run,) inverse_window[r] == inverse_rows[inverse_row[r], INVERSE_PAD:-INVERSE_PAD]
    window: int
    deck_w_dofs: np.ndarray  # (n_deck,) recorded deflection DOFs
    deck_dofs: np.ndarray  # (n_deck, 2) (w, theta) DOFs published by the bridge partition
    deck_point_dofs: np.ndarray  # (n_points, 4) (w_a, theta_a, w_b, theta_b) DOFs of each deflection point, -1 fixed
    deck_point_shape: np.ndarray  # (n_points, 4) their Hermite values (deck_points.py)


class VehicleOperators(NamedTuple):
    """Constant operators of the train: A_v^-1, exactly banded (the cars are independent blocks), and M/C/K.

    inverse[r, inverse_band + k - r] = A_v^-1[r, k]; flexibility[i, band + j - i] = (1 + alpha)
    (S A_v^-1 S^T)[i, j]: wheel i per newton at wheel j.
    """

    inverse: np.ndarray  # (n_v, 2 inverse_band + 1)
    inverse_t: np.ndarray  # (2 inverse_band + 1, n_v) its transpose, contiguous over the rows (vehicle_predict)
    inverse_band: int
    mass: Csr
    damping: Csr
    stiffness: Csr
    gravity: np.ndarray
    wheel_dofs: np.ndarray  # vehicle DOF under each contact, -1 for a prescribed force
    body_dofs: np.ndarray
    flexibility: np.ndarray  # (n_w, 2 band + 1)


class Wheels(NamedTuple):
    """Where the wheels are and how they touch the rail."""

    x0: np.ndarray  # positions at t = 0 [m]
    speed: float  # [m/s]
    kind: ContactKind
    coefficient: float  # C_H [N/m^1.5] or k [N/m]
    tension: bool
    prescribed: np.ndarray  # forces of a PRESCRIBED contact [N]
    irr_x: np.ndarray
    irr_r: np.ndarray
    band: int  # half-bandwidth, in wheels, of the contact coupling
    tol: float  # Newton force residual [N]


class StructureState(NamedTuple):
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


class VehicleState(NamedTuple):
    z: np.ndarray
    zd: np.ndarray
    zdd: np.ndarray
    P: np.ndarray  # contact forces of the last step
    p_older: np.ndarray  # those of the step before


class ContactWork(NamedTuple):
    """Work arrays of the contact Newton iteration."""

    J: np.ndarray  # (n_w, 2 band + 1) Newton matrix, factorised in place
    R: np.ndarray  # residual, then the Newton update
    delta: np.ndarray  # (n_w,) penetrations
    slope: np.ndarray  # (n_w,) dP/d(delta) of each wheel
    QT: np.ndarray  # (2 band + 1, n_w) QT[band + m, i] = Q[i, band + m]: contiguous over the wheels


class PairBlocks(NamedTuple):
    """The structure's inverse at the element DOFs of every wheel pair in the contact band, gathered when either
    wheel enters a new element and reused while both stay (a wheel crosses an element in about a hundred steps):
    the gathers from the inverse window are then rare, and the per-step product reads 128 bytes per pair."""

    G: np.ndarray  # (n_w, 4, 4, band + 1) G[i, p, q, j - i] = A^-1[g_ip, g_jq], 0 beyond the window or constrained
    element: np.ndarray  # (n_w,) loc[i, 4] (twice the element index) when wheel i's blocks were gathered, -1: none
    moved: np.ndarray  # (n_w,) work: wheel i has entered another element since
    gij: np.ndarray  # (band + 1,) work: the sums of one wheel's pairs
    shape_t: np.ndarray  # (4, n_w) work: the shape values, transposed (contiguous over the wheels)


class StepWork(NamedTuple):
    """Work arrays of the drivers, allocated once per call by step_work."""

    loc_old: np.ndarray  # (n_w, 8) element DOFs of every wheel at the last step (see locate)
    shp_old: np.ndarray  # (n_w, 4) its shape values
    loc: np.ndarray  # the same at this step
    shp: np.ndarray
    flex: np.ndarray  # (n_w,) element-interior flexibility under every wheel at this step [m/N]
    Q: np.ndarray  # (n_w, 2 band + 1) one-step flexibility at the wheels
    blocks: PairBlocks  # the inverse entries Q is built from (structure_flexibility)
    contact: ContactWork
    d: np.ndarray  # (n_w,) gaps
    r: np.ndarray  # (n_w,) rail under the wheels
    work: np.ndarray  # (3, n) structure predictor terms
    vwork: np.ndarray  # (4, n_v) vehicle predictor terms
    u_lin: np.ndarray  # (n + ROW_BAND_MAX,) structure displacement (padded for the row-layout solvers)
    z_lin: np.ndarray  # (n_v,) vehicle displacement


class Record(NamedTuple):
    """Output rows of the monolithic driver, one every `every` steps."""

    t: np.ndarray
    deck: np.ndarray
    deck_acc: np.ndarray
    p: np.ndarray
    rail: np.ndarray
    body_acc: np.ndarray
    every: int


class Extremes(NamedTuple):
    """Running extremes over every step, so the metrics need no stored (or only a decimated) history."""

    deck_max: np.ndarray  # (n_points,) largest deflection at each deck deflection point [m] (deck_points.py)
    deck_acc_max: np.ndarray  # (n_deck,) largest |acceleration| of each deck node [m/s^2]
    body_acc_max: np.ndarray  # (n_bodies,) largest |acceleration| of each car body [m/s^2]
    wheel_hi: np.ndarray  # (n_w,) largest load while the wheel is within the window [N], -inf if never
    wheel_lo: np.ndarray  # (n_w,) smallest load while within the window [N], +inf if never
    window: np.ndarray  # (2,) x range [m] of the wheel-load window
    deck_rot_max: np.ndarray  # (n_deck,) largest |rotation| of each deck node [rad] (end rotation, EN 1990 A2)


# --- linear algebra ------------------------------------------------------------------------------------


@nb.njit(cache=True)
def band_solve(cb: np.ndarray, dinv: np.ndarray, y: np.ndarray) -> None:
    """Solve U^T U x = y in place; U in upper band storage, dinv = 1 / diag(U).

    Column-oriented (axpy) sweeps keep the dependent chain to one multiply-add per row. y may be longer
    than the matrix (padding); only its first n entries take part.
    """
    n = cb.shape[1]
    w = cb.shape[0] - 1
    for j in range(n):
        yj = y[j] * dinv[j]
        y[j] = yj
        for k in range(j + 1, min(n, j + w + 1)):
            y[k] -= cb[w + j - k, k] * yj
    for j in range(n - 1, -1, -1):
        yj = y[j] * dinv[j]
        y[j] = yj
        for k in range(max(0, j - w), j):
            y[k] -= cb[w + k - j, j] * yj


@nb.njit(cache=True)
def band_solve_fixed(rows: np.ndarray, dinv: np.ndarray, y: np.ndarray) -> None:
    """band_solve for half-bandwidth BAND = 5, the entries still to come carried in registers.

    rows[j, m] = U[j, j + m] (m = 0..BAND), zero past the end; y has BAND zero entries after the n unknowns.
    Each y is updated in the same order as in band_solve; keeping the next five in locals instead of y takes
    the store-to-load round trip off the chain from one row to the next (about 1.3x).
    """
    n = dinv.size
    t1, t2, t3, t4, t5 = y[0], y[1], y[2], y[3], y[4]  # y[j .. j + 4] with every update of rows before j
    for j in range(n):
        yj = t1 * dinv[j]
        y[j] = yj
        r = rows[j]
        t1 = t2 - r[1] * yj
        t2 = t3 - r[2] * yj
        t3 = t4 - r[3] * yj
        t4 = t5 - r[4] * yj
        t5 = y[j + 5] - r[5] * yj
    x1, x2, x3, x4, x5 = 0.0, 0.0, 0.0, 0.0, 0.0  # x[j + 1 .. j + 5], zero past the end
    for j in range(n - 1, -1, -1):
        r = rows[j]
        s = y[j] - r[5] * x5
        s -= r[4] * x4
        s -= r[3] * x3
        s -= r[2] * x2
        s -= r[1] * x1  # the term of x[j + 1], just computed, last: a short dependent chain
        xj = s * dinv[j]
        y[j] = xj
        x1, x2, x3, x4, x5 = xj, x1, x2, x3, x4


@nb.njit(cache=True)
def band_solve_rows(rows: np.ndarray, width: np.ndarray, dinv: np.ndarray, y: np.ndarray) -> None:
    """band_solve in row layout rows[j, m] = U[j, j + m], row j nonzero up to m = width[j] only.

    The band is wide only where the deck runs beside the rail (deck DOFs interleave with the rail's); the
    track off the bridge has half-bandwidth 3, so per-row widths halve the work of the shipped mesh against
    one width for all (w = 11). y has max(width) zero entries after the n unknowns.
    """
    for j in range(dinv.size):
        yj = y[j] * dinv[j]
        y[j] = yj
        row, below = rows[j], y[j + 1:j + width[j] + 1]
        for m in range(width[j]):
            below[m] -= row[m + 1] * yj
    for j in range(dinv.size - 1, -1, -1):
        row, below = rows[j], y[j + 1:j + width[j] + 1]
        s = 0.0
        for m in range(width[j]):
            s += row[m + 1] * below[m]
        y[j] = (y[j] - s) * dinv[j]


@nb.njit(cache=True)
def structure_solve(ops: StructureOperators, y: np.ndarray) -> None:
    """A^-1 y in place with whichever layout the factor has (y padded with ROW_BAND_MAX trailing zeros)."""
    factor, dinv = ops.factor, ops.dinv
    # row layout (n, w + 1) with w <= ROW_BAND_MAX; scipy's upper layout (w + 1, n) is only kept for wider w
    if factor.shape[0] == dinv.size and factor.shape[1] == BAND + 1:
        band_solve_fixed(factor, dinv, y)
    elif factor.shape[0] == dinv.size and factor.shape[1] <= ROW_BAND_MAX + 1:
        band_solve_rows(factor, ops.factor_width, dinv, y)
    else:
        band_solve(factor, dinv, y)


@nb.njit(cache=True)
def csr_matvec_add(m: Csr, x: np.ndarray, y: np.ndarray) -> None:
    """y += A x."""
    data, indices, indptr = m.data, m.indices, m.indptr
    for i in range(indptr.size - 1):
        s = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            s += data[p] * x[indices[p]]
        y[i] += s


@nb.njit(cache=True)
def span_matvec2_add(m: RowSpanPair, x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """out += A x + B y for the two matrices of a RowSpanPair (contiguous reads: about 1.6x CSR here)."""
    for i in range(m.start.size):
        lo, hi = m.start[i], m.start[i] + m.length[i]
        a, b, xs, ys = m.data_a[i], m.data_b[i], x[lo:hi], y[lo:hi]
        s = 0.0
        for k in range(hi - lo):
            s += a[k] * xs[k] + b[k] * ys[k]
        out[i] += s


@nb.njit(cache=True)
def band_lu_solve(J: np.ndarray, band: int, x: np.ndarray) -> None:
    """Solve J x = b in place (x holds b) for J in centred band storage J[i, band + j - i] (destroyed).

    LU without pivoting: for the contact Newton matrix J = I + D Q (D >= 0 diagonal, Q symmetric positive
    semi-definite) the leading minors are those of the SPD I + D^1/2 Q D^1/2, so every pivot is >= 1.
    """
    n = x.size
    pivot_row = np.empty(band)  # J[k, k + 1 .. top - 1], copied: the row updates then read another array
    for k in range(n):
        piv = 1.0 / J[k, band]
        top = min(n, k + band + 1)
        width = top - k - 1
        for m in range(width):
            pivot_row[m] = J[k, band + 1 + m]
        for i in range(k + 1, top):
            factor = J[i, band + k - i] * piv
            if factor != 0.0:
                base = band + k + 1 - i
                for m in range(width):
                    J[i, base + m] -= factor * pivot_row[m]
                x[i] -= factor * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, min(n, k + band + 1)):
            s -= J[k, band + j - k] * x[j]
        x[k] = s / J[k, band]


# --- geometry ------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def locate(run_x: np.ndarray, run_dofs: np.ndarray, x: float, dofs: np.ndarray, shape: np.ndarray) -> None:
    """Global DOFs (dofs[0:4]), running-beam local DOFs (dofs[4:8]) and Hermite values (4) of the point x
    (clamped to the beam): element e with run_x[e] < x <= run_x[e + 1].

    dofs[4] = 2 e from the last call is the starting guess (a wheel moves less than an element per
    step); -1 there means none, and a binary search is made.
    """
    n = run_x.size
    if 0 <= dofs[4] <= 2 * (n - 2):
        e = dofs[4] // 2
        while e < n - 2 and run_x[e + 1] < x:
            e += 1
        while e > 0 and run_x[e] >= x:
            e -= 1
    else:
        e = min(max(np.searchsorted(run_x, x) - 1, 0), n - 2)
    length = run_x[e + 1] - run_x[e]
    xi = min(max((x - run_x[e]) / length, 0.0), 1.0)
    shape[0] = 1 - 3 * xi**2 + 2 * xi**3
    shape[1] = length * (xi - 2 * xi**2 + xi**3)
    shape[2] = 3 * xi**2 - 2 * xi**3
    shape[3] = length * (-(xi**2) + xi**3)
    dofs[0] = run_dofs[e, 0]
    dofs[1] = run_dofs[e, 1]
    dofs[2] = run_dofs[e + 1, 0]
    dofs[3] = run_dofs[e + 1, 1]
    dofs[4] = 2 * e
    dofs[5] = 2 * e + 1
    dofs[6] = 2 * e + 2
    dofs[7] = 2 * e + 3


@nb.njit(cache=True)
def wheel_shapes(ops: StructureOperators, wheel_x0: np.ndarray, travel: float, loc: np.ndarray,
                 shp: np.ndarray) -> None:
    """Element DOFs and shape values of every wheel after the train has moved `travel` metres."""
    for i in range(wheel_x0.size):
        locate(ops.run_x, ops.run_dofs, wheel_x0[i] + travel, loc[i], shp[i])


@nb.njit(cache=True)
def interior_flexibilities(ops: StructureOperators, wheel_x0: np.ndarray, travel: float, loc: np.ndarray,
                           out: np.ndarray) -> None:
    """out_i = l^3 (xi (1 - xi))^3 / (3 EI) [m/N]: the deflection under a unit load at xi of its element with
    both nodes clamped, P a^3 b^3 / (3 EI l^3). Hermite elements give exact nodal values under a point load
    but miss this part between the nodes; adding it makes the static deflection under the wheel exact."""
    run_x, flex = ops.run_x, ops.interior_flexibility
    for i in range(out.size):
        e = loc[i, 4] // 2
        xi = min(max((wheel_x0[i] + travel - run_x[e]) / (run_x[e + 1] - run_x[e]), 0.0), 1.0)
        out[i] = flex[e] * (xi * (1.0 - xi)) ** 3


@nb.njit(cache=True)
def point_values(loc: np.ndarray, shp: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """Running-beam deflection under every wheel: out_i = N_i u."""
    for i in range(out.size):
        r = 0.0
        for q in range(4):
            g = loc[i, q]
            if g >= 0:
                r += shp[i, q] * u[g]
        out[i] = r


@nb.njit(cache=True)
def add_interior(flex: np.ndarray, P: np.ndarray, out: np.ndarray) -> None:
    """out_i += flex_i P_i: the element-interior deflection under every loaded wheel."""
    for i in range(out.size):
        out[i] += flex[i] * P[i]


@nb.njit(cache=True)
def interp_at(xp: np.ndarray, fp: np.ndarray, x: float) -> float:
    """np.interp for one point (linear, held at the ends) without numba's array-generic overhead."""
    if x <= xp[0]:
        return fp[0]
    if x >= xp[-1]:
        return fp[-1]
    j = np.searchsorted(xp, x, side="right") - 1
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]


@nb.njit(cache=True)
def wheel_gaps(z_lin: np.ndarray, wheel_dofs: np.ndarray, irr_x: np.ndarray, irr_r: np.ndarray,
               wheel_x0: np.ndarray, travel: float, d: np.ndarray) -> None:
    """d_i = predicted wheel displacement minus irregularity (the rail part is subtracted by the caller)."""
    for i in range(d.size):
        zw = z_lin[wheel_dofs[i]] if wheel_dofs[i] >= 0 else 0.0
        d[i] = zw - interp_at(irr_x, irr_r, wheel_x0[i] + travel)


# --- contact -------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def contact_force(kind: ContactKind, coef: float, tension: bool, delta: float) -> tuple[float, float]:
    """Force and its derivative w.r.t. penetration: P = C_H delta^1.5 (Hertz) or k delta (linear)."""
    if kind == ContactKind.HERTZ:
        if delta <= 0.0:
            return 0.0, 0.0
        r = np.sqrt(delta)
        return coef * delta * r, 1.5 * coef * r
    if delta <= 0.0 and not tension:
        return 0.0, 0.0
    return coef * delta, coef


@nb.njit(cache=True)
def solve_contact(wheels: Wheels, d: np.ndarray, Q: np.ndarray, P: np.ndarray, w: ContactWork) -> int:
    """Newton on P = f(d - Q P) until the force residual < tol [N]; P holds the guess and the answer.

    Q (symmetric, positive semi-definite) and the Newton matrix J = I + diag(f') Q are in centred band
    storage. Returns the number of updates (-1: not converged).
    """
    nw, b = d.size, wheels.band
    kind, coef, tension, tol = wheels.kind, wheels.coefficient, wheels.tension, wheels.tol
    J, R, delta, slope, QT = w.J, w.R, w.delta, w.slope, w.QT
    for i in range(nw):
        for k in range(2 * b + 1):
            QT[k, i] = Q[i, k]
    for it in range(MAX_NEWTON):
        # delta = d - Q P, each wheel's terms subtracted in the order of j; the offsets j - i outermost, so
        # the wheels' sums are independent chains over contiguous rows of QT
        delta[:] = d
        for m in range(-b, b + 1):
            q = QT[b + m]
            for i in range(max(0, -m), min(nw, nw - m)):
                delta[i] -= q[i] * P[i + m]
        res = 0.0
        for i in range(nw):
            f, slope[i] = contact_force(kind, coef, tension, delta[i])
            R[i] = P[i] - f
            res = max(res, abs(R[i]))
        if res < tol:  # force residual [N] small enough: the last update converged
            return it
        for i in range(nw):  # whole rows: the entries beyond the matrix's corners are never read
            row, q_row, f = J[i], Q[i], slope[i]
            for k in range(2 * b + 1):
                row[k] = f * q_row[k]
            row[b] += 1.0
        band_lu_solve(J, b, R)
        for i in range(nw):
            P[i] -= R[i]
    return -1


@nb.njit(cache=True)
def contact_step(wheels: Wheels, d: np.ndarray, Q: np.ndarray, P: np.ndarray, p_older: np.ndarray,
                 w: ContactWork) -> bool:
    """New contact forces in P (holding the last ones on entry); p_older holds the ones before them."""
    if wheels.kind == ContactKind.PRESCRIBED:
        P[:] = wheels.prescribed
        return True
    for i in range(P.size):  # initial guess: linear extrapolation of the last two steps
        last = P[i]
        P[i] = max(2.0 * P[i] - p_older[i], 0.0)
        p_older[i] = last
    return solve_contact(wheels, d, Q, P, w) >= 0


@nb.njit(cache=True)
def contact_work(n_wheels: int, band: int) -> ContactWork:
    """Work arrays of solve_contact."""
    return ContactWork(np.zeros((n_wheels, 2 * band + 1)), np.empty(n_wheels), np.empty(n_wheels),
                       np.empty(n_wheels), np.zeros((2 * band + 1, n_wheels)))


# --- structure step ------------------------------------------------------------------------------------


@nb.njit(cache=True)
def structure_predict(c: Coefficients, ops: StructureOperators, s: StructureState, loc_old: np.ndarray,
                      shp_old: np.ndarray, p_old: np.ndarray, work: np.ndarray, u_lin: np.ndarray) -> None:
    """u_lin = A^-1 b: the next displacement if the new contact forces were zero (ROW_BAND_MAX trailing zeros)."""
    c0, c1, c2, c3, c4, c5, alpha = c.c0, c.c1, c.c2, c.c3, c.c4, c.c5, c.alpha
    ap = 1.0 + alpha
    u, v, a = s.u, s.v, s.a
    n = u.size
    ws, wc, wk = work[0], work[1], work[2]
    for k in range(n):
        ws[k] = c0 * u[k] + c2 * v[k] + c3 * a[k]
        wc[k] = ap * (c1 * u[k] + c4 * v[k] + c5 * a[k]) + alpha * v[k]
        u_lin[k] = 0.0
    span_matvec2_add(ops.mass_damping, ws, wc, u_lin)
    if alpha != 0.0:
        for k in range(n):
            wk[k] = alpha * u[k]
        csr_matvec_add(ops.stiffness, wk, u_lin)
        for i in range(p_old.size):
            for q in range(4):
                g = loc_old[i, q]
                if g >= 0:
                    u_lin[g] -= alpha * shp_old[i, q] * p_old[i]
    structure_solve(ops, u_lin)


@nb.njit(cache=True)
def gather_pair_block(ops: StructureOperators, loc: np.ndarray, i: int, j: int, G: np.ndarray) -> None:
    """G[p, q, j - i] = A^-1[g_ip, g_jq] from the inverse window (0 where constrained or beyond the window)."""
    w, rows, row = ops.window, ops.inverse_rows, ops.inverse_row
    G[:, :, j - i] = 0.0
    # an element's four DOFs lie within 6 of its first entry (consecutive running-beam nodes have at most one
    # deck node between them; a constrained first DOF is -1): all pairs beyond the window
    if abs(loc[i, 0] - loc[j, 0]) > w + 16:
        return
    for p in range(4):
        gp = loc[i, p]
        if gp < 0:
            continue
        for q in range(4):
            gq = loc[j, q]
            if gq >= 0 and abs(gp - gq) <= w:
                G[p, q, j - i] = rows[row[loc[j, 4 + q]], INVERSE_PAD + gp - gq + w]


@nb.njit(cache=True)
def structure_flexibility(ops: StructureOperators, loc: np.ndarray, shp: np.ndarray, flex: np.ndarray, ap: float,
                          band: int, blocks: PairBlocks, Q: np.ndarray) -> None:
    """Q[i, band + j - i] = (1 + alpha) N_i A^-1 N_j^T + flex_i [i = j]: rail under wheel i per newton at
    wheel j, this step (flex: the element-interior part, see interior_flexibilities). The A^-1 blocks of the
    pairs whose wheels changed element are gathered anew (blocks.element -1: all)."""
    nw, element, moved, gij, shape_t = loc.shape[0], blocks.element, blocks.moved, blocks.gij, blocks.shape_t
    for i in range(nw):
        moved[i] = loc[i, 4] != element[i]
        element[i] = loc[i, 4]
        for q in range(4):
            shape_t[q, i] = shp[i, q]
    for i in range(nw):
        n_pairs = min(nw, i + band + 1) - i
        G = blocks.G[i]
        for m in range(n_pairs):
            if moved[i] or moved[i + m]:
                gather_pair_block(ops, loc, i, i + m, G)
            gij[m] = 0.0
        # the pairs of wheel i summed side by side (independent chains), each in the order p, q
        for p in range(4):
            for q in range(4):
                sp, g, sq = shp[i, p], G[p, q], shape_t[q, i:]
                for m in range(n_pairs):
                    gij[m] += sp * g[m] * sq[m]
        for m in range(n_pairs):
            Q[i, band + m] = ap * gij[m]
            Q[i + m, band - m] = ap * gij[m]
        Q[i, band] += flex[i]


@nb.njit(cache=True)
def wheel_column(ops: StructureOperators, loc: np.ndarray, i: int, q: int, g_lo: int, lo: int) -> np.ndarray:
    """A^-1 e_g for DOF q of wheel i's element, g = loc[i, q], as a view from global entry lo (zero padding
    beyond the window; a constrained DOF's row is zero throughout, so it is placed at g_lo, the element's first
    free DOF: it adds nothing wherever it stands)."""
    g = loc[i, q] if loc[i, q] >= 0 else g_lo
    return ops.inverse_rows[ops.inverse_row[loc[i, 4 + q]], INVERSE_PAD + ops.window - g + lo:]


@nb.njit(cache=True)
def structure_correct(c: Coefficients, ops: StructureOperators, loc: np.ndarray, shp: np.ndarray, P: np.ndarray,
                      u_lin: np.ndarray, s: StructureState) -> None:
    """Add the response to the contact forces, A^-1 (1 + alpha) N^T P from the inverse window (entries
    beyond it are below round-off), and update u, v, a.

    A wheel's four DOF columns are added in one pass over the span they cover together (the zero padding of
    the rows stands in where a column's window ends), each entry summing them in DOF order.
    """
    c0, c2, c3, gamma, dt = c.c0, c.c2, c.c3, c.gamma, c.dt
    ap = 1.0 + c.alpha
    u, v, a = s.u, s.v, s.a
    n, w = u.size, ops.window
    for i in range(P.size):
        g_lo, g_hi = n, -1
        for q in range(4):
            if loc[i, q] >= 0:
                g_lo, g_hi = min(g_lo, loc[i, q]), max(g_hi, loc[i, q])
        if g_hi < 0:
            continue
        lo, hi = max(0, g_lo - w), min(n, g_hi + w + 1)
        f0, f1, f2, f3 = (ap * shp[i, 0] * P[i], ap * shp[i, 1] * P[i], ap * shp[i, 2] * P[i],
                          ap * shp[i, 3] * P[i])
        # views from entry lo of each column: zero base indices, so LLVM vectorises the loop
        s0, s1 = wheel_column(ops, loc, i, 0, g_lo, lo), wheel_column(ops, loc, i, 1, g_lo, lo)
        s2, s3 = wheel_column(ops, loc, i, 2, g_lo, lo), wheel_column(ops, loc, i, 3, g_lo, lo)
        dst = u_lin[lo:hi]
        for o in range(hi - lo):
            dst[o] = dst[o] + f0 * s0[o] + f1 * s1[o] + f2 * s2[o] + f3 * s3[o]
    for k in range(n):
        a_new = c0 * (u_lin[k] - u[k]) - c2 * v[k] - c3 * a[k]
        v[k] += dt * ((1 - gamma) * a[k] + gamma * a_new)
        u[k] = u_lin[k]
        a[k] = a_new


# --- vehicle step --------------------------------------------------------------------------------------


@nb.njit(cache=True)
def vehicle_predict(c: Coefficients, ops: VehicleOperators, s: VehicleState, work: np.ndarray,
                    z_lin: np.ndarray) -> None:
    """z_lin = A_v^-1 b_v: the vehicle's next displacement if the new contact forces were zero."""
    c0, c1, c2, c3, c4, c5, alpha = c.c0, c.c1, c.c2, c.c3, c.c4, c.c5, c.alpha
    ap = 1.0 + alpha
    z, zd, zdd = s.z, s.zd, s.zdd
    nv, w = z.size, ops.inverse_band
    zs, zc, zk, bv = work[0], work[1], work[2], work[3]
    for k in range(nv):
        zs[k] = c0 * z[k] + c2 * zd[k] + c3 * zdd[k]
        zc[k] = ap * (c1 * z[k] + c4 * zd[k] + c5 * zdd[k]) + alpha * zd[k]
        bv[k] = ops.gravity[k]
    csr_matvec_add(ops.mass, zs, bv)
    csr_matvec_add(ops.damping, zc, bv)
    if c.alpha != 0.0:
        for k in range(nv):
            zk[k] = c.alpha * s.z[k]
        csr_matvec_add(ops.stiffness, zk, bv)
        for i in range(ops.wheel_dofs.size):
            bv[ops.wheel_dofs[i]] += c.alpha * s.P[i]
    # z_lin[r] = sum over k of inverse[r, w + k - r] bv[k], in the order of k; the offsets k - r outermost, so the
    # rows' sums are independent chains
    z_lin[:] = 0.0
    for m in range(-w, w + 1):
        diagonal = ops.inverse_t[w + m]
        for r in range(max(0, -m), min(nv, nv - m)):
            z_lin[r] += diagonal[r] * bv[r + m]


@nb.njit(cache=True)
def add_vehicle_flexibility(ops: VehicleOperators, band: int, Q: np.ndarray) -> None:
    """Q += the vehicle's one-step flexibility at the wheels (both in centred band storage)."""
    for i in range(Q.shape[0]):
        for k in range(2 * band + 1):
            Q[i, k] += ops.flexibility[i, k]


@nb.njit(cache=True)
def vehicle_correct(c: Coefficients, ops: VehicleOperators, z_lin: np.ndarray, s: VehicleState) -> None:
    """Subtract A_v^-1 (1 + alpha) S^T P (the wheel rows of the symmetric inverse) and update z, z', z''."""
    c0, c2, c3, gamma, dt = c.c0, c.c2, c.c3, c.gamma, c.dt
    ap = 1.0 + c.alpha
    z, zd, zdd, P, inv, wheel_dofs = s.z, s.zd, s.zdd, s.P, ops.inverse, ops.wheel_dofs
    nv, w = z.size, ops.inverse_band
    for i in range(wheel_dofs.size):
        g = wheel_dofs[i]
        f = ap * P[i]
        for r in range(max(0, g - w), min(nv, g + w + 1)):
            z_lin[r] -= f * inv[g, w + r - g]
    for r in range(nv):
        zdd_new = c0 * (z_lin[r] - z[r]) - c2 * zd[r] - c3 * zdd[r]
        zd[r] += dt * ((1 - gamma) * zdd[r] + gamma * zdd_new)
        z[r] = z_lin[r]
        zdd[r] = zdd_new


# --- drivers -------------------------------------------------------------------------------------------


@nb.njit(cache=True)
def pair_blocks(n_wheels: int, band: int) -> PairBlocks:
    """An empty PairBlocks (nothing gathered yet)."""
    return PairBlocks(np.zeros((n_wheels, 4, 4, band + 1)), np.full(n_wheels, -1, dtype=np.int64),
                      np.zeros(n_wheels, dtype=np.bool_), np.zeros(band + 1), np.zeros((4, n_wheels)))


@nb.njit(cache=True)
def step_work(n_wheels: int, n: int, n_v: int, band: int) -> StepWork:
    """Work arrays for n_wheels wheels, n structure and n_v vehicle DOFs (no element guess yet: -1)."""
    return StepWork(np.full((n_wheels, 8), -1, dtype=np.int64), np.empty((n_wheels, 4)),
                    np.full((n_wheels, 8), -1, dtype=np.int64), np.empty((n_wheels, 4)), np.zeros(n_wheels),
                    np.zeros((n_wheels, 2 * band + 1)), pair_blocks(n_wheels, band), contact_work(n_wheels, band),
                    np.empty(n_wheels),
                    np.empty(n_wheels), np.empty((3, n)), np.empty((4, n_v)), np.zeros(n + ROW_BAND_MAX),
                    np.zeros(n_v))


@nb.njit(cache=True)
def record_row(rec: Record, row: int, t: float, so: StructureOperators, vo: VehicleOperators,
               ss: StructureState, vs: VehicleState, loc: np.ndarray, shp: np.ndarray, flex: np.ndarray) -> None:
    """One output row: deck deflection and acceleration, contact forces, rail under the wheels, bodies."""
    rec.t[row] = t
    deck, deck_acc, body_acc = rec.deck, rec.deck_acc, rec.body_acc
    deck_w_dofs, body_dofs, u, a, zdd = so.deck_w_dofs, vo.body_dofs, ss.u, ss.a, vs.zdd
    for k in range(deck_w_dofs.size):
        g = deck_w_dofs[k]
        deck[row, k] = u[g] if g >= 0 else 0.0
        deck_acc[row, k] = a[g] if g >= 0 else 0.0
    rec.p[row] = vs.P
    point_values(loc, shp, u, rec.rail[row])
    add_interior(flex, vs.P, rec.rail[row])
    for k in range(body_dofs.size):
        body_acc[row, k] = zdd[body_dofs[k]]


@nb.njit(cache=True)
def update_extremes(ex: Extremes, t: float, so: StructureOperators, vo: VehicleOperators, wheels: Wheels,
                    ss: StructureState, vs: VehicleState) -> None:
    """Fold this step into the running extremes (x_i = x0_i + speed t, as System.wheel_x computes it)."""
    deck_max, deck_acc_max, body_acc_max = ex.deck_max, ex.deck_acc_max, ex.body_acc_max
    deck_w_dofs, body_dofs, u, a, zdd = so.deck_w_dofs, vo.body_dofs, ss.u, ss.a, vs.zdd
    point_dofs, point_shape = so.deck_point_dofs, so.deck_point_shape
    for k in range(point_dofs.shape[0]):
        w = 0.0
        for j in range(4):
            g = point_dofs[k, j]
            if g >= 0:
                w += point_shape[k, j] * u[g]
        deck_max[k] = max(deck_max[k], w)
    for k in range(deck_w_dofs.size):
        g = deck_w_dofs[k]
        if g >= 0:
            deck_acc_max[k] = max(deck_acc_max[k], abs(a[g]))
    for k in range(body_dofs.size):
        body_acc_max[k] = max(body_acc_max[k], abs(zdd[body_dofs[k]]))
    deck_rot_max, deck_dofs = ex.deck_rot_max, so.deck_dofs
    for k in range(deck_dofs.shape[0]):
        g = deck_dofs[k, 1]
        if g >= 0:
            deck_rot_max[k] = max(deck_rot_max[k], abs(u[g]))
    x0, P, hi, lo = wheels.x0, vs.P, ex.wheel_hi, ex.wheel_lo
    x_lo, x_hi = ex.window[0], ex.window[1]
    for i in range(x0.size):
        x = x0[i] + wheels.speed * t
        if x_lo <= x <= x_hi:
            hi[i] = max(hi[i], P[i])
            lo[i] = min(lo[i], P[i])


@nb.njit(cache=True)
def run_steps(step0: int, n_steps: int, c: Coefficients, so: StructureOperators, vo: VehicleOperators,
              wheels: Wheels, ss: StructureState, vs: VehicleState, rec: Record, row0: int, ex: Extremes) -> int:
    """Monolithic: advance n_steps from global step step0; returns the next record row (-step on failure).

    Every step goes into the extremes; every rec.every-th into the record.
    """
    ap = 1.0 + c.alpha
    nw, nv, b = wheels.x0.size, vs.z.size, wheels.band
    row = row0
    sw = step_work(nw, ss.u.size, nv, b)
    loc_old, shp_old, loc, shp, Q, cw, d, r = sw.loc_old, sw.shp_old, sw.loc, sw.shp, sw.Q, sw.contact, sw.d, sw.r
    work, vwork, u_lin, z_lin, flex = sw.work, sw.vwork, sw.u_lin, sw.z_lin, sw.flex
    wheel_shapes(so, wheels.x0, wheels.speed * step0 * c.dt, loc_old, shp_old)
    for k in range(n_steps):
        step = step0 + k + 1
        travel = wheels.speed * step * c.dt
        structure_predict(c, so, ss, loc_old, shp_old, vs.P, work, u_lin)
        if nv > 0:
            vehicle_predict(c, vo, vs, vwork, z_lin)
        wheel_shapes(so, wheels.x0, travel, loc, shp)
        interior_flexibilities(so, wheels.x0, travel, loc, flex)
        point_values(loc, shp, u_lin, r)
        wheel_gaps(z_lin, vo.wheel_dofs, wheels.irr_x, wheels.irr_r, wheels.x0, travel, d)
        for i in range(nw):
            d[i] -= r[i]
        if wheels.kind != ContactKind.PRESCRIBED:
            structure_flexibility(so, loc, shp, flex, ap, b, sw.blocks, Q)
            add_vehicle_flexibility(vo, b, Q)
        if not contact_step(wheels, d, Q, vs.P, vs.p_older, cw):
            return -step
        structure_correct(c, so, loc, shp, vs.P, u_lin, ss)
        if nv > 0:
            vehicle_correct(c, vo, z_lin, vs)
        loc_old[:] = loc
        shp_old[:] = shp
        update_extremes(ex, step * c.dt, so, vo, wheels, ss, vs)
        if step % rec.every == 0 and row < rec.t.size:
            record_row(rec, row, step * c.dt, so, vo, ss, vs, loc, shp, flex)
            row += 1
    return row
