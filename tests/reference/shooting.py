"""Independent numerical reference: periodic shooting for forced ODEs.

This module is deliberately independent of the ``anm`` package (it imports
only numpy and scipy) so that it can serve as an oracle in the test suite.
Every periodic orbit is obtained by time integration with
``scipy.integrate.solve_ivp(method="DOP853")`` at ``rtol = atol = 1e-12``
(or tighter), i.e. there is no harmonic truncation at all.

Contents
--------
Generic tools (any non-autonomous ODE ``y' = rhs(t, y)`` whose forcing has
period ``T``):

* :func:`periodic_orbit`       -- Newton shooting with the monodromy matrix.
* :func:`monodromy`            -- flow map and monodromy matrix over one period.
* :func:`orbit_samples`        -- n equally spaced samples over one period.
* :func:`orbit_max`            -- max over one period of one state component.
* :func:`fourier_coefficients` -- real Fourier coefficients from samples.

Forced Duffing oscillator ``x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t)``
(state ``y = (x, v)``, ``v = x'``):

* :func:`duffing_rhs`, :func:`duffing_jac`
* :func:`duffing_hb1`          -- one-harmonic approximation (used for guesses).
* :func:`duffing_folds`        -- exact saddle-node (fold) frequencies.
* :func:`duffing_cusp`         -- exact cusp of the fold curve in (omega, F)
                                  (:func:`duffing_hb1_cusp`: its HB1 closed form).
* :func:`duffing_peak`         -- exact branch maxima of max_t x(t) and of the
                                  first-harmonic magnitude.
* :func:`duffing_periodic_solutions` -- all coexisting T-periodic orbits at a
                                  given frequency, with Floquet multipliers.

Forced van der Pol oscillator ``x'' = mu (1 - x^2) x' - x + F cos(omega t)``
(state ``y = (x, v)``):

* :func:`vdp_rhs`, :func:`vdp_jac`
* :func:`vdp_hb1`              -- one-harmonic approximation (used for guesses).
* :func:`vdp_double_one`       -- exact 1:1 resonance (double Floquet multiplier +1,
                                  where the fold and Neimark-Sacker curves meet) in
                                  (omega, F).

Gear pair with smoothed backlash:

* :func:`smoothed_gear_rhs`, :func:`smoothed_gear_jac`

Conventions
-----------
Fourier layout: ``[c0, c1, s1, c2, s2, ..., cH, sH]`` with
``y(t) = c0 + sum_k ck cos(k w t) + sk sin(k w t)``, ``t`` measured from the
first sample.  For Duffing orbits the state ``y0`` returned is always the
state at ``t = 0`` (forcing phase ``cos(omega t)``), in physical coordinates
``(x, v)``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "RTOL",
    "ATOL",
    "monodromy",
    "periodic_orbit",
    "orbit_samples",
    "orbit_max",
    "fourier_coefficients",
    "duffing_rhs",
    "duffing_jac",
    "duffing_hb1",
    "duffing_hb1_folds",
    "duffing_folds",
    "duffing_hb1_cusp",
    "duffing_cusp",
    "duffing_peak",
    "duffing_periodic_solutions",
    "duffing_harmonics",
    "vdp_rhs",
    "vdp_jac",
    "vdp_hb1",
    "vdp_double_one",
    "smoothed_gear_rhs",
    "smoothed_gear_jac",
]

RTOL = 1e-12
ATOL = 1e-12
_RTOL_TIGHT = 3e-14  # slightly above scipy's floor of 100*eps
_ATOL_TIGHT = 1e-14


# ---------------------------------------------------------------------------
# generic shooting
# ---------------------------------------------------------------------------
def fd_jacobian(rhs, t, y):
    """Central finite-difference Jacobian d rhs / d y (step ~ eps^(1/3))."""
    y = np.asarray(y, dtype=float)
    n = y.size
    J = np.empty((n, n))
    for j in range(n):
        h = 6e-6 * max(1.0, abs(y[j]))
        yp = y.copy()
        ym = y.copy()
        yp[j] += h
        ym[j] -= h
        J[:, j] = (np.asarray(rhs(t, yp), float) - np.asarray(rhs(t, ym), float)) / (2 * h)
    return J


def monodromy(rhs, y0, period, t0=0.0, jac=None, rtol=RTOL, atol=ATOL, blowup=1e3):
    """Integrate ``y' = rhs(t, y)`` and its variational equations.

    Returns ``(yT, M)`` where ``yT = y(t0 + period)`` starting from
    ``y(t0) = y0`` and ``M = d yT / d y0`` (the monodromy matrix when the
    orbit is periodic).  ``jac(t, y)`` is used for the variational equations
    if given, otherwise a central finite-difference Jacobian of ``rhs``.
    Raises ``RuntimeError`` if ``max|y|`` exceeds ``blowup * (1 + max|y0|)``
    (a diverging Newton trial), or if the integration fails.
    """
    y0 = np.asarray(y0, dtype=float).ravel()
    n = y0.size
    J = jac if jac is not None else (lambda t, y: fd_jacobian(rhs, t, y))

    def aug(t, z):
        y = z[:n]
        P = z[n:].reshape(n, n)
        return np.concatenate([np.asarray(rhs(t, y), float).ravel(),
                               (np.asarray(J(t, y), float) @ P).ravel()])

    z0 = np.concatenate([y0, np.eye(n).ravel()])
    bound = blowup * (1.0 + np.max(np.abs(y0)))

    def escape(t, z):  # stop trajectories that run away (bad Newton trials)
        return bound - np.max(np.abs(z[:n]))

    escape.terminal = True
    sol = solve_ivp(aug, (t0, t0 + period), z0, method="DOP853",
                    rtol=rtol, atol=atol, events=escape)
    if sol.status != 0:
        raise RuntimeError(f"integration failed or escaped: {sol.message}")
    z = sol.y[:, -1]
    return z[:n].copy(), z[n:].reshape(n, n).copy()


def periodic_orbit(rhs, y0_guess, period, t0=0.0, jac=None, tol=1e-11,
                   max_iter=40, rtol=RTOL, atol=ATOL, max_halvings=30):
    """Periodic orbit of a periodically forced ODE by Newton shooting.

    Solves ``r(y0) = phi(t0 + T; t0, y0) - y0 = 0`` with Newton's method,
    ``(M - I) dy = -r``, where ``M`` is the monodromy matrix obtained from the
    variational equations integrated together with the orbit (``jac(t, y)``
    if given, else a central finite-difference Jacobian of ``rhs``).  Steps
    are halved while they do not reduce ``||r||``.  Convergence means
    ``||r||_2 < tol`` (default 1e-11).  If this floor cannot be reached at
    ``rtol = atol = 1e-12`` the solve is repeated once at ``rtol = 3e-14``.

    Returns ``(y0, info)`` with ``info`` a dict:
    ``monodromy`` (n x n), ``multipliers`` (Floquet multipliers, sorted by
    decreasing modulus), ``iterations``, ``residual``, ``stable`` (all
    ``|mu| < 1``), ``period``, ``t0``, ``rtol``.

    Raises ``RuntimeError`` if not converged.
    """
    try:
        return _periodic_orbit(rhs, y0_guess, period, t0, jac, tol, max_iter, rtol, atol,
                               max_halvings)
    except RuntimeError as err:
        if rtol <= _RTOL_TIGHT or "stagnated" not in str(err):
            raise
        return _periodic_orbit(rhs, y0_guess, period, t0, jac, tol, max_iter,
                               _RTOL_TIGHT, min(atol, _ATOL_TIGHT), max_halvings)


def _periodic_orbit(rhs, y0_guess, period, t0, jac, tol, max_iter, rtol, atol,
                    max_halvings):
    y = np.asarray(y0_guess, dtype=float).ravel().copy()
    n = y.size
    I = np.eye(n)
    yT, M = monodromy(rhs, y, period, t0, jac, rtol, atol)
    r = yT - y
    rn = np.linalg.norm(r)
    it = 0
    best = rn
    n_no_progress = 0
    while rn >= tol:
        if it >= max_iter:
            raise RuntimeError(f"periodic_orbit: no convergence after {it} "
                               f"iterations, ||r|| = {rn:.3e}")
        it += 1
        dy = np.linalg.solve(M - I, -r)
        cap = 2.0 * (1.0 + np.linalg.norm(y))  # limit wild steps near folds
        lam = min(1.0, cap / max(np.linalg.norm(dy), 1e-300))
        accepted = False
        for _ in range(max_halvings + 1):
            y_new = y + lam * dy
            try:
                yT_new, M_new = monodromy(rhs, y_new, period, t0, jac, rtol, atol)
            except RuntimeError:
                lam *= 0.5
                continue
            r_new = yT_new - y_new
            rn_new = np.linalg.norm(r_new)
            if np.isfinite(rn_new) and (rn_new < rn or rn < 1e-8):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            raise RuntimeError(f"periodic_orbit: line search failed at ||r|| = {rn:.3e}")
        y, M, r, rn = y_new, M_new, r_new, rn_new
        if rn < 0.5 * best:
            best = rn
            n_no_progress = 0
        else:
            n_no_progress += 1
            if n_no_progress >= 4 and rn < 1e-8:
                raise RuntimeError(f"periodic_orbit: Newton stagnated at "
                                   f"||r|| = {rn:.3e} (rtol={rtol})")
    mu = np.linalg.eigvals(M)
    mu = mu[np.argsort(-np.abs(mu))]
    info = dict(monodromy=M, multipliers=mu, iterations=it, residual=rn,
                stable=bool(np.all(np.abs(mu) < 1.0)), period=period, t0=t0,
                rtol=rtol)
    return y, info


def orbit_samples(rhs, y0, period, n, t0=0.0, rtol=RTOL, atol=ATOL):
    """``n`` equally spaced samples ``t_j = t0 + j T / n`` (j = 0..n-1).

    Returns ``(t, Y)`` with ``t`` of shape ``(n,)`` and ``Y`` of shape
    ``(n, dim)`` (row j is the state at ``t_j``).  Uses ``t_eval`` so the
    values come from DOP853's dense output at the requested tolerance.
    """
    y0 = np.asarray(y0, dtype=float).ravel()
    t = t0 + period * np.arange(n) / n
    sol = solve_ivp(rhs, (t0, t0 + period), y0, method="DOP853", t_eval=t,
                    rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover
        raise RuntimeError(sol.message)
    return t, sol.y.T.copy()


def orbit_max(rhs, y0, period, t0=0.0, component=0, rtol=RTOL, atol=ATOL):
    """Maximum of ``y[component]`` over one period.

    Local maxima are located as events ``d y_c/dt = rhs(t, y)[c] = 0``
    crossed downwards (root-found on DOP853's dense output); the end points
    are included.  Returns ``(ymax, t_at_max)``.
    """
    y0 = np.asarray(y0, dtype=float).ravel()

    def ev(t, y):
        return float(np.asarray(rhs(t, y), float)[component])

    ev.direction = -1
    sol = solve_ivp(rhs, (t0, t0 + period), y0, method="DOP853", events=ev,
                    rtol=rtol, atol=atol)
    cands = [(y0[component], t0), (sol.y[component, -1], t0 + period)]
    for te, ye in zip(sol.t_events[0], sol.y_events[0]):
        cands.append((ye[component], te))
    return max(cands)


def fourier_coefficients(samples, H):
    """Real Fourier coefficients of one period of a scalar signal.

    ``samples``: n equally spaced samples ``y(t_j)``, ``t_j = j T / n``,
    j = 0..n-1 (one full period, end point excluded); ``n > 2 H`` is needed.
    Returns an array of length ``2 H + 1``:
    ``[c0, c1, s1, c2, s2, ..., cH, sH]`` with
    ``y(t) = c0 + sum_k ck cos(k w t) + sk sin(k w t)``, ``w = 2 pi / T``.
    (Computed with the FFT: exact for band-limited signals with ``H < n/2``.)
    """
    y = np.asarray(samples, dtype=float).ravel()
    n = y.size
    if n <= 2 * H:
        raise ValueError(f"need n > 2H samples (n={n}, H={H})")
    Y = np.fft.rfft(y) / n
    out = np.empty(2 * H + 1)
    out[0] = Y[0].real
    k = np.arange(1, H + 1)
    out[1::2] = 2.0 * Y[k].real
    out[2::2] = -2.0 * Y[k].imag
    return out


# ---------------------------------------------------------------------------
# Duffing oscillator
# ---------------------------------------------------------------------------
def duffing_rhs(zeta, gamma, F, omega):
    """``rhs(t, y)`` for ``x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t)``,
    ``y = (x, v)``."""

    def rhs(t, y):
        x, v = y[0], y[1]
        return np.array([v, F * math.cos(omega * t) - 2.0 * zeta * v - x - gamma * x ** 3])

    return rhs


def duffing_jac(zeta, gamma, F, omega):
    """``jac(t, y)`` (2 x 2) matching :func:`duffing_rhs`."""

    def jac(t, y):
        x = y[0]
        return np.array([[0.0, 1.0], [-1.0 - 3.0 * gamma * x * x, -2.0 * zeta]])

    return jac


def duffing_hb1(zeta, gamma, F, omega):
    """One-harmonic (HB1) approximations ``x ~ a cos(wt) + b sin(wt)``.

    Returns an array of shape ``(k, 2)`` of ``(a, b)`` for the k = 1 or 3
    real solutions of the HB1 amplitude equation
    ``r^2 [(1 - w^2 + 3/4 gamma r^2)^2 + (2 zeta w)^2] = F^2``, sorted by
    increasing amplitude.  Only used to produce initial guesses.
    """
    c = 2.0 * zeta * omega
    d = 1.0 - omega ** 2
    g = 0.75 * gamma
    # rho (g^2 rho^2 + 2 d g rho + d^2 + c^2) - F^2 = 0
    roots = np.roots([g * g, 2 * d * g, d * d + c * c, -F * F])
    rho = np.sort(roots[(np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots))) & (roots.real > 0)].real)
    out = []
    for p in rho:
        K = d + g * p
        den = K * K + c * c
        out.append((F * K / den, F * c / den))
    return np.array(out).reshape(-1, 2)


def duffing_hb1_folds(zeta, gamma, F, omega_range=(0.05, 10.0), n_grid=4000):
    """Frequencies where the HB1 amplitude equation has a double root.

    Returns ``(omegas, ab)``: fold frequencies (descending) and the HB1
    coefficients ``(a, b)`` of the double root.  Only used for guesses.
    """
    from scipy.optimize import brentq

    g = 0.75 * gamma

    def disc(w):
        c = 2.0 * zeta * w
        d = 1.0 - w * w
        A, B, C, D = g * g, 2 * d * g, d * d + c * c, -F * F
        return (18 * A * B * C * D - 4 * B ** 3 * D + B * B * C * C
                - 4 * A * C ** 3 - 27 * A * A * D * D)

    ws = np.linspace(omega_range[0], omega_range[1], n_grid)
    ds = np.array([disc(w) for w in ws])
    folds = []
    for i in range(n_grid - 1):
        if ds[i] == 0.0 or ds[i] * ds[i + 1] < 0:
            folds.append(brentq(disc, ws[i], ws[i + 1], xtol=1e-14))
    folds = sorted(folds, reverse=True)
    ab = []
    for w in folds:
        c = 2.0 * zeta * w
        d = 1.0 - w * w
        # double root: derivative of cubic in rho vanishes
        dr = np.roots([3 * g * g, 4 * d * g, d * d + c * c])
        dr = dr[np.abs(dr.imag) < 1e-9].real
        dr = dr[dr > 0]
        vals = [abs(p * ((d + g * p) ** 2 + c * c) - F * F) for p in dr]
        p = dr[int(np.argmin(vals))]
        K = d + g * p
        den = K * K + c * c
        ab.append((F * K / den, F * c / den))
    return np.array(folds), np.array(ab).reshape(-1, 2)


# --- Duffing in phase time tau = omega t -----------------------------------
# u(tau) = x(tau / omega), w = du/dtau = v / omega:
#     u' = w,   w' = (F cos(tau) - u - gamma u^3) / omega^2 - 2 zeta w / omega.
# The period is 2 pi for every omega, so omega is an ordinary parameter and
# its sensitivity is given by a variational equation.  Integrated together:
#   z[0:2]   state (u, w)
#   z[2:6]   Phi = d(u, w)/d(u0, w0)                    (row major)
#   z[6:8]   s   = d(u, w)/d omega
#   z[8:10]  q   = int u cos(tau), int u sin(tau)         (first harmonic)
#   z[10:16] dq  = d q / d(u0, w0, omega)                 (2 x 3, row major)

def _duffing_tau_rhs(zeta, gamma, F, omega):
    inv2 = 1.0 / (omega * omega)
    inv3 = inv2 / omega
    a11 = -2.0 * zeta / omega
    cos, sin = math.cos, math.sin

    def f(tau, z):
        u, w, p00, p01, p10, p11, s0, s1 = z[:8]
        c = cos(tau)
        sn = sin(tau)
        g = F * c - u - gamma * u * u * u
        a10 = -(1.0 + 3.0 * gamma * u * u) * inv2
        return np.array([
            w, g * inv2 + a11 * w,
            p10, p11, a10 * p00 + a11 * p10, a10 * p01 + a11 * p11,
            s1, a10 * s0 + a11 * s1 - 2.0 * g * inv3 + 2.0 * zeta * w * inv2,
            u * c, u * sn,
            c * p00, c * p01, c * s0,
            sn * p00, sn * p01, sn * s0,
        ])

    return f


def _duffing_tau_field(zeta, gamma, F, omega, tau, y):
    u, w = y
    return np.array([w, (F * math.cos(tau) - u - gamma * u ** 3) / omega ** 2
                     - 2.0 * zeta * w / omega])


def duffing_tau_flow(zeta, gamma, F, omega, y0, phi=0.0, rtol=RTOL, atol=ATOL):
    z0 = np.zeros(16)
    z0[0:2] = y0
    z0[2] = z0[5] = 1.0
    sol = solve_ivp(_duffing_tau_rhs(zeta, gamma, F, omega),
                    (phi, phi + 2.0 * math.pi), z0, method="DOP853",
                    rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover
        raise RuntimeError(sol.message)
    z = sol.y[:, -1]
    return dict(yT=z[0:2].copy(), Phi=z[2:6].reshape(2, 2).copy(),
                s=z[6:8].copy(), q=z[8:10].copy(), dq=z[10:16].reshape(2, 3).copy())


def newton_system(fun, X0, fd_rows, xtol=1e-13, max_iter=40, name="newton"):
    """Damped Newton for ``fun(X) -> (res, Jpart)``.

    ``Jpart`` holds the analytically known rows of the Jacobian; the last
    residual component (a determinant condition) gets its gradient by
    forward differences (``fd_rows`` = index of that component).  Stops when
    ``||dX||_inf <= xtol (1 + ||X||_inf)``, or when the step has stalled at
    the integration noise floor (< 1e-10 relative, no further decrease).
    """
    X = np.asarray(X0, dtype=float).copy()
    m = X.size

    def full(X):
        res, Jp = fun(X)
        J = np.empty((m, m))
        J[:fd_rows] = Jp
        for j in range(m):
            h = 1e-7 * max(1.0, abs(X[j]))
            Xh = X.copy()
            Xh[j] += h
            res_h, _ = fun(Xh)
            J[fd_rows:, j] = (res_h[fd_rows:] - res[fd_rows:]) / h
        return res, J

    res, J = full(X)
    steps = []
    for it in range(1, max_iter + 1):
        dX = np.linalg.solve(J, -res)
        lam = 1.0
        rn = np.linalg.norm(res)
        for _ in range(20):
            Xn = X + lam * dX
            try:
                res_n, J_n = full(Xn)
                ok = np.all(np.isfinite(res_n)) and (np.linalg.norm(res_n) < rn or rn < 1e-8)
            except RuntimeError:
                ok = False
            if ok:
                break
            lam *= 0.5
        X, res, J = Xn, res_n, J_n
        step = lam * np.max(np.abs(dX)) / (1.0 + np.max(np.abs(X)))
        steps.append(step)
        if step <= xtol:
            return X, res, it
        if len(steps) >= 3 and step < 1e-10 and step >= 0.3 * min(steps[:-1]):
            return X, res, it
    raise RuntimeError(f"{name}: no convergence (last rel. step {steps[-1]:.2e}, "
                       f"||res|| = {np.linalg.norm(res):.2e})")


def _tau_to_phys(omega, yu):
    return np.array([yu[0], omega * yu[1]])


def _multipliers(Phi):
    mu = np.linalg.eigvals(Phi)
    return mu[np.argsort(-np.abs(mu))]


def duffing_folds(zeta, gamma, F, omega_guesses=None, y_guesses=None, xtol=1e-13):
    """Exact saddle-node (fold) frequencies of the T-periodic Duffing orbits.

    Method: in phase time ``tau = omega t`` (period fixed to 2 pi, state
    ``(u, w) = (x, v / omega)``) solve the extended 3 x 3 system

        phi(2 pi; u0, w0, omega) - (u0, w0) = 0     (periodicity, 2 eqs)
        det(M(u0, w0, omega) - I)           = 0     (multiplier +1)

    for ``(u0, w0, omega)`` with Newton's method.  The periodicity rows of the
    Jacobian are exact (``[M - I | d phi / d omega]`` from variational and
    parameter-sensitivity equations); the determinant row is a forward
    difference.  ``det(M - I)`` is invariant under the change of coordinates,
    so the condition equals ``det(M_phys - I) = 0`` with ``T = 2 pi / omega``.

    Parameters
    ----------
    omega_guesses : sequence of float or None
        Initial fold frequencies; default: the HB1 folds (descending).
    y_guesses : sequence of (x0, v0) or None
        Initial states at ``t = 0`` (physical coordinates); default: the HB1
        double root at each guess.

    Returns
    -------
    omegas : ndarray (k,)
        Fold frequencies, in the order of the guesses.
    y0s : ndarray (k, 2)
        Orbit states ``(x0, v0)`` at ``t = 0`` at each fold.
    multipliers : ndarray (k, 2)
        Floquet multipliers at each fold (one of them is 1 up to ~1e-10).
    """
    if omega_guesses is None:
        omega_guesses, ab = duffing_hb1_folds(zeta, gamma, F)
        if y_guesses is None:
            y_guesses = [(a, w * b) for (a, b), w in zip(ab, omega_guesses)]
    omega_guesses = np.atleast_1d(np.asarray(omega_guesses, dtype=float))
    if y_guesses is None:
        y_guesses = []
        for w in omega_guesses:
            _, ab = duffing_hb1_folds(zeta, gamma, F, (0.95 * w, 1.05 * w), 200)
            if len(ab) == 0:
                raise ValueError("no y_guess given and no HB1 fold near omega guess")
            y_guesses.append((ab[0, 0], w * ab[0, 1]))
    y_guesses = np.asarray(y_guesses, dtype=float).reshape(-1, 2)

    def fun(X):
        u0, w0, om = X
        fl = duffing_tau_flow(zeta, gamma, F, om, (u0, w0))
        A = fl["Phi"] - np.eye(2)
        res = np.array([fl["yT"][0] - u0, fl["yT"][1] - w0, np.linalg.det(A)])
        Jp = np.column_stack([A, fl["s"]])
        return res, Jp

    omegas, y0s, mus = [], [], []
    for w, (x0, v0) in zip(omega_guesses, y_guesses):
        X, _, _ = newton_system(fun, [x0, v0 / w, w], 2, xtol, name="duffing_folds")
        om = X[2]
        fl = duffing_tau_flow(zeta, gamma, F, om, X[:2])
        omegas.append(om)
        y0s.append(_tau_to_phys(om, X[:2]))
        mus.append(_multipliers(fl["Phi"]))
    return np.array(omegas), np.array(y0s), np.array(mus)


# Second-order flow for the cusp (phase time, as above).  Integrated together:
#   z[0:2]   state (u, w)
#   z[2:6]   Phi = d(u, w)/d(u0, w0)                    (row major)
#   z[6:8]   s   = d(u, w)/d omega
#   z[8:10]  sF  = d(u, w)/d F
#   z[10:16] Psi = d^2(u, w)/d(u0, w0)^2: pairs (00, 01, 11), each (d^2 u, d^2 w)
# The only second derivative of the field is d^2 w'/du^2 = -6 gamma u / omega^2.

def _duffing_tau_rhs2(zeta, gamma, F, omega):
    inv2 = 1.0 / (omega * omega)
    inv3 = inv2 / omega
    a11 = -2.0 * zeta / omega
    cos = math.cos

    def f(tau, z):
        u, w, p00, p01, p10, p11, s0, s1, f0, f1, q0, r0, q1, r1, q2, r2 = z
        c = cos(tau)
        g = F * c - u - gamma * u * u * u
        a10 = -(1.0 + 3.0 * gamma * u * u) * inv2
        b = -6.0 * gamma * u * inv2
        return np.array([
            w, g * inv2 + a11 * w,
            p10, p11, a10 * p00 + a11 * p10, a10 * p01 + a11 * p11,
            s1, a10 * s0 + a11 * s1 - 2.0 * g * inv3 + 2.0 * zeta * w * inv2,
            f1, a10 * f0 + a11 * f1 + c * inv2,
            r0, a10 * q0 + a11 * r0 + b * p00 * p00,
            r1, a10 * q1 + a11 * r1 + b * p00 * p01,
            r2, a10 * q2 + a11 * r2 + b * p01 * p01,
        ])

    return f


def _duffing_tau_flow2(zeta, gamma, F, omega, y0, rtol=RTOL, atol=ATOL):
    z0 = np.zeros(16)
    z0[0:2] = y0
    z0[2] = z0[5] = 1.0
    sol = solve_ivp(_duffing_tau_rhs2(zeta, gamma, F, omega), (0.0, 2.0 * math.pi), z0,
                    method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover
        raise RuntimeError(sol.message)
    z = sol.y[:, -1]
    q = z[10:16].reshape(3, 2)          # q[pair, i] = d^2 y_i / d y0_j d y0_k
    Psi = np.empty((2, 2, 2))            # Psi[i, j, k]
    for (j, k), row in zip(((0, 0), (0, 1), (1, 1)), q):
        Psi[:, j, k] = Psi[:, k, j] = row
    return dict(yT=z[0:2].copy(), Phi=z[2:6].reshape(2, 2).copy(), s=z[6:8].copy(),
                sF=z[8:10].copy(), Psi=Psi)


def _adjugate(A):
    return np.array([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]])


def duffing_hb1_cusp(zeta, gamma):
    """Cusp of the HB1 fold curve in closed form (used as the default guess).

    The HB1 amplitude cubic in ``rho = r^2`` has a triple root where
    ``1 - w^2 = -sqrt(3) 2 zeta w``, i.e. ``w_c = sqrt(3) zeta + sqrt(1 + 3 zeta^2)``,
    ``rho_c = -2 (1 - w_c^2) / (3 g)``, ``F_c = g rho_c^(3/2)`` with ``g = 3 gamma / 4``.
    Returns ``(omega_c, F_c, (a, b))`` (HB1 coefficients of the orbit there).
    """
    if not (zeta > 0 and gamma > 0):
        raise ValueError(f"duffing_hb1_cusp needs zeta > 0 and gamma > 0 (got {zeta}, {gamma})")
    g = 0.75 * gamma
    w = math.sqrt(3.0) * zeta + math.sqrt(1.0 + 3.0 * zeta * zeta)
    d = 1.0 - w * w
    c = 2.0 * zeta * w
    rho = -2.0 * d / (3.0 * g)
    Fc = g * rho ** 1.5
    K = d + g * rho
    den = K * K + c * c
    return w, Fc, (Fc * K / den, Fc * c / den)


def duffing_cusp(zeta, gamma, guess=None, xtol=1e-12):
    """Cusp of the fold curve of the T-periodic Duffing orbits in the (omega, F) plane.

    Two folds (the upper and lower jump frequency of the primary resonance) exist for
    ``F > F_c`` and merge at the cusp ``(omega_c, F_c)``: the smallest forcing at which the
    response is multivalued.  In phase time (state ``(u, w) = (x, v / omega)``, period
    2 pi) Newton's method solves the 4 x 4 system for ``(u0, w0, omega, F)``

        phi(2 pi; u0, w0, omega, F) - (u0, w0) = 0        (periodicity, 2 eqs)
        det(A) = 0,  A = M - I                              (multiplier +1, a fold)
        tr(adj(A) D_u M[r]) = l^T D^2_u phi[r, r] = 0        (the cusp)

    where ``r`` (right) and ``l`` (left null vector) of ``A`` come from its adjugate
    ``adj(A) = r l^T`` (``r`` = one column, kept fixed during the solve).  The last condition
    is the vanishing of the quadratic coefficient of the fold's normal form, equivalently
    ``grad_u det(A) . r = 0``: the tangent of the fold curve in ``(u0, w0, omega, F)`` is
    ``(r, 0, 0)``, so both ``d omega`` and ``d F`` vanish along it and ``F`` is minimal
    there.  ``D^2_u phi`` comes from the second-order variational equations (exact, the
    only second derivative of the field being ``-6 gamma u / omega^2``), ``d phi / dF``
    and ``d phi / d omega`` from the parameter sensitivities; the periodicity rows of the
    Jacobian are exact, the two last rows forward differences.  A small error in the cusp
    condition moves the point along the fold curve, where ``(omega, F)`` vary only
    quadratically: the result's accuracy is that of the fold conditions.

    Parameters
    ----------
    guess : None or (omega, F[, (x0, v0)])
        Starting point; default: the HB1 cusp (:func:`duffing_hb1_cusp`) and its orbit.

    Returns
    -------
    dict with ``omega``, ``F`` (the cusp), ``y0`` = ``(x0, v0)`` (orbit state at ``t = 0``),
    ``multipliers`` (Floquet multipliers; one is 1), ``null`` (the right null vector ``r`` of
    ``M - I`` in physical coordinates, unit length), ``iterations``.
    """
    if not (zeta > 0 and gamma > 0):
        raise ValueError(f"duffing_cusp needs zeta > 0 and gamma > 0 (got {zeta}, {gamma})")
    if guess is None:
        w_g, F_g, (a, b) = duffing_hb1_cusp(zeta, gamma)
        y_g = (a, w_g * b)
    else:
        w_g, F_g = float(guess[0]), float(guess[1])
        if len(guess) > 2:
            y_g = tuple(float(v) for v in guess[2])
        else:
            ab = duffing_hb1_folds(zeta, gamma, F_g, (0.9 * w_g, 1.1 * w_g), 400)[1]
            if len(ab) == 0:
                raise ValueError(f"duffing_cusp: give the orbit (x0, v0) in the guess: HB1 "
                                 f"has no fold near omega = {w_g} at F = {F_g}")
            y_g = (ab[0, 0], w_g * ab[0, 1])
    X0 = np.array([y_g[0], y_g[1] / w_g, w_g, F_g])
    A0 = _duffing_tau_flow2(zeta, gamma, F_g, w_g, X0[:2])["Phi"] - np.eye(2)
    col = int(np.argmax(np.linalg.norm(_adjugate(A0), axis=0)))  # r = column col of adj(A)

    def fun(X):
        u0, w0, om, Fx = X
        fl = _duffing_tau_flow2(zeta, gamma, Fx, om, (u0, w0))
        A = fl["Phi"] - np.eye(2)
        adj = _adjugate(A)
        r = adj[:, col]
        # tr(adj(A) dM[r]),  dM[r]_ij = sum_k Psi_ijk r_k
        cusp = np.einsum("ji,ijk,k->", adj, fl["Psi"], r)
        res = np.array([fl["yT"][0] - u0, fl["yT"][1] - w0, np.linalg.det(A), cusp])
        return res, np.column_stack([A, fl["s"], fl["sF"]])

    X, _, it = newton_system(fun, X0, 2, xtol, name="duffing_cusp")
    u0, w0, om, Fc = X
    fl = _duffing_tau_flow2(zeta, gamma, Fc, om, (u0, w0))
    r = _tau_to_phys(om, _adjugate(fl["Phi"] - np.eye(2))[:, col])
    return dict(omega=om, F=Fc, y0=_tau_to_phys(om, X[:2]),
                multipliers=_multipliers(fl["Phi"]), null=r / np.linalg.norm(r),
                iterations=it)


def duffing_peak(zeta, gamma, F, guess=None, xtol=1e-13):
    """Branch maxima of ``A = max_t x(t)`` and of the first-harmonic magnitude.

    Peak of max x (the brief's method).  In phase time ``tau = omega t`` an
    orbit attaining its maximum ``A`` at ``tau = phi`` passes through
    ``(u, w) = (A, 0)`` there.  For fixed ``A`` the unknowns ``(phi, omega)``
    satisfy the two periodicity equations
    ``R(phi, omega, A) = phi(phi + 2 pi; phi, (A, 0)) - (A, 0) = 0``.  Along
    the branch ``A`` is maximal where the family folds in ``A``, i.e. where
    ``J2 = dR/d(phi, omega)`` is singular.  The 3 x 3 system
    ``[R = 0, det J2 = 0]`` is solved for ``(phi, omega, A)`` by Newton, with
    ``dR/dphi = f(phi, yT) - M f(phi, y0)``, ``dR/domega`` from the parameter
    sensitivity equation, ``dR/dA = M e1 - e1`` (exact) and a forward
    difference for the gradient of ``det J2``.  The solution is checked
    a posteriori: the max of x over the orbit (event location) must equal A.

    Peak of the first-harmonic magnitude ``m = sqrt(c1^2 + s1^2)`` (same
    fold-in-parameter idea, written as a Lagrange condition).  With unknowns
    ``X = (u0, w0, omega)`` at ``tau = 0`` the branch is ``P(X) = 0``
    (periodicity, Jacobian ``[M - I | dphi/domega]``).  ``m`` is stationary
    along the branch iff ``grad m`` lies in the row space of ``dP/dX``, i.e.

        P(X) = 0,     det([dP/dX ; grad m(X)]) = 0.

    ``c1 = (1/pi) int_0^{2pi} u cos(tau)``, ``s1 = (1/pi) int u sin(tau)``
    and their exact gradients are quadratures integrated along with the
    variational equations.

    Parameters
    ----------
    guess : None or (omega, A[, t0])
        Starting point near the peak (t0: time of the maximum, physical
        time).  Default: the HB1 backbone estimate ``A = F / (2 zeta omega)``,
        ``omega^2 = 1 + 3/4 gamma A^2``, ``t0 = pi / (2 omega)``.  The result
        is the *local* branch maximum reached from the guess (primary
        resonance with the default guess).

    Returns
    -------
    dict with keys
        ``A_max``      peak of max_t x(t) along the branch,
        ``omega_A``    frequency where it occurs,
        ``t0_A``       time of the maximum within the orbit (0 <= t0 < T),
        ``y0_A``       orbit state (x0, v0) at t = 0,
        ``mult_A``     Floquet multipliers of that orbit,
        ``H1_max``     peak first-harmonic magnitude sqrt(c1^2 + s1^2),
        ``omega_H1``   frequency where it occurs,
        ``y0_H1``      orbit state (x0, v0) at t = 0,
        ``c1s1_H1``    (c1, s1) of that orbit,
        ``mult_H1``    Floquet multipliers of that orbit.
    """
    if guess is None:
        A = F / (2 * zeta)
        for _ in range(200):
            w = math.sqrt(1.0 + 0.75 * gamma * A * A)
            A = F / (2 * zeta * w)
        guess = (w, A, 0.5 * math.pi / w)
    guess = tuple(float(g) for g in guess)
    w_g, A_g = guess[0], guess[1]
    phi_g = guess[2] * w_g if len(guess) > 2 else 0.5 * math.pi

    # ---- peak of max x ----------------------------------------------------
    def fun_A(X):
        phi, om, A = X
        y0 = np.array([A, 0.0])
        fl = duffing_tau_flow(zeta, gamma, F, om, y0, phi)
        M = fl["Phi"]
        yT = fl["yT"]
        R = yT - y0
        dphi = _duffing_tau_field(zeta, gamma, F, om, phi, yT) - M @ _duffing_tau_field(zeta, gamma, F, om, phi, y0)
        J2 = np.column_stack([dphi, fl["s"]])
        dA = M[:, 0] - np.array([1.0, 0.0])
        res = np.array([R[0], R[1], np.linalg.det(J2)])
        return res, np.column_stack([J2, dA])

    X, _, _ = newton_system(fun_A, [phi_g, w_g, A_g], 2, xtol, name="duffing_peak(A)")
    phi, om_A, A_max = X
    phi = phi % (2 * math.pi)
    # state at tau = 0 from (A, 0) at tau = phi: integrate phi -> 2 pi
    yA = _phys_state_at_zero(zeta, gamma, F, om_A, phi, np.array([A_max, 0.0]))
    rhs = duffing_rhs(zeta, gamma, F, om_A)
    T_A = 2 * math.pi / om_A
    xmax, _ = orbit_max(rhs, yA, T_A)
    if abs(xmax - A_max) > 1e-8 * max(1.0, abs(A_max)):
        raise RuntimeError(f"duffing_peak: extremum found ({A_max}) is not the "
                           f"global max of the orbit ({xmax})")
    _, M_A = monodromy(rhs, yA, T_A, jac=duffing_jac(zeta, gamma, F, om_A))

    # ---- peak of first-harmonic magnitude ---------------------------------
    def fun_H(X):
        u0, w0, om = X
        fl = duffing_tau_flow(zeta, gamma, F, om, (u0, w0))
        Jp = np.column_stack([fl["Phi"] - np.eye(2), fl["s"]])
        c1, s1 = fl["q"] / math.pi
        dc1, ds1 = fl["dq"] / math.pi
        mag = math.hypot(c1, s1)
        gm = (c1 * dc1 + s1 * ds1) / mag
        R = fl["yT"] - np.array([u0, w0])
        return np.array([R[0], R[1], np.linalg.det(np.vstack([Jp, gm]))]), Jp

    Xh, _, _ = newton_system(fun_H, [yA[0], yA[1] / om_A, om_A], 2, xtol,
                              name="duffing_peak(H1)")
    om_H = Xh[2]
    flH = duffing_tau_flow(zeta, gamma, F, om_H, Xh[:2])
    c1, s1 = flH["q"] / math.pi
    return dict(A_max=A_max, omega_A=om_A, t0_A=phi / om_A, y0_A=yA,
                mult_A=_multipliers(M_A),
                H1_max=math.hypot(c1, s1), omega_H1=om_H,
                y0_H1=_tau_to_phys(om_H, Xh[:2]), c1s1_H1=np.array([c1, s1]),
                mult_H1=_multipliers(flH["Phi"]))


def _phys_state_at_zero(zeta, gamma, F, omega, phi, yu):
    """Physical (x, v) at t = 0 of the periodic orbit through ``yu`` at tau = phi."""
    if phi > 0:
        z0 = np.zeros(16)
        z0[0:2] = yu
        sol = solve_ivp(_duffing_tau_rhs(zeta, gamma, F, omega),
                        (phi, 2 * math.pi), z0, method="DOP853", rtol=RTOL, atol=ATOL)
        yu = sol.y[0:2, -1]
    return _tau_to_phys(omega, yu)


def duffing_harmonics(zeta, gamma, F, omega, y0, H, n=None):
    """Fourier coefficients ``[c0, c1, s1, ..., cH, sH]`` of x(t) of the orbit
    through ``y0`` at ``t = 0`` (``n`` samples, default ``max(256, 8H)``)."""
    n = n or max(256, 8 * H)
    _, Y = orbit_samples(duffing_rhs(zeta, gamma, F, omega), y0, 2 * math.pi / omega, n)
    return fourier_coefficients(Y[:, 0], H)


def duffing_periodic_solutions(zeta, gamma, F, omega, grid=5, box=None):
    """All coexisting T-periodic orbits (T = 2 pi / omega) at one frequency.

    Seeds: the HB1 solutions (polished with a full Newton) plus, as a
    safety net, a ``grid x grid`` lattice of initial states ``(x0, v0)``
    covering ``|x0| <= box``, ``|v0| <= omega * box`` (default box: 1.5 x the
    largest HB1 amplitude; cheap Newton, failures ignored).  Each seed is
    polished by :func:`periodic_orbit`; distinct limits are kept.  Orbits with a
    different (sub-harmonic) period are not searched for.

    Returns a list of dicts sorted by increasing ``xmax``, each with
    ``y0`` (state at t = 0), ``xmax`` (max_t x), ``multipliers``, ``stable``.
    """
    rhs = duffing_rhs(zeta, gamma, F, omega)
    jac = duffing_jac(zeta, gamma, F, omega)
    T = 2 * math.pi / omega
    ab = duffing_hb1(zeta, gamma, F, omega)
    seeds = [((a, omega * b), 40, 30) for a, b in ab]
    if box is None:
        box = 1.5 * max(math.hypot(a, b) for a, b in ab)
    if grid:
        for x0 in np.linspace(-box, box, grid):
            for v0 in np.linspace(-omega * box, omega * box, grid):
                seeds.append(((x0, v0), 12, 5))
    found = []
    for s, mi, mh in seeds:
        try:
            y0, info = periodic_orbit(rhs, s, T, jac=jac, max_iter=mi, max_halvings=mh)
        except (RuntimeError, np.linalg.LinAlgError):
            continue
        if any(np.linalg.norm(y0 - f["y0"]) < 1e-6 * (1 + np.linalg.norm(y0)) for f in found):
            continue
        xmax, _ = orbit_max(rhs, y0, T)
        found.append(dict(y0=y0, xmax=xmax, multipliers=info["multipliers"],
                          stable=info["stable"]))
    found.sort(key=lambda d: d["xmax"])
    return found


# ---------------------------------------------------------------------------
# forced van der Pol oscillator
# ---------------------------------------------------------------------------
def vdp_rhs(mu, F, omega):
    """``rhs(t, y)`` for ``x'' = mu (1 - x^2) x' - x + F cos(omega t)``, ``y = (x, v)``."""
    def rhs(t, y):
        x, v = y[0], y[1]
        return np.array([v, mu * (1.0 - x * x) * v - x + F * math.cos(omega * t)])

    return rhs


def vdp_jac(mu, F, omega):
    """``jac(t, y)`` matching :func:`vdp_rhs`."""
    def jac(t, y):
        x, v = y[0], y[1]
        return np.array([[0.0, 1.0], [-2.0 * mu * x * v - 1.0, mu * (1.0 - x * x)]])

    return jac


# van der Pol in phase time tau = omega t, u = x, w = du/dtau = v / omega:
#     u' = w,   w' = mu (1 - u^2) w / omega + (F cos(tau) - u) / omega^2.
# Integrated together:
#   z[0:2]   state (u, w)
#   z[2:6]   Phi = d(u, w)/d(u0, w0)                    (row major)
#   z[6:8]   s   = d(u, w)/d omega
#   z[8:10]  sF  = d(u, w)/d F
#   z[10]    int_0^tau (1 - u^2): Liouville, det Phi(2 pi) = exp(mu / omega * z[10])

def _vdp_tau_rhs(mu, F, omega):
    inv1 = 1.0 / omega
    inv2 = inv1 * inv1
    inv3 = inv2 * inv1
    cos = math.cos

    def f(tau, z):
        u, w, p00, p01, p10, p11, s0, s1, f0, f1 = z[:10]
        c = cos(tau)
        d = 1.0 - u * u
        g = F * c - u
        a10 = -2.0 * mu * u * w * inv1 - inv2
        a11 = mu * d * inv1
        return np.array([
            w, a11 * w + g * inv2,
            p10, p11, a10 * p00 + a11 * p10, a10 * p01 + a11 * p11,
            s1, a10 * s0 + a11 * s1 - mu * d * w * inv2 - 2.0 * g * inv3,
            f1, a10 * f0 + a11 * f1 + c * inv2,
            d,
        ])

    return f


def vdp_tau_flow(mu, F, omega, y0, rtol=RTOL, atol=ATOL):
    z0 = np.zeros(11)
    z0[0:2] = y0
    z0[2] = z0[5] = 1.0
    sol = solve_ivp(_vdp_tau_rhs(mu, F, omega), (0.0, 2.0 * math.pi), z0, method="DOP853",
                    rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover
        raise RuntimeError(sol.message)
    z = sol.y[:, -1]
    return dict(yT=z[0:2].copy(), Phi=z[2:6].reshape(2, 2).copy(), s=z[6:8].copy(),
                sF=z[8:10].copy(), log_det=mu / omega * z[10])


def vdp_hb1(mu, F, omega):
    """One-harmonic (HB1) approximations ``x ~ a cos(wt) + b sin(wt)`` of the forced van der Pol.

    With ``rho = a^2 + b^2``, ``d = 1 - w^2`` and ``c = mu w (1 - rho / 4)`` (the first
    harmonic of ``(1 - x^2) x'`` is ``(1 - rho / 4) x'``): ``d a - c b = F``, ``d b + c a = 0``,
    so ``rho (d^2 + c^2) = F^2``, a cubic in ``rho``.  Returns an array ``(k, 2)`` of
    ``(a, b)`` for its k = 1 or 3 positive roots, by increasing amplitude.  Only used to
    produce initial guesses.
    """
    d = 1.0 - omega * omega
    m2 = (mu * omega) ** 2
    roots = np.roots([m2 / 16.0, -m2 / 2.0, d * d + m2, -F * F])
    rho = np.sort(roots[(np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots))) & (roots.real > 0)].real)
    out = []
    for p in rho:
        c = mu * omega * (1.0 - p / 4.0)
        den = d * d + c * c
        out.append((F * d / den, -F * c / den))
    return np.array(out).reshape(-1, 2)


def _vdp_orbit_guess(mu, F, omega):
    """A T-periodic orbit's state at t = 0 near the amplitude 2 (see :func:`vdp_double_one`)."""
    rhs = vdp_rhs(mu, F, omega)
    jac = vdp_jac(mu, F, omega)
    hb = sorted(vdp_hb1(mu, F, omega), key=lambda ab: abs(math.hypot(*ab) - 2.0))
    seeds = [(a, omega * b) for a, b in hb]
    seeds += [(2.0 * math.cos(p), -2.0 * omega * math.sin(p))
              for p in np.pi * np.array([0.0, -0.25, 0.25, -0.5, 0.5, -0.75, 0.75, 1.0])]
    for y in seeds:
        try:
            return periodic_orbit(rhs, y, 2.0 * math.pi / omega, jac=jac, max_iter=15,
                                  max_halvings=6)[0]
        except (RuntimeError, np.linalg.LinAlgError):
            continue
    raise RuntimeError(f"vdp_double_one: no periodic orbit found at omega = {omega}, F = {F} "
                       f"from x = A cos(omega t + p), A near 2; give y_guess")


def vdp_double_one(mu, omega_guess, F_guess, y_guess=None, xtol=1e-12, rtol=RTOL, atol=ATOL):
    """1:1 resonance of the forced van der Pol oscillator: a double Floquet multiplier +1.

    ``x'' = mu (1 - x^2) x' - x + F cos(omega t)``.  In the ``(omega, F)`` plane the fold
    curve of the T-periodic orbits (``T = 2 pi / omega``) and the Neimark-Sacker curve meet
    at this point (a Bogdanov-Takens point of the period map): there the monodromy matrix
    ``M`` has the double eigenvalue 1 (a Jordan block).  In phase time ``tau = omega t``
    (state ``(u, w) = (x, v / omega)``, period 2 pi) Newton's method solves the 4 x 4 system
    for ``(u0, w0, omega, F)``

        phi(2 pi; u0, w0, omega, F) - (u0, w0) = 0        (periodicity, 2 eqs)
        det(M - I) = 0,   tr(M) - 2 = 0                    (both multipliers 1)

    ``det`` and ``tr`` are invariant under the change of coordinates, so they are those of
    the physical monodromy matrix.  The system is regular at a generic 1:1 resonance (as
    ``f = 0, det J = 0, tr J = 0`` is at a Bogdanov-Takens point of an ODE): the
    periodicity rows of the Jacobian are exact (``[M - I | d phi / d omega | d phi / d F]``
    from variational and parameter-sensitivity equations), the last two rows forward
    differences.  The multipliers themselves are the roots of ``l^2 - tr l + det`` with a
    vanishing discriminant, so an ``eps`` error in ``tr`` or ``det`` splits them by
    ``sqrt(eps)``: expect them to equal 1 only to ~1e-6 while ``omega`` and ``F`` are far
    more accurate (the conditions themselves are regular).  Along the fold curve the second
    multiplier crosses 1 there; along the curve ``det M = 1`` a neutral saddle (real
    ``l, 1/l``) becomes a Neimark-Sacker point (a complex pair on the unit circle).

    For ``mu = 0.2``: ``omega = 0.949341978467``, ``F = 0.192400588349``, agreeing to 5e-14
    with the same conditions at ``rtol = 3e-14``, with ``det M = 1`` from Liouville's integral
    in place of ``det(M - I) = 0``, and with ``tr M = 2`` located along the fold curve
    (tests/reference/check_reference.py); about 1 s.

    Parameters
    ----------
    omega_guess, F_guess : float
        Starting point near the resonance.
    y_guess : None or (x0, v0)
        Orbit state at ``t = 0`` to start from.  Default: a periodic orbit found by
        :func:`periodic_orbit` at ``(omega_guess, F_guess)`` from a harmonic guess
        ``x = A cos(omega t + p)`` with ``A`` near 2 (the free limit cycle's amplitude):
        first the one-harmonic solutions (:func:`vdp_hb1`), nearest to ``A = 2`` first,
        then ``A = 2`` at the phases ``p = 0, -pi/4, pi/4, ..., pi``.  Outside the 1:1
        entrainment region there is no T-periodic orbit near ``A = 2``: a ``RuntimeError``
        then asks for ``y_guess``.
    xtol : float
        Newton's relative step at convergence.
    rtol, atol : float
        Integration tolerances (DOP853).

    Returns
    -------
    dict with ``omega``, ``F`` (the resonance), ``y0`` = ``(x0, v0)`` (orbit state at
    ``t = 0``), ``multipliers`` (both ~1), ``trace``, ``det`` (of ``M``), ``iterations``.
    """
    if not mu > 0:
        raise ValueError(f"vdp_double_one needs mu > 0 (got {mu})")
    if not (omega_guess > 0 and np.isfinite(omega_guess) and np.isfinite(F_guess)):
        raise ValueError(f"vdp_double_one needs a finite omega_guess > 0 and F_guess "
                         f"(got {omega_guess}, {F_guess})")
    w_g, F_g = float(omega_guess), float(F_guess)
    if y_guess is None:
        y_guess = _vdp_orbit_guess(mu, F_g, w_g)
    x0, v0 = (float(v) for v in y_guess)

    def fun(X):
        u0, w0, om, Fx = X
        fl = vdp_tau_flow(mu, Fx, om, (u0, w0), rtol, atol)
        A = fl["Phi"] - np.eye(2)
        res = np.array([fl["yT"][0] - u0, fl["yT"][1] - w0, np.linalg.det(A),
                        np.trace(fl["Phi"]) - 2.0])
        return res, np.column_stack([A, fl["s"], fl["sF"]])

    X, _, it = newton_system(fun, [x0, v0 / w_g, w_g, F_g], 2, xtol, name="vdp_double_one")
    u0, w0, om, Fbt = X
    fl = vdp_tau_flow(mu, Fbt, om, (u0, w0), rtol, atol)
    return dict(omega=om, F=Fbt, y0=_tau_to_phys(om, X[:2]), multipliers=_multipliers(fl["Phi"]),
                trace=float(np.trace(fl["Phi"])), det=float(np.linalg.det(fl["Phi"])),
                iterations=it)


# ---------------------------------------------------------------------------
# gear pair with smoothed backlash
# ---------------------------------------------------------------------------
def _stiffness(omega, kc, ks):
    kc = np.atleast_1d(np.asarray(kc, dtype=float)) if kc is not None else np.zeros(0)
    ks = np.atleast_1d(np.asarray(ks, dtype=float)) if ks is not None else np.zeros(0)
    m = max(kc.size, ks.size)
    kc = np.pad(kc, (0, m - kc.size))
    ks = np.pad(ks, (0, m - ks.size))
    j = np.arange(1, m + 1) * omega

    def k(t):
        return 1.0 + float(kc @ np.cos(j * t) + ks @ np.sin(j * t)) if m else 1.0

    return k


def smoothed_gear_rhs(zeta, F, eta, omega, kc=(), ks=()):
    """``rhs(t, y)`` for the dimensionless gear pair with smoothed backlash

        x'' + 2 zeta x' + k(t) g(x) = F,
        g(x) = x + (sqrt((x - 1)^2 + 4 eta^2) - sqrt((x + 1)^2 + 4 eta^2)) / 2,
        k(t) = 1 + sum_j kc[j] cos((j+1) omega t) + ks[j] sin((j+1) omega t),

    state ``y = (x, v)``.  ``kc``/``ks`` may have different lengths (missing
    entries are zero).  Period of the excitation: ``2 pi / omega``.
    """
    k = _stiffness(omega, kc, ks)
    e2 = 4.0 * eta * eta

    def rhs(t, y):
        x, v = y[0], y[1]
        g = x + 0.5 * (math.sqrt((x - 1.0) ** 2 + e2) - math.sqrt((x + 1.0) ** 2 + e2))
        return np.array([v, F - 2.0 * zeta * v - k(t) * g])

    return rhs


def smoothed_gear_jac(zeta, F, eta, omega, kc=(), ks=()):
    """``jac(t, y)`` matching :func:`smoothed_gear_rhs`."""
    k = _stiffness(omega, kc, ks)
    e2 = 4.0 * eta * eta

    def jac(t, y):
        x = y[0]
        dg = 1.0 + 0.5 * ((x - 1.0) / math.sqrt((x - 1.0) ** 2 + e2)
                          - (x + 1.0) / math.sqrt((x + 1.0) ** 2 + e2))
        return np.array([[0.0, 1.0], [-k(t) * dg, -2.0 * zeta]])

    return jac
