"""ANM continuation: Taylor series steps in a pseudo-arclength, one factorisation per step.

One step from a regular point U0 with previous tangent t_prev (:func:`anm_series`, compiled
inside :func:`anm_steps`, which chains several steps per call):

1. J = dR/dU(U0) (n(2H+1) x n(2H+1)+1), K = [J; t_prev^T], one LU of K.
2. Tangent: K t = e_last, U1 = t/||t||  (orientation kept: t_prev . t = 1 > 0).
3. Orders p = 2..N: K z = [-sum_{k=1}^{p-1} Q(U_k, U_{p-k}); 0], then
   U_p = z - (U1.z / U1.t) t, so that J U_p = rhs and U1 . U_p = 0
   (the path parameter is a = U1 . (U - U0)).
4. Range of validity: a_max = (epsilon / ||U_N||)**(1/(N-1)) (the classical criterion of
   Cochelin et al.; with ||U1|| = 1 it asks the last term a^N U_N to stay below epsilon).

The driver (:func:`continuation`) evaluates the series at a_max, corrects with Newton only when the
residual there exceeds `residual_tol`, cuts the last step exactly at the range boundary, and keeps
every step's series so the branch is a continuous curve (:meth:`anm.Branch.evaluate`).
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import math
import time
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import lu_factor, lu_solve
from scipy.optimize import brentq

from .branch import Branch, Step, horner, series_derivative
from .errors import ConvergenceError, InputError
from .hbm import (HarmonicBalance, Operators, anchor_function, anchor_values,
                  jacobian_matrix, lattice, relative_residual, residual, signals,
                  slot_harmonics, to_coefficients)
from .quadratic import build
from .sparse import SPARSE_MIN_SIZE, sparse_pays
from .system import ContinuationSettings, System

#: Wall time one call of the step kernel aims at (it chains steps up to that; see continuation).
BATCH_TIME = 0.05

#: Launch the next kernel call from the kernel's own end point before the host has looked at
#: the batch (kept only where the host ends the batch exactly there; see continuation).
SPECULATE = True

#: How many times each kernel has been traced (compiled); tests use it to prove no retracing.
TRACES: collections.Counter = collections.Counter()


@functools.partial(jax.jit, static_argnames=("order", "capacity"))
def anm_steps(ops: Operators, U0, t_prev, tolerance, max_step, residual_tol, lo, hi, limit,
              order: int, capacity: int):
    """Up to `limit` (<= `capacity`) consecutive ANM steps from U0, in one compiled call.

    Each step starts where the previous one ended (U(a_max), the unit tangent there), as the
    driver would chain them.  The batch stops after a step that the driver must look at
    itself: not finite, a residual at the end above `residual_tol` (a Newton correction), or a
    parameter range that may leave [lo, hi] (the boundary cut).  Returns (count, clean, U_end,
    tangent, series (capacity, N+1, size), a_max, ok, residual, U_end, unit tangent at the
    end): the first `count` entries of the stacked outputs are valid; `clean` says that the
    last step needs no driver work, and (U_end, tangent) are its end, where the next batch
    starts (the driver launches it before it has looked at this one).  One call and one
    transfer for many steps, so the fixed cost of a call (dispatch, transfer, the driver's
    Python) is shared when steps are cheap.
    """
    TRACES["anm_steps"] += 1
    size = U0.shape[0]
    ks = jnp.arange(order + 1)
    out = (jnp.zeros((capacity, order + 1, size)), jnp.zeros(capacity),
           jnp.zeros(capacity, dtype=bool), jnp.zeros(capacity), jnp.zeros((capacity, size)),
           jnp.zeros((capacity, size)))

    def cond(state):
        i, go, *_ = state
        return go & (i < limit)

    def body(state):
        i, _, U0, t_prev, out = state
        step = anm_series(ops, U0, t_prev, tolerance, max_step, order)
        series, a_max, ok, res, U_end, tangent = step
        lam = series[:, -1]
        reach = jnp.sum(jnp.abs(lam[1:]) * a_max ** ks[1:])
        inside = (lo < lam[0] - reach) & (lam[0] + reach < hi)
        out = tuple(o.at[i].set(v) for o, v in zip(out, step))
        return i + 1, ok & (res <= residual_tol) & inside, U_end, tangent, out

    count, clean, U_end, tangent, out = jax.lax.while_loop(cond, body,
                                                           (0, True, U0, t_prev, out))
    return (count, clean, U_end, tangent, *out)


def anm_series(ops: Operators, U0, t_prev, tolerance, max_step, order: int):
    """Taylor series of the branch through U0 (one step; traced inside :func:`anm_steps`).

    Returns (series (N+1, size), a_max (at most `max_step`), ok (all finite), relative residual
    at the series end, the end U(a_max), the unit tangent there).
    """
    size = U0.shape[0]
    K = jnp.vstack([jacobian_matrix(ops, U0), t_prev[None, :]])
    lu = lu_factor(K)
    t = lu_solve(lu, jnp.zeros(size).at[-1].set(1.0))
    U1 = t / jnp.linalg.norm(t)
    ut = U1 @ t
    series = jnp.zeros((order + 1, size)).at[0].set(U0).at[1].set(U1)

    def body(p, carry):
        series, state = carry
        rhs, rem = _order_rhs(ops, state, p, order)
        z = lu_solve(lu, rhs)
        Up = z - (U1 @ z) / ut * t
        return series.at[p].set(Up), _order_push(ops, state, Up, rem, p, order)

    state = _recursion_start(ops, U0, U1, order)
    series, _ = jax.lax.fori_loop(2, order + 1, body, (series, state))
    return (series, *_series_end(ops, series, ut, tolerance, max_step, order))


# The order recursion, shared by the compiled kernel (anm_series, dense LU) and the host step
# of the sparse solver (sparse_series): K U_p = rhs_p, then U_p -= (U1 . U_p / U1 . t) t.

def _recursion_start(ops: Operators, U0, U1, order: int):
    """State of the order recursion once orders 0 and 1 are known.

    The orders' products involve only the terms with two unknown factors; their factor
    signals are kept per order, order last (the Cauchy sum then reduces a contiguous axis):
    Sa[..., p] (first factors) and Sb[..., order + 1 - p] (second factors, reversed), so that
    sum_k Sa[..., k] * Sb[..., order + 1 - p + k] is the Cauchy product sum_{k=1}^{p-1}
    a_k b_{p-k} (orders 0 and >= p are zero in the buffers).  Anchors: Taylor series of
    B(a) = B(tau=0) and F(a) = f(B(a)) (see anm.recast.Auxiliary).
    """
    ia, ib, Wq = ops.ia[ops.quad], ops.ib[ops.quad], ops.W[ops.quad]
    S1 = signals(ops, U1, 0.0)
    Sa = jnp.zeros((*Wq.shape, order + 1)).at[..., 1].set(S1[ia])
    Sb = jnp.zeros((*Wq.shape, 2 * order + 2)).at[..., order].set(S1[ib])
    _, B0 = anchor_values(ops, U0)
    F0, dF0 = anchor_function(ops, B0)
    _, B1 = anchor_values(ops, U1)
    Bs = jnp.zeros((B0.shape[0], order + 1)).at[:, 0].set(B0).at[:, 1].set(B1)
    Fs = jnp.zeros_like(Bs).at[:, 0].set(F0).at[:, 1].set(dF0 * B1)
    return Sa, Sb, Bs, Fs, dF0


def _order_rhs(ops: Operators, state, p, order: int):
    """[-sum_{k=1}^{p-1} Q(U_k, U_{p-k}); 0] (the anchors' and phase rows set), and the
    anchors' remainder at order p."""
    Sa, Sb, Bs, Fs, _ = state
    Wq, Pq = ops.W[ops.quad], ops.P[:, ops.quad]
    partner = jax.lax.dynamic_slice_in_dim(Sb, order + 1 - p, order + 1, 2)
    # (a matrix-vector product: faster than a sum over the last axis in XLA on CPU)
    prod = ((Sa * partner).reshape(-1, order + 1) @ jnp.ones(order + 1)).reshape(Wq.shape)
    rhs = -to_coefficients(ops, Pq @ (Wq * prod)).reshape(-1)
    rem = jnp.zeros(0)
    if ops.anc_row.shape[0]:                           # static: no anchor work without them
        ks = jnp.arange(order + 1)
        mask = ((ks >= 1) & (ks <= p - 1)).astype(rhs.dtype)
        rem = anchor_remainder(ops, p, Bs, Fs, mask, ks, order)
        rhs = rhs.at[ops.anc_row].set(rem)
    if ops.ph_row.shape[0]:
        rhs = rhs.at[ops.ph_row].set(0.0)
    return jnp.concatenate([rhs, jnp.zeros(1)]), rem


def _order_push(ops: Operators, state, Up, rem, p, order: int):
    """The recursion's state with order p (U_p) added."""
    Sa, Sb, Bs, Fs, dF0 = state
    if ops.anc_row.shape[0]:
        _, Bp = anchor_values(ops, Up)
        Bs, Fs = Bs.at[:, p].set(Bp), Fs.at[:, p].set(dF0 * Bp + rem)
    S = signals(ops, Up, 0.0)
    ia, ib = ops.ia[ops.quad], ops.ib[ops.quad]
    return Sa.at[..., p].set(S[ia]), Sb.at[..., order + 1 - p].set(S[ib]), Bs, Fs, dF0


def _series_end(ops: Operators, series, ut, tolerance, max_step, order: int):
    """(a_max, ok, relative residual at the end, U(a_max), unit tangent there) of a series."""
    ks = jnp.arange(order + 1)
    a_max = (tolerance / jnp.linalg.norm(series[order])) ** (1.0 / (order - 1))
    a_max = jnp.minimum(a_max, max_step)
    ok = jnp.all(jnp.isfinite(series)) & jnp.isfinite(ut)
    powers = a_max ** ks                       # the terms decrease along the range: summed
    U_end = powers @ series                     # directly, as accurate as Horner here
    tangent = (ks[1:] * powers[:-1]) @ series[1:]
    tangent = tangent / jnp.linalg.norm(tangent)
    return a_max, ok, relative_residual(ops, U_end), U_end, tangent


@functools.partial(jax.jit, static_argnames="order")
def _host_start(ops: Operators, U0, U1, order: int):
    TRACES["sparse_start"] += 1
    state = _recursion_start(ops, U0, U1, order)
    return state, _order_rhs(ops, state, 2, order)


@functools.partial(jax.jit, static_argnames="order", donate_argnums=1)
def _host_next(ops: Operators, state, Up, rem, p, order: int):
    TRACES["sparse_order"] += 1
    state = _order_push(ops, state, Up, rem, p, order)
    return state, _order_rhs(ops, state, p + 1, order)


_host_end = jax.jit(_series_end, static_argnames="order")


def sparse_series(hb: HarmonicBalance, U0, t_prev, tolerance, max_step, order: int):
    """One ANM step as :func:`anm_series`, with a sparse LU on the host (anm.sparse): the
    Jacobian is assembled and the orders' products computed by compiled functions, the
    factorisation and back-substitutions by SuperLU, the order loop in Python (its overhead is
    small against the LU of the large systems this solver is for).  Returns numpy arrays."""
    ops = hb.ops
    U0 = np.asarray(U0, dtype=float)
    pattern = hb.jacobian_pattern
    lu = pattern.factor(pattern.matrix(ops, U0), t_prev)
    e = np.zeros(hb.size)
    e[-1] = 1.0
    t = lu.solve(e)
    U1 = t / np.linalg.norm(t)
    ut = U1 @ t
    series = np.zeros((order + 1, hb.size))
    series[0], series[1] = U0, U1
    state, (rhs, rem) = _host_start(ops, U0, U1, order)
    for p in range(2, order + 1):
        z = lu.solve(np.asarray(rhs))
        series[p] = z - (U1 @ z) / ut * t
        if p < order:
            state, (rhs, rem) = _host_next(ops, state, series[p], rem, p, order)
    a_max, ok, res, U_end, tangent = jax.device_get(_host_end(ops, series, ut, tolerance,
                                                              max_step, order))
    return series, a_max, ok, res, U_end, tangent


def anchor_remainder(ops: Operators, p, Bs, Fs, mask, ks, order):
    """Order-p coefficient of f(B(a)) minus its part f'(B0) B_p, from the orders below p.

    Classical recurrences of the elementary functions' ODEs in the path parameter:
    exp F' = F B';  sin/cos S' = C B', C' = -S B';  tanh F' = (1 - F^2) B';
    log B F' = B';  pow B F' = q F B'.
    """
    if ops.anc_row.shape[0] == 0:
        return jnp.zeros(0)
    k, q = ops.anc_kind[:, None], ops.anc_p[:, None]
    Fp = Fs[:, jnp.clip(p - ks, 0, order)]            # F_{p-j}
    Gp = Fs[ops.anc_partner][:, jnp.clip(p - ks, 0, order)]
    jB = ks * Bs * mask                                # j B_j, j = 1..p-1
    # tanh: G = 1 - F^2, G_m = delta_m0 - sum_i F_i F_{m-i}, needed for m = p - j
    conv = jnp.einsum("ai,aim->am", Fs, Fs[:, jnp.clip(ks[None, :] - ks[:, None], 0, order)]
                      * (ks[None, :] >= ks[:, None]))
    Gt = (ks == 0) - conv
    Gtp = Gt[:, jnp.clip(p - ks, 0, order)]
    B0 = jnp.where(Bs[:, :1] == 0, 1.0, Bs[:, :1])
    rem = jnp.select(
        [k == 0, k == 2, k == 3, k == 4, k == 1],
        [jnp.sum(jB * Fp, 1, keepdims=True) / p,
         jnp.sum(jB * Gp, 1, keepdims=True) / p,
         -jnp.sum(jB * Gp, 1, keepdims=True) / p,
         jnp.sum(jB * Gtp, 1, keepdims=True) / p,
         -jnp.sum((p - ks) * Bs * mask * Fp, 1, keepdims=True) / (p * B0)],
        jnp.sum((q * ks - (p - ks)) * Bs * mask * Fp, 1, keepdims=True) / (p * B0))
    return rem[:, 0]


@jax.jit
def newton(ops: Operators, U_guess, direction, tol, max_iter):
    """Newton on [R(U) = 0, direction . (U - U_guess) = 0].

    With ``direction = e_lambda`` this solves at fixed lambda (the start point); with the branch
    tangent it corrects a step end point orthogonally to the branch.  `tol` is relative to the
    size of the equations' terms (:func:`anm.hbm.term_scale`).
    Returns (U, iterations, relative residual).
    """
    TRACES["newton"] += 1

    def cond(state):
        it, U, res, step = state
        return (it < max_iter) & (res > tol) & jnp.isfinite(res) & (step > 0.0)

    def body(state):
        it, U, _, _ = state
        K = jnp.vstack([jacobian_matrix(ops, U), direction[None, :]])
        rhs = jnp.concatenate([-residual.__wrapped__(ops, U),
                               jnp.atleast_1d(direction @ (U_guess - U))])
        dU = jnp.linalg.solve(K, rhs)
        U = U + dU
        return it + 1, U, relative_residual(ops, U), jnp.linalg.norm(dU)

    res0 = relative_residual(ops, U_guess)
    it, U, res, _ = jax.lax.while_loop(cond, body, (0, U_guess, res0, jnp.inf))
    return U, it, res


def sparse_newton(hb: HarmonicBalance, U_guess, direction, tol, max_iter):
    """:func:`newton` with the sparse LU on the host (anm.sparse, bordered by `direction`):
    the same iteration and stops, for the balances whose steps take the sparse path, so that
    no dense Jacobian is ever formed for them.  Returns numpy (U, iterations, residual)."""
    ops, pattern = hb.ops, hb.jacobian_pattern
    U_guess = np.asarray(U_guess, dtype=float)
    direction = np.asarray(direction, dtype=float)
    U, it, step = U_guess.copy(), 0, np.inf
    res = float(_relative_residual(ops, jnp.asarray(U)))
    while it < max_iter and res > tol and np.isfinite(res) and step > 0.0:
        rhs = np.r_[-np.asarray(residual(ops, jnp.asarray(U))), direction @ (U_guess - U)]
        dU = pattern.factor(pattern.matrix(ops, U), direction).solve(rhs)
        U = U + dU
        it += 1
        res = float(_relative_residual(ops, jnp.asarray(U)))
        step = float(np.linalg.norm(dU))
    return U, it, res


def _newton(hb: HarmonicBalance, linear: str, U_guess, direction, tol, max_iter):
    """Newton with the linear solver of the steps ("dense": compiled, "sparse": on the host)."""
    if linear == "sparse":
        return sparse_newton(hb, U_guess, direction, tol, max_iter)
    return newton(hb.ops, jnp.asarray(U_guess), jnp.asarray(direction), tol, max_iter)


# --------------------------------------------------------------------------------------------


def initial_vector(hb: HarmonicBalance, guess: Mapping | None, lam: float,
                   parameters: Mapping[str, float] | None = None) -> np.ndarray:
    """U from an initial guess mapping (unknown -> mean value or {c0, c1, s1, ...}); the
    auxiliaries of the recast are evaluated from their explicit definitions on that guess."""
    U = np.zeros(hb.size)
    U[-1] = lam
    for var, val in (guess or {}).items():
        items = {"c0": val} if not isinstance(val, Mapping) else val
        for coeff, v in items.items():
            k = int(coeff[1:])
            if k > hb.H_full or k % hb.stride:   # off a lattice only when zero (choose_stride)
                continue
            U[hb.index(var, coeff)] = float(v)
    values = {**hb.qs.parameters, **(parameters or {})}
    if hb.qs.phase is not None:
        free = hb.qs.variables[hb.qs.phase[0]]
        if not (guess or {}).get(free):
            U[hb.index(free, "c0")] = float(values[free])
    # the velocity of an x'' equation, when not guessed, follows from the guess of x
    from .hbm import derivative_matrix

    omega = lam if hb.qs.parameter == "omega" else float(values.get("omega", 1.0))
    D = derivative_matrix(hb.H) * hb.stride * omega / hb.qs.period
    w = 2 * hb.H + 1
    for var in hb.qs.variables:
        base = var[:-4]
        if var.endswith("_dot") and base in hb.qs.variables and var not in (guess or {}):
            i, j = hb.qs.variables.index(var), hb.qs.variables.index(base)
            U[i * w:(i + 1) * w] = D @ U[j * w:(j + 1) * w]
    fill_auxiliaries(hb, U, parameters)
    return U


def fill_auxiliaries(hb: HarmonicBalance, U: np.ndarray, parameters=None) -> None:
    """Set the auxiliaries' coefficients in U from their definitions and the natural unknowns."""
    qs = hb.qs
    if not qs.auxiliaries and not qs.definitions:
        return
    from .recast import evaluate_auxiliaries

    E, _, A, tau = hb.fourier()
    X = U[:-1].reshape(hb.n, -1)
    values = {**qs.parameters, **(parameters or {})}
    values[qs.parameter] = U[-1]
    for i, var in enumerate(qs.variables[:qs.n_natural]):
        values[var] = E @ X[i]
    m = np.arange(1, 4 * hb.H_full + qs.max_forcing_harmonic + 2)
    for k in m:
        values[f"cos#{k}"] = np.cos(k * tau)
        values[f"sin#{k}"] = np.sin(k * tau)
    samples = evaluate_auxiliaries((*qs.definitions, *qs.auxiliaries), values)
    for name, v in samples.items():
        i = qs.variables.index(name)
        X[i] = A @ np.broadcast_to(v, tau.shape)
    U[:-1] = X.reshape(-1)


def choose_stride(qs, H: int, solver: str = "auto", guess: Mapping | None = None,
                  U_start=None) -> int:
    """The harmonic lattice a continuation solves (see :func:`anm.hbm.lattice`): the system's
    lattice g, reduced to the harmonics the start guess or `U_start` (full layout) holds, when
    `solver` is "auto" and at least harmonic g is kept; else 1 (all harmonics)."""
    g = lattice(qs) if solver == "auto" else 1
    if g <= 1 or H < g:
        return 1
    present = []
    for val in (guess or {}).values():
        if isinstance(val, Mapping):
            present += [int(c[1:]) for c, v in val.items() if float(v) != 0.0]
    if U_start is not None:
        X = np.asarray(U_start, dtype=float)[:-1].reshape(qs.n, 2 * H + 1)
        mag = np.max(np.abs(X), axis=0)
        harm = slot_harmonics(H)
        present += list(harm[mag > 1e-13 * max(float(mag.max()), 1e-300)])
    for k in present:
        if k <= H:
            g = math.gcd(g, int(k))
    return g if g > 1 and H >= g else 1


def harmonic_balance(qs, H: int, solver: str = "auto", guess=None, U_start=None,
                     stride: int | None = None) -> HarmonicBalance:
    """The harmonic balance a continuation solves: strided on the system's harmonic lattice
    where it applies (:func:`choose_stride`), or a given `stride`."""
    if stride is None:
        stride = choose_stride(qs, H, solver, guess, U_start)
    return HarmonicBalance.build(qs, H, stride=stride)


def _full_vector(qs, H: int, U, what: str) -> np.ndarray:
    """`U` as a float vector of the full layout (n unknowns x 2H+1 coefficients + the
    parameter), or an InputError saying what was expected."""
    U = np.array(U, dtype=float).reshape(-1)
    full = qs.n * (2 * H + 1) + 1
    if U.shape != (full,):
        raise InputError(f"{what} has {U.size} entries, expected {full} ({qs.n} unknowns x "
                         f"{2 * H + 1} coefficients + the parameter)")
    return U


def linear_solver(hb: HarmonicBalance, solver: str = "auto") -> str:
    """How the steps factor their matrix: "sparse" (anm.sparse: on the host, bordered or
    condensed) for `solver: sparse`, and for "auto" where the size and the structural density
    of the Jacobian, or its condensation, make it pay (:func:`anm.sparse.sparse_pays`); else
    "dense" (the compiled kernel's LU).  The pattern is found only from SPARSE_MIN_SIZE
    unknowns."""
    if solver == "sparse":
        return "sparse"
    if solver != "auto" or hb.size < SPARSE_MIN_SIZE:
        return "dense"
    pattern = hb.jacobian_pattern
    pays = sparse_pays(hb.size, pattern.density, pattern.condensed_share())
    return "sparse" if pays else "dense"


def solver_summary(hb: HarmonicBalance, linear: str = "dense") -> str:
    """One line saying how the steps are solved (for summaries and the HDF5 file)."""
    full = hb.full_size
    if linear == "sparse":
        pattern = hb.jacobian_pattern
        lu = (f"sparse LU of {hb.size} unknowns, {100 * pattern.density:.1f} % of the "
              f"Jacobian nonzero, {pattern.describe()}")
    else:
        lu = f"dense LU of {hb.size} unknowns"
    if hb.stride == 1:
        return (f"dense LU of the full Jacobian ({full} unknowns)" if linear == "dense"
                else f"{lu}: every harmonic")
    return (f"harmonic lattice of {hb.stride}: harmonics 0, {hb.stride}, ..., "
            f"{hb.stride * hb.H} solved, the others exactly zero; {lu} instead of {full}")


def solve_start(hb: HarmonicBalance, settings: ContinuationSettings, guess=None,
                U_guess=None, linear: str = "dense") -> tuple[np.ndarray, int]:
    """Newton at lambda = start from a guess (default: zero, so the first step is the linear
    response), with the steps' linear solver `linear`.  Raises :class:`ConvergenceError` with
    the residual and what to try."""
    if U_guess is None:
        U = initial_vector(hb, guess, settings.start)
    else:
        U = np.array(U_guess, dtype=float).reshape(-1)
        if U.shape != (hb.size,):
            raise InputError(f"the start vector has {U.size} entries, expected {hb.size} "
                             f"({hb.n} unknowns x {2 * hb.H + 1} coefficients + the parameter)")
        U[-1] = settings.start
    e_lam = np.zeros(hb.size)
    e_lam[-1] = 1.0
    Uc, it, res = _newton(hb, linear, U, e_lam, settings.newton_tol,
                          max(50, settings.max_newton))
    res, it = float(res), int(it)
    accept = max(settings.newton_tol * 10, 1e-10)
    if not np.isfinite(res) or res > accept:
        what = ("the Jacobian is singular or the iteration diverged" if not np.isfinite(res)
                else f"relative residual {res:.3g} after {it} Newton iterations")
        raise ConvergenceError(
            f"the start point at {settings.parameter} = {settings.start:g} did not converge "
            f"({what}). Try: an `initial_guess` (unknowns defined by v*v = ... need a nonzero "
            "guess of the right sign), a start value where the response is nearly linear, "
            "more harmonics, or a smaller forcing")
    return np.asarray(Uc), it


def periodic_solution(system: System, U_guess=None, **overrides) -> np.ndarray:
    """The periodic solution at ``lambda = start`` (Newton at fixed parameter), as a U vector.

    `U_guess`: a full vector in the HBM layout (e.g. a branch point, to polish it); default: the
    system's initial guess.  `overrides`: ``harmonics=`` and continuation settings (e.g.
    ``start=1.2`` for the parameter value).
    """
    if U_guess is not None and "start" not in overrides:
        overrides["start"] = float(np.asarray(U_guess)[-1])
    if system.continuation is not None and "start" in overrides and "end" not in overrides \
            and overrides["start"] == system.continuation.end:
        overrides["end"] = overrides["start"] + 1.0    # only the start value matters here
    system = _with_overrides(system, overrides)
    qs = build(system)
    if U_guess is not None:
        U_guess = _full_vector(qs, system.harmonics, U_guess, "U_guess")
        U_guess[-1] = system.continuation.start
    hb = harmonic_balance(qs, system.harmonics, system.continuation.solver,
                          system.initial_guess, U_guess)
    if U_guess is not None:
        U_guess = hb.compress(U_guess)
    return hb.expand(solve_start(hb, system.continuation, system.initial_guess, U_guess,
                                 linear_solver(hb, system.continuation.solver))[0])


def _with_overrides(system: System, overrides: dict) -> System:
    overrides = dict(overrides)
    harmonics = overrides.pop("harmonics", None)
    changes = {}
    if harmonics is not None:
        changes["harmonics"] = harmonics
    if overrides:
        unknown = set(overrides) - {f.name for f in dataclasses.fields(ContinuationSettings)}
        if unknown:
            raise InputError(f"unknown continuation option(s): {', '.join(sorted(unknown))}")
        changes["continuation"] = overrides
    system = system.replace(**changes) if changes else system
    if system.continuation is None:
        raise InputError("no continuation settings: give parameter, start and end",
                         source=system.source)
    return system


def _boundary_cut(lam_coeffs, a_max, lo, hi, span):
    """Smallest a in (0, a_max] where lambda(a) leaves [lo, hi], or None."""
    reach = np.sum(np.abs(lam_coeffs[1:]) * a_max ** np.arange(1, len(lam_coeffs)))
    if lo < lam_coeffs[0] - reach and lam_coeffs[0] + reach < hi:
        return None                     # |lambda(a) - lambda(0)| <= reach on the whole step
    grid = np.linspace(0.0, a_max, 257)[1:]
    lam = np.polynomial.polynomial.polyval(grid, lam_coeffs)
    slack = 1e-13 * span
    out = (lam < lo - slack) | (lam > hi + slack)
    if not out.any():
        return None
    j = int(np.argmax(out))
    bound = hi if lam[j] > hi else lo
    a_left = grid[j - 1] if j > 0 else 0.0
    f = lambda a: np.polynomial.polynomial.polyval(a, lam_coeffs) - bound  # noqa: E731
    if f(a_left) * f(grid[j]) > 0:
        return grid[j]
    return brentq(f, a_left, grid[j], xtol=1e-15, rtol=1e-15)


def continuation(system: System, *, progress: bool = False,
                 callback: Callable[[Step], None] | None = None, U_start=None,
                 stride: int | None = None, **overrides) -> Branch:
    """Continue the periodic solutions of `system` over its continuation range.

    Parameters
    ----------
    system: the system (its ``continuation`` settings are used, updated by `overrides`).
    progress: show a progress bar (parameter value and step count) on stderr.
    callback: called with each finished :class:`Step` (e.g. to write results incrementally).
    U_start: a full start vector (same layout as the HBM unknowns) instead of Newton from
        ``system.initial_guess``.
    stride: the harmonic lattice to solve (default: chosen by the ``solver`` setting, see
        :func:`choose_stride`); the branch is in the full layout of H harmonics either way.
    overrides: ``harmonics=`` and any field of :class:`ContinuationSettings`
        (``parameter, start, end, order, tolerance, max_steps, ...``).

    Returns
    -------
    Branch -- also when the continuation stops early (singular Jacobian, step collapse,
    Ctrl-C): ``branch.status`` and ``branch.message`` say why, and the points computed so far are
    kept.  Bad input raises :class:`InputError`, a start point that does not converge
    :class:`ConvergenceError`.
    """
    system = _with_overrides(system, overrides)
    settings = system.continuation
    qs = build(system, settings.parameter)
    if U_start is not None:
        U_start = _full_vector(qs, system.harmonics, U_start, "the start vector")
    hb = harmonic_balance(qs, system.harmonics, settings.solver, system.initial_guess,
                          U_start, stride)
    if U_start is not None:
        U_start = hb.compress(U_start)
    if not any(t.trig for t in qs.terms) and qs.phase is None:
        import warnings

        warnings.warn(f"{system.name}: no equation depends on time (an autonomous system): its "
                      "periodic solutions (limit cycles) need `autonomous: true` (omega an "
                      "unknown with a phase condition); this continuation follows the solution "
                      "the start point converges to (typically an equilibrium)",
                      stacklevel=2)
    wall0 = time.perf_counter()
    linear = linear_solver(hb, settings.solver)
    U0, start_iters = solve_start(hb, settings, system.initial_guess, U_start, linear)

    lo, hi = sorted((settings.start, settings.end))
    span = hi - lo
    direction = np.sign(settings.end - settings.start)
    t_prev = np.zeros(hb.size)
    t_prev[-1] = direction
    steps: list[Step] = []
    stats = {"newton_corrections": 0, "newton_iterations": 0, "start_newton_iterations":
             start_iters, "stride": hb.stride}
    status, message = "max_steps", f"stopped after max_steps = {settings.max_steps} steps"
    bar = _progress_bar(progress, settings)
    s0 = 0.0
    starts = np.empty((64, hb.size))

    def take(series, a_max, ok, res, U_a, t_a):
        """Finish one kernel step (cut, correct, record); (status, message) if it ends the
        branch, else None, with U0 and t_prev moved to its end."""
        nonlocal U0, t_prev, s0, starts
        if not ok:
            return "singular", (f"the Jacobian is singular at {settings.parameter} = "
                                f"{U0[-1]:.10g} (a bifurcation point exactly on the step "
                                "start?); the branch so far is kept: restart slightly beside "
                                "this point or change `tolerance`")
        a_kernel = a_max = float(a_max)
        cut = _boundary_cut(series[:, -1], a_max, lo, hi, span)
        if cut is not None:
            a_max, res, U_a = cut, None, None
        step, U_end, ok, iters = _finish_step(hb, series, a_max, s0, settings, res,
                                              fixed_lambda=cut is not None, U_end=U_a,
                                              linear=linear)
        if not ok:
            return "correction_failed", (
                f"Newton could not correct the step end near {settings.parameter} = "
                f"{U0[-1]:.10g}; the branch so far is kept: try a smaller `tolerance` or a "
                "larger `order`")
        stats["newton_iterations"] += iters
        stats["newton_corrections"] += step.corrected
        if hb.stride > 1:
            step = dataclasses.replace(step, U_end=hb.expand(step.U_end), slots=hb.slots,
                                       full_size=hb.full_size)
        steps.append(step)
        if len(steps) > len(starts):                    # the step starts, one row each
            starts = np.concatenate([starts, np.empty_like(starts)])
        starts[len(steps) - 1] = series[0]
        if callback is not None:
            callback(step)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{settings.parameter}={U_end[-1]:.6g}")
        s0 += step.length
        if cut is not None and step.length == a_max:
            end = abs(U_end[-1] - settings.end) <= abs(U_end[-1] - settings.start)
            return ("end" if end else "start"), (
                f"reached {settings.parameter} = {U_end[-1]:.10g} "
                f"({'the end' if end else 'back at the start'} of the range)")
        if _returned(steps, starts, U_end):
            return "closed", (f"the branch returned to a point it had already passed near "
                              f"{settings.parameter} = {U_end[-1]:.10g} (a closed loop: an "
                              "isola, or a loop entered at a branch point); stopped after one "
                              "turn")
        if step.length < settings.min_step:
            return "step_collapsed", (f"the step length collapsed to {step.length:.3g} near "
                                      f"{settings.parameter} = {U_end[-1]:.10g} (a singular "
                                      "point?); the branch so far is kept")
        if step.length == a_kernel:
            t_prev = t_a                      # the kernel's unit tangent at the step end
        else:
            tangent = horner(series_derivative(series), step.length)
            t_prev = tangent / np.linalg.norm(tangent)
        U0 = U_end
        return None

    # several steps per kernel call when steps are cheap: as many as take about BATCH_TIME
    # (measured on the previous call), so that progress and Ctrl-C stay responsive; the next
    # call is launched from the kernel's own end point before the host looks at this batch
    # (its steps' Python runs while the device computes), and kept if the host ends the batch
    # exactly there (no cut, correction or stop): the same steps as one call at a time
    capacity = max(1, min(32, 2 ** 17 // ((settings.order + 1) * hb.size)))

    def launch(U, t, n):
        if linear == "sparse":             # one step, on the host, in the kernel's layout
            step = sparse_series(hb, U, t, settings.tolerance, settings.max_step,
                                 settings.order)
            return (1, False, step[4], step[5], *(np.asarray(v)[None] for v in step))
        return anm_steps(hb.ops, U, t, settings.tolerance, settings.max_step,
                         settings.residual_tol, lo, hi, n, order=settings.order,
                         capacity=capacity)

    try:
        pending, t_call = launch(U0, t_prev, 1), time.perf_counter()
        while True:
            count, clean, U_last, t_last, *batch = jax.device_get(pending)
            count = int(count)
            per_step = (time.perf_counter() - t_call) / max(count, 1)
            limit = max(1, min(capacity, int(BATCH_TIME / per_step)))
            ahead = min(limit, settings.max_steps - len(steps) - count)
            speculative = None
            if SPECULATE and clean and ahead > 0:
                speculative = launch(pending[2], pending[3], ahead)
            t_call = time.perf_counter()
            stop = None
            for j in range(count):
                stop = take(*(b[j] for b in batch))
                if stop is not None:
                    break
            if stop is not None:
                status, message = stop
                break
            if len(steps) >= settings.max_steps:
                break
            if (speculative is not None and np.array_equal(U0, U_last)
                    and np.array_equal(t_prev, t_last)):
                pending = speculative
            else:
                pending = launch(U0, t_prev, min(limit, settings.max_steps - len(steps)))
                t_call = time.perf_counter()
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted by the user; the branch so far is kept"
    except Exception as exc:  # noqa: BLE001 - never lose the steps already computed
        status = "error"
        message = (f"stopped by an error after {len(steps)} steps ({type(exc).__name__}: "
                   f"{exc}); the branch so far is kept")
    finally:
        if bar is not None:
            bar.close()
    stats["steps"] = len(steps)
    stats["solver"] = solver_summary(hb, linear)   # after the steps: the sparse LU's ordering
    stats["wall_time"] = time.perf_counter() - wall0
    return Branch.from_steps(system=system, variables=qs.variables, H=hb.H_full,
                             parameter=settings.parameter, steps=steps,
                             start=hb.expand(U0) if not steps else steps[0].U0,
                             status=status, message=message, stats=stats, stride=hb.stride)


def _returned(steps, starts, U_end) -> bool:
    """Whether the branch runs again along a part it has already traced: the end point lies
    within half a step of an earlier step start (not among the last few) and the two tangents
    point the same way.  `starts`: the steps' start points (solved layout, like U_end), one row
    per step."""
    if len(steps) < 8:
        return False
    earlier = starts[:len(steps) - 4]
    # a start within half a step has its parameter within half a step: look only at those
    near = np.flatnonzero(np.abs(earlier[:, -1] - U_end[-1]) <= 0.5 * steps[-1].length)
    if near.size == 0:
        return False
    d = np.linalg.norm(earlier[near] - U_end, axis=1)
    i = int(np.argmin(d))
    k = int(near[i])
    if d[i] > 0.5 * min(steps[k].length, steps[-1].length):
        return False
    t_now = horner(series_derivative(steps[-1].series), steps[-1].length)  # solved layout
    t_then = steps[k].series[1]
    cos = t_now @ t_then / (np.linalg.norm(t_now) * np.linalg.norm(t_then))
    return bool(cos > 0.99)


def _finish_step(hb, series, a_max, s0, settings, res=None, fixed_lambda=False, U_end=None,
                 linear="dense"):
    """End point of a step: evaluate, correct only if needed; halve the step if Newton fails.
    `res`, `U_end`: the relative residual and the series at `a_max` if already known;
    `fixed_lambda`: correct at the end's parameter value (the last step, cut at the range
    boundary) instead of orthogonally; `linear`: the steps' linear solver, Newton's too."""
    for _ in range(6):
        if U_end is None:
            U_end = horner(series, a_max)
        if res is None:
            res = float(_relative_residual(hb.ops, jnp.asarray(U_end)))
        if res <= settings.residual_tol:
            return Step(series=series, length=a_max, s0=s0, corrected=False,
                        residual=res, U_end=U_end), U_end, True, 0
        if fixed_lambda:
            direction = np.zeros(hb.size)
            direction[-1] = 1.0
        else:
            tangent = horner(series_derivative(series), a_max)
            direction = tangent / np.linalg.norm(tangent)
        Uc, it, rc = _newton(hb, linear, U_end, direction, settings.newton_tol,
                             settings.max_newton)
        rc = float(rc)
        if np.isfinite(rc) and rc <= max(settings.newton_tol * 10, 1e-10):
            Uc = np.asarray(Uc)
            return Step(series=series, length=a_max, s0=s0, corrected=True, residual=res,
                        U_end=Uc), Uc, True, int(it)
        a_max *= 0.5
        res = U_end = None
    return None, None, False, 0


_relative_residual = jax.jit(relative_residual)


def _progress_bar(enabled, settings):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc="anm continue", unit="step", leave=False,
                dynamic_ncols=True)
