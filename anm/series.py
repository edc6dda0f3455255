"""The ANM step: the Taylor series of the branch through a point, one factorisation per step.

One step from a regular point U0 with previous tangent t_prev (:func:`anm_series`, compiled
inside :func:`anm_steps`, which chains several steps per call; :func:`host_series` is the same
step for a linear solver that runs on the host):

1. J = dR/dU(U0) (n(2H+1) x n(2H+1)+1), K = [J; t_prev^T], one factorisation of K
   (:mod:`anm.linsolve`).
2. Tangent: K t = e_last, U1 = t/||t||  (orientation kept: t_prev . t = 1 > 0).
3. Orders p = 2..N: K z = [-sum_{k=1}^{p-1} Q(U_k, U_{p-k}); 0], then
   U_p = z - (U1.z / U1.t) t, so that J U_p = rhs and U1 . U_p = 0
   (the path parameter is a = U1 . (U - U0)).
4. Range of validity: a_max = (epsilon / ||U_N||)**(1/(N-1)) (the classical criterion of
   Cochelin et al.; with ||U1|| = 1 it asks the last term a^N U_N to stay below epsilon).

What the continuation does with a step (the boundary cut, corrections, stops) is
:mod:`anm.iterate`'s.
"""

from __future__ import annotations

import collections
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .functions import REGISTRY
from .functions.base import RemainderContext
from .hbm import (HarmonicBalance, Operators, anchor_function, anchor_values, solved,
                  relative_residual, signals, to_coefficients)
from .linsolve import LinearSolver, dense_factor, dense_solve, lu_sign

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
    end, sign of det [J; t_prev] at the start): the first `count` entries of the stacked outputs are valid; `clean` says that the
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
           jnp.zeros((capacity, size)), jnp.zeros(capacity))

    def cond(state):
        i, go, *_ = state
        return go & (i < limit)

    def body(state):
        i, _, U0, t_prev, out = state
        step = anm_series(ops, U0, t_prev, tolerance, max_step, order)
        series, a_max, ok, res, U_end, tangent, _ = step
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
    at the series end, the end U(a_max), the unit tangent there, the sign of det [J(U0);
    t_prev] from the step's LU: the branch-point test, which a simple branch point changes and
    a fold does not).
    """
    size = U0.shape[0]
    lu = dense_factor(ops, U0, t_prev)
    t = dense_solve(lu, jnp.zeros(size).at[-1].set(1.0))
    sign = lu_sign(lu)
    U1 = t / jnp.linalg.norm(t)
    ut = U1 @ t
    series = jnp.zeros((order + 1, size)).at[0].set(U0).at[1].set(U1)

    def body(p, carry):
        series, state = carry
        rhs, rem = _order_rhs(ops, state, p, order)
        z = dense_solve(lu, rhs)
        Up = z - (U1 @ z) / ut * t
        return series.at[p].set(Up), _order_push(ops, state, Up, rem, p, order)

    state = _recursion_start(ops, U0, U1, order)
    series, _ = jax.lax.fori_loop(2, order + 1, body, (series, state))
    return (series, *_series_end(ops, series, ut, tolerance, max_step, order), sign)


# The order recursion, shared by the compiled kernel (anm_series, dense LU) and the host step
# of a host solver (host_series): K U_p = rhs_p, then U_p -= (U1 . U_p / U1 . t) t.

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
    return jnp.concatenate([solved(ops, rhs), jnp.zeros(1)]), rem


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
    TRACES["host_start"] += 1
    state = _recursion_start(ops, U0, U1, order)
    return state, _order_rhs(ops, state, 2, order)


@functools.partial(jax.jit, static_argnames="order", donate_argnums=1)
def _host_next(ops: Operators, state, Up, rem, p, order: int):
    TRACES["host_order"] += 1
    state = _order_push(ops, state, Up, rem, p, order)
    return state, _order_rhs(ops, state, p + 1, order)


_host_end = jax.jit(_series_end, static_argnames="order")


def host_series(hb: HarmonicBalance, solver: LinearSolver, U0, t_prev, tolerance, max_step,
                order: int):
    """One ANM step as :func:`anm_series`, with the factorisation of `solver` on the host
    (e.g. the sparse LU of anm.sparse): the orders' products are computed by compiled
    functions, the factorisation and back-substitutions by the solver, the order loop in Python
    (its overhead is small against the LU of the large systems such solvers are for).
    Returns numpy arrays."""
    ops = hb.ops
    U0 = np.asarray(U0, dtype=float)
    lu = solver.factor(hb, U0, t_prev)
    sign = getattr(lu, "sign", lambda: np.nan)()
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
    return series, a_max, ok, res, U_end, tangent, sign


def anchor_remainder(ops: Operators, p, Bs, Fs, mask, ks, order):
    """Order-p coefficient of f(B(a)) minus its part f'(B0) B_p, from the orders below p.

    Each registered function's recurrence (anm.functions: from its ODE in the path parameter,
    e.g. exp F' = F B', log B F' = B') at its own rows.
    """
    if ops.anc_row.shape[0] == 0:
        return jnp.zeros(0)
    k, q = ops.anc_kind[:, None], ops.anc_p[:, None]
    B0 = jnp.where(Bs[:, :1] == 0, 1.0, Bs[:, :1])
    c = RemainderContext(p, ks, mask, Bs, Fs, q, B0, Fs[ops.anc_partner], order, jnp)
    rem = jnp.select([k == i for i in range(len(REGISTRY))],
                     [fn.remainder(c) for fn in REGISTRY], 0.0)
    return rem[:, 0]
