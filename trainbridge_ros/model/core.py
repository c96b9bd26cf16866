"""The compiled inner loop: one implicit step of the coupled structure–vehicle–contact system.

Every step: a linear predictor of both subsystems (one banded solve, one small dense product),
the contact forces from Newton's method on the wheels' penetrations using the structure's and the
vehicle's exact one-step flexibilities, then the correction with those forces. numba compiles it
because per-step interpreter overhead, not arithmetic, would otherwise dominate (a few hundred DOFs).
"""

from __future__ import annotations

import numba as nb
import numpy as np

HERTZ, LINEAR, PRESCRIBED = 0, 1, 2
MAX_NEWTON = 40
BAND = 5  # half-bandwidth of the track+deck matrices as assembled (Rayleigh damping); see band_solve_fixed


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
    """band_solve for half-bandwidth BAND, with a trip count LLVM can unroll (about 30 % faster).

    rows[j, m] = U[j, j + m] (m = 0..BAND), zero past the end; y has BAND zero entries after the n unknowns.
    """
    n = dinv.size
    for j in range(n):
        yj = y[j] * dinv[j]
        y[j] = yj
        for m in range(1, BAND + 1):
            y[j + m] -= rows[j, m] * yj
    for j in range(n - 1, -1, -1):
        s = y[j]
        for m in range(1, BAND + 1):
            s -= rows[j, m] * y[j + m]
        y[j] = s * dinv[j]


@nb.njit(cache=True)
def csr_matvec_add(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, x: np.ndarray,
                   y: np.ndarray) -> None:
    """y += A x for a CSR matrix."""
    for i in range(indptr.size - 1):
        s = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            s += data[p] * x[indices[p]]
        y[i] += s


@nb.njit(cache=True)
def csr_matvec2_add(data_a: np.ndarray, data_b: np.ndarray, indices: np.ndarray, indptr: np.ndarray,
                    x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """out += A x + B y for two matrices stored on one CSR pattern."""
    for i in range(indptr.size - 1):
        s = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            k = indices[p]
            s += data_a[p] * x[k] + data_b[p] * y[k]
        out[i] += s


@nb.njit(cache=True)
def dense_solve(J: np.ndarray, r: np.ndarray) -> None:
    """Solve J x = r in place (r becomes x; J is destroyed): Gaussian elimination, partial pivoting."""
    n = r.size
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(J[i, k]) > abs(J[p, k]):
                p = i
        if p != k:
            for j in range(n):
                J[k, j], J[p, j] = J[p, j], J[k, j]
            r[k], r[p] = r[p], r[k]
        for i in range(k + 1, n):
            f = J[i, k] / J[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    J[i, j] -= f * J[k, j]
                r[i] -= f * r[k]
    for k in range(n - 1, -1, -1):
        s = r[k]
        for j in range(k + 1, n):
            s -= J[k, j] * r[j]
        r[k] = s / J[k, k]


@nb.njit(cache=True)
def locate(run_x: np.ndarray, run_dofs: np.ndarray, x: float, dofs: np.ndarray, shape: np.ndarray) -> None:
    """Global DOFs (4) and Hermite shape values (4) of the running-beam point at x (clamped to the beam)."""
    n = run_x.size
    e = np.searchsorted(run_x, x) - 1
    e = min(max(e, 0), n - 2)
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
    # local index of the element's nodes in the running-beam inverse block
    dofs[4] = 2 * e
    dofs[5] = 2 * e + 1
    dofs[6] = 2 * e + 2
    dofs[7] = 2 * e + 3


@nb.njit(cache=True)
def contact_force(kind: int, coef: float, tension: bool, delta: float) -> tuple[float, float]:
    """Force and its derivative w.r.t. penetration."""
    if kind == HERTZ:
        if delta <= 0.0:
            return 0.0, 0.0
        r = np.sqrt(delta)
        return coef * delta * r, 1.5 * coef * r
    if delta <= 0.0 and not tension:
        return 0.0, 0.0
    return coef * delta, coef


@nb.njit(cache=True)
def solve_contact(kind: int, coef: float, tension: bool, d: np.ndarray, Q: np.ndarray, P: np.ndarray,
                  tol: float) -> int:
    """Newton on P = f(d - Q P) until the force residual < tol [N]; P holds the guess and the answer.

    Returns the number of updates (-1: not converged).
    """
    nw = d.size
    J = np.empty((nw, nw))
    R = np.empty(nw)
    for it in range(MAX_NEWTON):
        res = 0.0
        for i in range(nw):
            delta = d[i]
            for j in range(nw):
                delta -= Q[i, j] * P[j]
            f, df = contact_force(kind, coef, tension, delta)
            R[i] = P[i] - f
            res = max(res, abs(R[i]))
            for j in range(nw):
                J[i, j] = df * Q[i, j]
            J[i, i] += 1.0
        if res < tol:  # force residual [N] small enough: the last update converged
            return it
        dense_solve(J, R)
        for i in range(nw):
            P[i] -= R[i]
    return -1


@nb.njit(cache=True)
def wheel_shapes(run_x: np.ndarray, run_dofs: np.ndarray, wheel_x0: np.ndarray, travel: float,
                 loc: np.ndarray, shp: np.ndarray) -> None:
    """Element DOFs and shape values of every wheel after the train has moved `travel` metres."""
    for i in range(wheel_x0.size):
        locate(run_x, run_dofs, wheel_x0[i] + travel, loc[i], shp[i])


@nb.njit(cache=True)
def structure_predict(coeffs: np.ndarray, cb: np.ndarray, dinv: np.ndarray, mc_csr: tuple, k_csr: tuple,
                      u: np.ndarray, v: np.ndarray, a: np.ndarray, loc_old: np.ndarray, shp_old: np.ndarray,
                      p_old: np.ndarray, work: np.ndarray, u_lin: np.ndarray) -> None:
    """u_lin = A^-1 b: the next displacement if the new contact forces were zero.

    cb is the upper band factor (general solver) or, with BAND + 1 columns, the row layout of
    band_solve_fixed; then u_lin carries BAND trailing zeros.
    """
    c0, c1, c2, c3, c4, c5, alpha = coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4], coeffs[5], coeffs[6]
    ap = 1.0 + alpha
    n = u.size
    ws, wc, wk = work[0], work[1], work[2]
    for k in range(n):
        ws[k] = c0 * u[k] + c2 * v[k] + c3 * a[k]
        wc[k] = ap * (c1 * u[k] + c4 * v[k] + c5 * a[k]) + alpha * v[k]
        u_lin[k] = 0.0
    csr_matvec2_add(mc_csr[0], mc_csr[1], mc_csr[2], mc_csr[3], ws, wc, u_lin)
    if alpha != 0.0:
        for k in range(n):
            wk[k] = alpha * u[k]
        csr_matvec_add(k_csr[0], k_csr[1], k_csr[2], wk, u_lin)
        for i in range(p_old.size):
            for q in range(4):
                g = loc_old[i, q]
                if g >= 0:
                    u_lin[g] -= alpha * shp_old[i, q] * p_old[i]
    if cb.shape[0] == dinv.size and cb.shape[1] == BAND + 1:  # row layout (n, BAND + 1): unambiguous
        band_solve_fixed(cb, dinv, u_lin)
    else:
        band_solve(cb, dinv, u_lin)


@nb.njit(cache=True)
def structure_correct(coeffs: np.ndarray, a_cols_t: np.ndarray, loc: np.ndarray, shp: np.ndarray,
                      P: np.ndarray, u_lin: np.ndarray, u: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """Add the response to the contact forces, A^-1 N^T P from precomputed columns, and update u, v, a."""
    c0, c2, c3, alpha, gamma, dt = coeffs[0], coeffs[2], coeffs[3], coeffs[6], coeffs[7], coeffs[8]
    ap = 1.0 + alpha
    n = u.size
    for i in range(P.size):
        for q in range(4):
            if loc[i, q] >= 0:
                f = ap * shp[i, q] * P[i]
                col = a_cols_t[loc[i, 4 + q]]
                for k in range(n):
                    u_lin[k] += f * col[k]
    for k in range(n):
        a_new = c0 * (u_lin[k] - u[k]) - c2 * v[k] - c3 * a[k]
        v[k] += dt * ((1 - gamma) * a[k] + gamma * a_new)
        u[k] = u_lin[k]
        a[k] = a_new


@nb.njit(cache=True)
def structure_flexibility(a_cols_t: np.ndarray, loc: np.ndarray, shp: np.ndarray, ap: float, G: np.ndarray) -> None:
    """G[i, j] = (1 + alpha) N_i A^-1 N_j^T: rail under wheel i per newton at wheel j, this step."""
    nw = G.shape[0]
    for i in range(nw):
        for j in range(i, nw):
            gij = 0.0
            for p in range(4):
                if loc[i, p] < 0:
                    continue
                for q in range(4):
                    if loc[j, q] >= 0:
                        gij += shp[i, p] * a_cols_t[loc[j, 4 + q], loc[i, p]] * shp[j, q]
            G[i, j] = ap * gij
            G[j, i] = ap * gij


@nb.njit(cache=True)
def point_values(loc: np.ndarray, shp: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """Running-beam deflection under every wheel."""
    for i in range(out.size):
        r = 0.0
        for q in range(4):
            g = loc[i, q]
            if g >= 0:
                r += shp[i, q] * u[g]
        out[i] = r


@nb.njit(cache=True)
def vehicle_predict(coeffs: np.ndarray, av_inv: np.ndarray, mv_csr: tuple, cv_csr: tuple, kv_csr: tuple,
                    fg: np.ndarray, wheel_dofs: np.ndarray, z: np.ndarray, zd: np.ndarray, zdd: np.ndarray,
                    p_old: np.ndarray, work: np.ndarray, z_lin: np.ndarray) -> None:
    """z_lin = A_v^-1 b_v: the vehicle's next displacement if the new contact forces were zero."""
    c0, c1, c2, c3, c4, c5, alpha = coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4], coeffs[5], coeffs[6]
    ap = 1.0 + alpha
    nv = z.size
    zs, zc, zk, bv = work[0], work[1], work[2], work[3]
    for k in range(nv):
        zs[k] = c0 * z[k] + c2 * zd[k] + c3 * zdd[k]
        zc[k] = ap * (c1 * z[k] + c4 * zd[k] + c5 * zdd[k]) + alpha * zd[k]
        bv[k] = fg[k]
    csr_matvec_add(mv_csr[0], mv_csr[1], mv_csr[2], zs, bv)
    csr_matvec_add(cv_csr[0], cv_csr[1], cv_csr[2], zc, bv)
    if alpha != 0.0:
        for k in range(nv):
            zk[k] = alpha * z[k]
        csr_matvec_add(kv_csr[0], kv_csr[1], kv_csr[2], zk, bv)
        for i in range(wheel_dofs.size):
            bv[wheel_dofs[i]] += alpha * p_old[i]
    for r in range(nv):
        acc = 0.0
        for k in range(nv):
            acc += av_inv[r, k] * bv[k]
        z_lin[r] = acc


@nb.njit(cache=True)
def vehicle_flexibility(av_inv: np.ndarray, wheel_dofs: np.ndarray, ap: float) -> np.ndarray:
    """(1 + alpha) S A_v^-1 S^T: wheel i's displacement per newton of contact force at wheel j (constant)."""
    nw = wheel_dofs.size
    H = np.zeros((nw, nw))
    for i in range(nw):
        for j in range(nw):
            if wheel_dofs[i] >= 0 and wheel_dofs[j] >= 0:
                H[i, j] = ap * av_inv[wheel_dofs[i], wheel_dofs[j]]
    return H


@nb.njit(cache=True)
def vehicle_correct(coeffs: np.ndarray, av_inv: np.ndarray, wheel_dofs: np.ndarray, P: np.ndarray,
                    z_lin: np.ndarray, z: np.ndarray, zd: np.ndarray, zdd: np.ndarray) -> None:
    """Subtract A_v^-1 S^T P (wheel columns of the symmetric A_v^-1) and update z, z', z''."""
    c0, c2, c3, alpha, gamma, dt = coeffs[0], coeffs[2], coeffs[3], coeffs[6], coeffs[7], coeffs[8]
    ap = 1.0 + alpha
    for i in range(wheel_dofs.size):
        f = ap * P[i]
        row = av_inv[wheel_dofs[i]]
        for r in range(z.size):
            z_lin[r] -= f * row[r]
    for r in range(z.size):
        zdd_new = c0 * (z_lin[r] - z[r]) - c2 * zd[r] - c3 * zdd[r]
        zd[r] += dt * ((1 - gamma) * zdd[r] + gamma * zdd_new)
        z[r] = z_lin[r]
        zdd[r] = zdd_new


@nb.njit(cache=True)
def contact_step(kind: int, coef: float, tension: bool, d: np.ndarray, Q: np.ndarray, P: np.ndarray,
                 p_older: np.ndarray, p_prescribed: np.ndarray, tol: float) -> bool:
    """New contact forces in P (holding the last ones on entry); p_older holds the ones before them."""
    if kind == PRESCRIBED:
        P[:] = p_prescribed
        return True
    for i in range(P.size):  # initial guess: linear extrapolation of the last two steps
        last = P[i]
        P[i] = max(2.0 * P[i] - p_older[i], 0.0)
        p_older[i] = last
    return solve_contact(kind, coef, tension, d, Q, P, tol) >= 0


@nb.njit(cache=True)
def wheel_gaps(z_lin: np.ndarray, wheel_dofs: np.ndarray, irr_x: np.ndarray, irr_r: np.ndarray,
               wheel_x0: np.ndarray, travel: float, d: np.ndarray) -> None:
    """d_i = predicted wheel displacement minus irregularity (the rail part is subtracted by the caller)."""
    for i in range(d.size):
        zw = z_lin[wheel_dofs[i]] if wheel_dofs[i] >= 0 else 0.0
        d[i] = zw - np.interp(wheel_x0[i] + travel, irr_x, irr_r)


@nb.njit(cache=True)
def run_steps(step0: int, n_steps: int, coeffs: np.ndarray,
              cb: np.ndarray, dinv: np.ndarray, mc_csr: tuple, k_csr: tuple,
              run_x: np.ndarray, run_dofs: np.ndarray, a_cols_t: np.ndarray,
              av_inv: np.ndarray, mv_csr: tuple, cv_csr: tuple, kv_csr: tuple, fg: np.ndarray,
              wheel_dofs: np.ndarray, wheel_x0: np.ndarray, speed: float,
              kind: int, coef: float, tension: bool, p_prescribed: np.ndarray,
              irr_x: np.ndarray, irr_r: np.ndarray,
              u: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray, zd: np.ndarray, zdd: np.ndarray,
              P: np.ndarray, p_older: np.ndarray, record_every: int, rec0: int,
              deck_dofs: np.ndarray, body_dofs: np.ndarray,
              out_t: np.ndarray, out_deck: np.ndarray, out_deck_acc: np.ndarray, out_p: np.ndarray,
              out_rail: np.ndarray, out_body_acc: np.ndarray, tol: float) -> int:
    """Monolithic: advance n_steps from global step step0; returns the next record row (-step on failure)."""
    dt, ap = coeffs[8], 1.0 + coeffs[6]
    nw, nv, n = wheel_x0.size, z.size, u.size
    rec = rec0
    loc_old = np.empty((nw, 8), dtype=np.int64)
    shp_old = np.empty((nw, 4))
    loc = np.empty((nw, 8), dtype=np.int64)
    shp = np.empty((nw, 4))
    wheel_shapes(run_x, run_dofs, wheel_x0, speed * step0 * dt, loc_old, shp_old)
    H = vehicle_flexibility(av_inv, wheel_dofs, ap)
    Q = np.empty((nw, nw))
    d = np.empty(nw)
    r = np.empty(nw)
    work = np.empty((3, n))
    vwork = np.empty((4, nv))
    u_lin = np.zeros(n + BAND)
    z_lin = np.zeros(nv)
    for s in range(n_steps):
        step = step0 + s + 1
        travel = speed * step * dt
        structure_predict(coeffs, cb, dinv, mc_csr, k_csr, u, v, a, loc_old, shp_old, P, work, u_lin)
        if nv > 0:
            vehicle_predict(coeffs, av_inv, mv_csr, cv_csr, kv_csr, fg, wheel_dofs, z, zd, zdd, P, vwork, z_lin)
        wheel_shapes(run_x, run_dofs, wheel_x0, travel, loc, shp)
        point_values(loc, shp, u_lin, r)
        wheel_gaps(z_lin, wheel_dofs, irr_x, irr_r, wheel_x0, travel, d)
        for i in range(nw):
            d[i] -= r[i]
        if kind != PRESCRIBED:
            structure_flexibility(a_cols_t, loc, shp, ap, Q)
            for i in range(nw):
                for j in range(nw):
                    Q[i, j] += H[i, j]
        if not contact_step(kind, coef, tension, d, Q, P, p_older, p_prescribed, tol):
            return -step
        structure_correct(coeffs, a_cols_t, loc, shp, P, u_lin, u, v, a)
        if nv > 0:
            vehicle_correct(coeffs, av_inv, wheel_dofs, P, z_lin, z, zd, zdd)
        loc_old[:] = loc
        shp_old[:] = shp
        if step % record_every == 0 and rec < out_t.size:
            out_t[rec] = step * dt
            for k in range(deck_dofs.size):
                g = deck_dofs[k]
                out_deck[rec, k] = u[g] if g >= 0 else 0.0
                out_deck_acc[rec, k] = a[g] if g >= 0 else 0.0
            out_p[rec] = P
            point_values(loc, shp, u, out_rail[rec])
            for k in range(body_dofs.size):
                out_body_acc[rec, k] = zdd[body_dofs[k]]
            rec += 1
    return rec


@nb.njit(cache=True)
def bridge_steps(step0: int, n_steps: int, coeffs: np.ndarray, cb: np.ndarray, dinv: np.ndarray,
                 mc_csr: tuple, k_csr: tuple, run_x: np.ndarray, run_dofs: np.ndarray, a_cols_t: np.ndarray,
                 wheel_x0: np.ndarray, speed: float, p_hist: np.ndarray, p_prev: np.ndarray,
                 u: np.ndarray, v: np.ndarray, a: np.ndarray, deck_dofs: np.ndarray,
                 out_deck: np.ndarray, out_rail: np.ndarray, loc_hist: np.ndarray, shp_hist: np.ndarray) -> None:
    """Structure partition: advance with the contact forces p_hist[s] given for every step.

    Records per step the deck (w, slope, vertical velocity) at every deck node, the rail under
    every wheel, and the wheels' element DOFs and shape values (for the interface flexibility).
    """
    dt = coeffs[8]
    nw, n = wheel_x0.size, u.size
    loc_old = np.empty((nw, 8), dtype=np.int64)
    shp_old = np.empty((nw, 4))
    wheel_shapes(run_x, run_dofs, wheel_x0, speed * step0 * dt, loc_old, shp_old)
    p_old = p_prev.copy()
    work = np.empty((3, n))
    u_lin = np.zeros(n + BAND)
    for s in range(n_steps):
        step = step0 + s + 1
        structure_predict(coeffs, cb, dinv, mc_csr, k_csr, u, v, a, loc_old, shp_old, p_old, work, u_lin)
        wheel_shapes(run_x, run_dofs, wheel_x0, speed * step * dt, loc_hist[s], shp_hist[s])
        structure_correct(coeffs, a_cols_t, loc_hist[s], shp_hist[s], p_hist[s], u_lin, u, v, a)
        for k in range(deck_dofs.shape[0]):
            gw, gt = deck_dofs[k, 0], deck_dofs[k, 1]
            out_deck[s, k, 0] = u[gw] if gw >= 0 else 0.0
            out_deck[s, k, 1] = u[gt] if gt >= 0 else 0.0
            out_deck[s, k, 2] = v[gw] if gw >= 0 else 0.0
        point_values(loc_hist[s], shp_hist[s], u, out_rail[s])
        p_old[:] = p_hist[s]
        loc_old[:] = loc_hist[s]
        shp_old[:] = shp_hist[s]


@nb.njit(cache=True)
def interface_flexibility(Y: np.ndarray, loc_hist: np.ndarray, shp_hist: np.ndarray, H: np.ndarray) -> None:
    """H[m, l, i, j]: rail under wheel i at step m per newton at wheel j at step l <= m (zero above).

    Y[s, p, q] is the running-beam response at local DOF p, s steps after a unit force on local DOF q:
    the structure is linear and time-invariant, so this convolution is exact.
    """
    k, nw = loc_hist.shape[0], loc_hist.shape[1]
    H[:] = 0.0
    for m in range(k):
        for li in range(m + 1):
            ys = Y[m - li]
            for i in range(nw):
                for j in range(nw):
                    h = 0.0
                    for p in range(4):
                        if loc_hist[m, i, p] < 0:
                            continue
                        rp = loc_hist[m, i, 4 + p]
                        for q in range(4):
                            if loc_hist[li, j, q] >= 0:
                                h += shp_hist[m, i, p] * ys[rp, loc_hist[li, j, 4 + q]] * shp_hist[li, j, q]
                    H[m, li, i, j] = h


@nb.njit(cache=True)
def vehicle_steps(step0: int, n_steps: int, coeffs: np.ndarray, av_inv: np.ndarray, mv_csr: tuple,
                  cv_csr: tuple, kv_csr: tuple, fg: np.ndarray, wheel_dofs: np.ndarray, wheel_x0: np.ndarray,
                  speed: float, kind: int, coef: float, tension: bool, p_prescribed: np.ndarray,
                  irr_x: np.ndarray, irr_r: np.ndarray, r_free: np.ndarray, H: np.ndarray, p_ref: np.ndarray,
                  z: np.ndarray, zd: np.ndarray, zdd: np.ndarray, P: np.ndarray, p_older: np.ndarray,
                  body_dofs: np.ndarray, out_p: np.ndarray, out_body_acc: np.ndarray, tol: float) -> int:
    """Vehicle partition: advance, solving the contact at every step against the bridge's interface model.

    Rail under the wheels at step m = r_free[m] + sum_{l<=m} H[m, l] (P_l - p_ref), where r_free is the
    bridge's prediction with the forces held at p_ref. Returns 0, or -step if the contact failed.
    """
    dt, ap = coeffs[8], 1.0 + coeffs[6]
    nw, nv = wheel_x0.size, z.size
    Hv = vehicle_flexibility(av_inv, wheel_dofs, ap)
    Q = np.empty((nw, nw))
    d = np.empty(nw)
    vwork = np.empty((4, nv))
    z_lin = np.zeros(nv)
    for m in range(n_steps):
        step = step0 + m + 1
        travel = speed * step * dt
        if nv > 0:
            vehicle_predict(coeffs, av_inv, mv_csr, cv_csr, kv_csr, fg, wheel_dofs, z, zd, zdd, P, vwork, z_lin)
        wheel_gaps(z_lin, wheel_dofs, irr_x, irr_r, wheel_x0, travel, d)
        for i in range(nw):
            rail = r_free[m, i]
            for j in range(nw):
                rail -= H[m, m, i, j] * p_ref[j]
                for li in range(m):
                    rail += H[m, li, i, j] * (out_p[li, j] - p_ref[j])
            d[i] -= rail
            for j in range(nw):
                Q[i, j] = Hv[i, j] + H[m, m, i, j]
        if not contact_step(kind, coef, tension, d, Q, P, p_older, p_prescribed, tol):
            return -step
        if nv > 0:
            vehicle_correct(coeffs, av_inv, wheel_dofs, P, z_lin, z, zd, zdd)
        out_p[m] = P
        for k in range(body_dofs.size):
            out_body_acc[m, k] = zdd[body_dofs[k]]
    return 0
