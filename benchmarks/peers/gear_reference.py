"""Shooting reference for the two fold frequencies of the smoothed one-DOF gear pair.

Independent of ``anm`` (numpy/scipy only; it reuses the oracle module
``tests/reference/shooting.py``, itself independent of ``anm``, for the cross-checks in
physical time).  The system is thesis eq. 26 (``systems/gear_pair_natural.yaml``)::

    x'' + 2 zeta x' + k(t) g(x) = F,
    k(t) = 1 + dk/pi * sum_{j=1..8} sin(j pi d)/j * cos(j omega t),
    g(x) = x + (sqrt((x-1)^2 + 4 eta^2) - sqrt((x+1)^2 + 4 eta^2)) / 2,

    zeta = 0.0706, F = 0.473, eta = 0.05, d = 0.7, dk = 0.9091, omega in [0.3, 1.5].

Method (no harmonic truncation; every orbit comes from DOP853 time integration).

* Phase time ``tau = omega t``: ``u(tau) = x``, ``w = du/dtau = v/omega``, so the period is
  2 pi for every omega and omega is an ordinary parameter::

      u' = w,   w' = (F - k(tau) g(u)) / omega^2 - 2 zeta w / omega.

  One flow over [0, 2 pi] integrates the state, the monodromy ``Phi = d(u,w)(2pi)/d(u0,w0)``
  and the parameter sensitivity ``s = d(u,w)(2pi)/d omega`` (8 ODEs).  The periodic
  branch is ``P(X) = phi(2pi; u0, w0, omega) - (u0, w0) = 0``, ``X = (u0, w0, omega)``,
  with exact Jacobian ``dP/dX = [Phi - I | s]``.
* Pseudo-arclength shooting continuation of ``P = 0`` from the static-like orbit at
  omega = 0.3 (seed x = 1.47, v = 0) to omega = 1.5.  A fold is bracketed where the omega
  component of the branch tangent (null vector of ``[Phi - I | s]``) changes sign.
* Each fold is then solved exactly from the bracket with the extended 3 x 3 system
  ``P(X) = 0, det(Phi - I) = 0`` (a Floquet multiplier equal to +1) by Newton: the
  periodicity rows are exact, the determinant row is a forward difference (as in
  ``shooting.duffing_folds``).  ``det(Phi - I)`` is invariant under the change to
  physical coordinates, so this is the fold of the T-periodic orbits, T = 2 pi/omega.
* Checks reported with the result: the Floquet multipliers at each fold recomputed in
  physical time with ``shooting.monodromy`` (``smoothed_gear_rhs/jac``); that omega along
  the branch turns at each fold (branch points at arclength +-eps from the fold, both on
  the same side of it); and, with ``--verify``, the number of coexisting T-periodic
  orbits slightly inside/outside each fold (branch and grid seeds, ``periodic_orbit``)
  and the folds recomputed at a tighter integration tolerance.

Run: ``.venv/bin/python benchmarks/peers/gear_reference.py [--rtol 1e-12] [--verify]``.
Prints one JSON line ``{"folds": [upper, lower], "method": ..., "rtol": ..., ...}``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

_TESTS = Path(__file__).resolve().parents[2] / "tests"
if str(_TESTS) not in sys.path:
    sys.path.insert(0, str(_TESTS))
from reference import shooting as S  # noqa: E402  (numpy/scipy only, no anm)

PARAMS = dict(zeta=0.0706, F=0.473, eta=0.05, d=0.7, dk=0.9091, n_mesh=8,
              omega_start=0.3, omega_end=1.5, x_start=1.47)
TWO_PI = 2.0 * math.pi


def stiffness_coefficients(dk: float, d: float, n: int = 8) -> np.ndarray:
    """Cosine coefficients kc_j = dk sin(j pi d) / (j pi), j = 1..n, of k(t) - 1."""
    j = np.arange(1, n + 1)
    return dk * np.sin(j * np.pi * d) / (j * np.pi)


class GearShooting:
    """Flows of the gear pair in phase time, with monodromy and omega-sensitivity."""

    def __init__(self, zeta, F, eta, d, dk, n_mesh=8, rtol=1e-12, atol=None):
        self.zeta, self.F, self.eta = float(zeta), float(F), float(eta)
        self.kc = stiffness_coefficients(dk, d, n_mesh)
        self.rtol = float(rtol)
        self.atol = float(rtol if atol is None else atol)
        self.nflow = 0

    def _rhs(self, omega):
        zeta, F = self.zeta, self.F
        kc = [float(c) for c in self.kc]
        n = len(kc)
        e2 = 4.0 * self.eta ** 2
        i2 = 1.0 / (omega * omega)
        i3 = i2 / omega
        a11 = -2.0 * zeta / omega
        sqrt, cos = math.sqrt, math.cos

        def f(tau, z):
            u, w, p00, p01, p10, p11, s0, s1 = z
            c1 = cos(tau)                     # k = 1 + sum kc_j cos(j tau), Chebyshev recurrence
            k = 1.0 + kc[0] * c1
            cm, cj = 1.0, c1
            for i in range(1, n):
                cm, cj = cj, 2.0 * c1 * cj - cm
                k += kc[i] * cj
            ra = sqrt((u - 1.0) ** 2 + e2)
            rb = sqrt((u + 1.0) ** 2 + e2)
            g = u + 0.5 * (ra - rb)
            dg = 1.0 + 0.5 * ((u - 1.0) / ra - (u + 1.0) / rb)
            h = F - k * g
            a10 = -k * dg * i2
            return [w, h * i2 + a11 * w,
                    p10, p11, a10 * p00 + a11 * p10, a10 * p01 + a11 * p11,
                    s1, a10 * s0 + a11 * s1 - 2.0 * h * i3 + 2.0 * zeta * w * i2]

        return f

    def flow(self, X):
        """(yT, Phi, s) over one period from (u0, w0) at tau = 0, omega = X[2]."""
        u0, w0, om = (float(v) for v in X)
        if not (om > 0 and math.isfinite(u0) and math.isfinite(w0)):
            raise RuntimeError("bad point")
        sol = solve_ivp(self._rhs(om), (0.0, TWO_PI), [u0, w0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
                        method="DOP853", rtol=self.rtol, atol=self.atol)
        self.nflow += 1
        if not sol.success:
            raise RuntimeError(sol.message)
        z = sol.y[:, -1]
        if not np.all(np.isfinite(z)) or np.max(np.abs(z[:2])) > 1e3:
            raise RuntimeError("flow escaped")
        return z[:2].copy(), z[2:6].reshape(2, 2).copy(), z[6:8].copy()

    def residual(self, X):
        yT, Phi, s = self.flow(X)
        return yT - np.asarray(X[:2]), np.column_stack([Phi - np.eye(2), s]), Phi

    # -- periodic orbit at fixed omega ------------------------------------------------------
    def orbit(self, y0, omega, tol=1e-11, max_iter=30):
        y = np.asarray(y0, float).copy()
        for _ in range(max_iter):
            R, J, Phi = self.residual([y[0], y[1], omega])
            if np.linalg.norm(R) < tol:
                return y, Phi
            dy = np.linalg.solve(J[:, :2], -R)
            lam = min(1.0, 2.0 / max(np.linalg.norm(dy), 1e-300))
            y = y + lam * dy
        raise RuntimeError("orbit: no convergence")


def _tangent(J, t_prev=None):
    t = np.cross(J[0], J[1])
    t /= np.linalg.norm(t)
    if t_prev is not None and t @ t_prev < 0:
        t = -t
    return t


def continue_branch(gs: GearShooting, omega_start, omega_end, y_start, ds0=0.02, ds_max=0.08,
                    ds_min=1e-6, max_steps=2000, tol=1e-11):
    """Pseudo-arclength shooting continuation in X = (u0, w0, omega).

    Returns (points, tangents, brackets): brackets are index pairs (i, i+1) between which
    the omega component of the tangent changes sign (a fold of omega)."""
    y, _ = gs.orbit(y_start, omega_start)
    X = np.array([y[0], y[1], omega_start])
    _, J, _ = gs.residual(X)
    t = _tangent(J)
    if t[2] < 0:
        t = -t
    pts, tans, brackets = [X], [t], []
    ds = ds0
    for _ in range(max_steps):
        if X[2] >= omega_end:
            break
        Xp = X + ds * t
        Xn = Xp.copy()
        ok = False
        for it in range(1, 9):
            try:
                R, J, _ = gs.residual(Xn)
            except RuntimeError:
                break
            A = np.vstack([J, t])
            dX = np.linalg.solve(A, -np.concatenate([R, [t @ (Xn - Xp)]]))
            Xn = Xn + dX
            if np.linalg.norm(R) < tol or (np.max(np.abs(dX)) < 1e-12 * (1 + np.max(np.abs(Xn)))
                                            and np.linalg.norm(R) < 1e-9):
                ok = True
                break
        if ok:
            t_new = _tangent(J, t)
            if t_new @ t < math.cos(0.3):      # tangent turned too much: step too long
                ok = False
        if not ok:
            ds *= 0.5
            if ds < ds_min:
                raise RuntimeError(f"continuation stalled at omega = {X[2]}")
            continue
        if t_new[2] * t[2] < 0:
            brackets.append((len(pts) - 1, len(pts)))
        X, t = Xn, t_new
        pts.append(X)
        tans.append(t)
        ds = min(ds_max, ds * (1.5 if it <= 3 else (1.0 if it <= 5 else 0.6)))
    return np.array(pts), np.array(tans), brackets


def solve_fold(gs: GearShooting, X0, xtol=1e-13, max_iter=30):
    """Newton on [P(X) = 0, det(Phi - I) = 0]; the det row by forward differences."""
    X = np.asarray(X0, float).copy()

    def full(X):
        R, Jp, Phi = gs.residual(X)
        f = np.concatenate([R, [np.linalg.det(Phi - np.eye(2))]])
        Jm = np.empty((3, 3))
        Jm[:2] = Jp
        for j in range(3):
            h = 1e-7 * max(1.0, abs(X[j]))
            Xh = X.copy()
            Xh[j] += h
            _, _, Phih = gs.residual(Xh)
            Jm[2, j] = (np.linalg.det(Phih - np.eye(2)) - f[2]) / h
        return f, Jm

    f, Jm = full(X)
    steps = []
    for it in range(1, max_iter + 1):
        dX = np.linalg.solve(Jm, -f)
        lam, fn0 = 1.0, np.linalg.norm(f)
        for _ in range(20):
            Xn = X + lam * dX
            try:
                fn, Jn = full(Xn)
                if np.linalg.norm(fn) < fn0 or fn0 < 1e-8:
                    break
            except RuntimeError:
                pass
            lam *= 0.5
        else:
            raise RuntimeError("solve_fold: line search failed")
        X, f, Jm = Xn, fn, Jn
        step = lam * np.max(np.abs(dX)) / (1.0 + np.max(np.abs(X)))
        steps.append(step)
        if step <= xtol:
            break
        if len(steps) >= 3 and step < 1e-10 and step >= 0.3 * min(steps[:-1]):
            break                               # at the integration noise floor
    else:
        raise RuntimeError("solve_fold: no convergence")
    return X, f, it


def turn_check(gs: GearShooting, Xf, eps=2e-3):
    """Branch points at arclength +-eps from the fold: omega(+-eps) - omega_fold (both of
    the same sign at a fold: < 0 for a maximum of omega, > 0 for a minimum)."""
    _, J, _ = gs.residual(Xf)
    t = _tangent(J)
    out = []
    for sgn in (1.0, -1.0):
        Xp = Xf + sgn * eps * t
        Xn = Xp.copy()
        for _ in range(12):
            R, J, _ = gs.residual(Xn)
            dX = np.linalg.solve(np.vstack([J, t]), -np.concatenate([R, [t @ (Xn - Xp)]]))
            Xn = Xn + dX
            if np.linalg.norm(R) < 1e-12:
                break
        out.append(float(Xn[2] - Xf[2]))
    return out, t


def physical_multipliers(p, Xf, rtol):
    """Floquet multipliers at the fold, recomputed in physical time with the oracle module."""
    om = float(Xf[2])
    kc = stiffness_coefficients(p["dk"], p["d"], p["n_mesh"])
    args = (p["zeta"], p["F"], p["eta"], om, kc, np.zeros_like(kc))
    y0 = np.array([Xf[0], om * Xf[1]])
    yT, M = S.monodromy(S.smoothed_gear_rhs(*args), y0, TWO_PI / om,
                        jac=S.smoothed_gear_jac(*args), rtol=rtol, atol=rtol)
    mu = np.linalg.eigvals(M)
    return mu[np.argsort(-np.abs(mu))], float(np.linalg.norm(yT - y0))


def count_orbits(p, omega, seeds, grid=9, box=(-1.0, 3.0, -2.5, 2.5), rtol=1e-12):
    """Distinct T-periodic orbits at omega.  Seeds: the given (x0, v0) plus a grid x grid
    lattice of initial states, each first run through a cheap damped Newton in phase time;
    every distinct limit is then re-solved and confirmed in physical time by
    ``shooting.periodic_orbit`` (``smoothed_gear_rhs/jac``).  Returns [(y0, multipliers)]."""
    kc = stiffness_coefficients(p["dk"], p["d"], p["n_mesh"])
    args = (p["zeta"], p["F"], p["eta"], omega, kc, np.zeros_like(kc))
    rhs, jac = S.smoothed_gear_rhs(*args), S.smoothed_gear_jac(*args)
    T = TWO_PI / omega
    gs = GearShooting(p["zeta"], p["F"], p["eta"], p["d"], p["dk"], p["n_mesh"], rtol=rtol)
    allseeds = [np.asarray(s, float) for s in seeds]
    if grid:
        for x0 in np.linspace(box[0], box[1], grid):
            for v0 in np.linspace(box[2], box[3], grid):
                allseeds.append(np.array([x0, v0]))
    cands = []
    for s in allseeds:
        try:
            yu, _ = gs.orbit((s[0], s[1] / omega), omega, tol=1e-9, max_iter=25)
        except (RuntimeError, np.linalg.LinAlgError):
            continue
        y = np.array([yu[0], omega * yu[1]])
        if not any(np.linalg.norm(y - c) < 1e-6 * (1 + np.linalg.norm(y)) for c in cands):
            cands.append(y)
    found = []
    for s in cands:
        try:
            y0, info = S.periodic_orbit(rhs, s, T, jac=jac, rtol=rtol, atol=rtol)
        except (RuntimeError, np.linalg.LinAlgError):
            continue
        if any(np.linalg.norm(y0 - f[0]) < 1e-6 * (1 + np.linalg.norm(y0)) for f in found):
            continue
        found.append((y0, info["multipliers"]))
    return found


def gear_folds(rtol=1e-12, params=None, verify=False, log=None):
    """The two fold frequencies [upper, lower] of the T-periodic branch, by shooting.

    Returns a dict with ``folds`` and diagnostics (see module docstring)."""
    p = dict(PARAMS, **(params or {}))
    log = log or (lambda *a: None)
    t0 = time.perf_counter()
    gs = GearShooting(p["zeta"], p["F"], p["eta"], p["d"], p["dk"], p["n_mesh"], rtol=rtol)
    pts, tans, brackets = continue_branch(gs, p["omega_start"], p["omega_end"],
                                          (p["x_start"], 0.0))
    log(f"continuation: {len(pts)} points, {gs.nflow} flows, folds bracketed at "
        f"{[(round(pts[i, 2], 6), round(pts[j, 2], 6)) for i, j in brackets]}, "
        f"{time.perf_counter() - t0:.1f} s")
    folds, states, info = [], [], []
    for i, j in brackets:
        a, b = tans[i, 2], tans[j, 2]           # linear interpolation of t_omega = 0
        th = a / (a - b)
        X, f, it = solve_fold(gs, pts[i] + th * (pts[j] - pts[i]))
        turn, tf = turn_check(gs, X)
        mu_phys, rphys = physical_multipliers(p, X, rtol)
        _, _, Phi = gs.residual(X)
        mu_tau = np.linalg.eigvals(Phi)
        d = dict(omega=float(X[2]), x0=float(X[0]), v0=float(X[2] * X[1]),
                 newton_iterations=it, residual=[float(v) for v in f],
                 multipliers_tau=sorted(float(m.real) for m in mu_tau),
                 multipliers_phys=sorted(float(m.real) for m in mu_phys),
                 min_abs_mu_minus_1=float(np.min(np.abs(mu_phys - 1.0))),
                 phys_periodicity_residual=rphys,
                 turn_domega_pm=turn, tangent_omega_component=float(tf[2]))
        log(f"fold: {json.dumps(d)}")
        folds.append(float(X[2]))
        states.append(X)
        info.append(d)
    order = np.argsort(folds)[::-1]
    folds = [folds[k] for k in order]
    states = [states[k] for k in order]
    info = [info[k] for k in order]
    out = dict(folds=folds, fold_info=info, n_branch_points=len(pts), n_flows=gs.nflow,
               branch_omega_range=[float(pts[:, 2].min()), float(pts[:, 2].max())])
    if verify:
        out["verify"] = _verify(p, pts, states, folds, rtol, log)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _verify(p, pts, states, folds, rtol, log, delta=1e-3):
    res = {}
    # (c) tighter integration tolerance, polished from the folds found
    tight = max(rtol / 10.0, 3e-14)
    gs = GearShooting(p["zeta"], p["F"], p["eta"], p["d"], p["dk"], p["n_mesh"], rtol=tight)
    ft = [float(solve_fold(gs, X)[0][2]) for X in states]
    res["rtol_tight"] = tight
    res["folds_tight"] = ft
    res["diff_tight"] = [a - b for a, b in zip(ft, folds)]
    log(f"verify rtol {tight:g}: {ft}, diff {res['diff_tight']}")
    # (b) coexisting orbits just inside / outside the fold interval
    counts = {}
    for w in (folds[0] + delta, folds[0] - delta, folds[1] + delta, folds[1] - delta):
        seeds = []
        om = pts[:, 2]
        for i in range(len(pts) - 1):                 # branch crossings of omega = w
            if (om[i] - w) * (om[i + 1] - w) <= 0:
                th = (w - om[i]) / (om[i + 1] - om[i])
                X = pts[i] + th * (pts[i + 1] - pts[i])
                seeds.append((X[0], w * X[1]))
        for X in states:                               # the fold states themselves
            seeds.append((X[0], w * X[1]))
        found = count_orbits(p, w, seeds, rtol=rtol)
        counts[f"{w:.8f}"] = len(found)
        log(f"verify omega {w:.8f}: {len(found)} periodic orbits, branch crossings "
            f"{len(seeds) - len(states)}, x0 = {[round(float(f[0][0]), 6) for f in found]}")
    res["orbit_counts"] = counts
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rtol", type=float, default=1e-12, help="DOP853 rtol = atol")
    ap.add_argument("--verify", action="store_true",
                    help="also count coexisting orbits near the folds and re-solve at rtol/10")
    ap.add_argument("-v", "--verbose", action="store_true", help="progress on stderr")
    a = ap.parse_args(argv)
    log = (lambda *m: print(*m, file=sys.stderr, flush=True)) if a.verbose else None
    r = gear_folds(rtol=a.rtol, verify=a.verify, log=log)
    out = dict(folds=r["folds"],
               method="pseudo-arclength shooting continuation (phase time, DOP853) + Newton on "
                      "[periodicity, det(M - I) = 0]",
               rtol=a.rtol, atol=a.rtol,
               min_abs_mu_minus_1=[d["min_abs_mu_minus_1"] for d in r["fold_info"]],
               turn_domega_pm=[d["turn_domega_pm"] for d in r["fold_info"]],
               fold_states_x0_v0=[[d["x0"], d["v0"]] for d in r["fold_info"]],
               n_flows=r["n_flows"], wall_s=r["wall_s"])
    if "verify" in r:
        out["verify"] = r["verify"]
    print(json.dumps(out))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
