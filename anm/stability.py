"""Stability of periodic solutions, for users: Floquet exponents by Hill's method
(:mod:`anm.floquet`, where its selection rule and the lattice's multipliers are explained),
checked by the monodromy matrix of the variational equations (:func:`check_stability`, RK4 of
the natural equations); the special points of a branch (:mod:`anm.bifurcations`).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from .bifurcations import special_points
from .fourier import synthesize
from .floquet import (ONE_BLAS_THREAD_BELOW, Floquet, blas_threads, floquet,  # noqa: F401
                      hill_eig)

__all__ = ["Floquet", "ONE_BLAS_THREAD_BELOW", "blas_threads", "branch_stability",
           "check_stability", "floquet", "hill_eig", "special_points"]


def branch_stability(branch) -> list[Floquet]:
    """Floquet results at every point of the branch (kept as ``branch.floquet``)."""
    return branch.stability()


def check_stability(branch, i: int, steps_per_period: int = 2048) -> dict:
    """Monodromy cross-check at point i: integrate the variational equations of the natural
    system over one period from the harmonic-balance orbit (RK4, JAX) and compare its
    multipliers with Hill's.  Returns both sets and the largest distance between them."""
    import jax

    from . import timeint as ti

    o = ti.ode(branch.system)
    U = branch.points[i]
    omega = float(branch.omega[i])
    params = {branch.parameter: float(U[-1])}
    if branch.system.free:
        params[branch.system.free] = float(branch.coefficients(branch.system.free, U)[0])
    y0 = []
    for name in o.names:
        X = branch.coefficients(name, U)
        y0.append(float(synthesize(X, 0.0)))
    T = branch.system.period * 2 * np.pi / omega / getattr(branch, "stride", 1)
    dt = T / steps_per_period
    nd = len(o.names)
    jac = jax.jacfwd(o.f, argnums=1)

    def var(t, z, pp):
        y, Phi = z[:nd], z[nd:].reshape(nd, nd)
        return jnp.concatenate([o.f(t, y, pp), (jac(t, y, pp) @ Phi).reshape(-1)])

    ext = dataclasses.replace(o, f=var)
    z0 = np.concatenate([y0, np.eye(nd).reshape(-1)])
    _, Z = ti.rk4(ext, z0, 0.0, dt, steps_per_period, every=steps_per_period, **params)
    M = Z[-1, nd:].reshape(nd, nd)
    mono = np.linalg.eigvals(M)
    hill = floquet(branch, U).multipliers
    # match the two sets (small, brute force)
    from itertools import permutations

    best = min(permutations(range(nd)), key=lambda pm: np.max(np.abs(mono[list(pm)] - hill)))
    mono = mono[list(best)]
    return {"hill": hill, "monodromy": mono, "difference": float(np.max(np.abs(mono - hill))),
            "orbit_closure": float(np.max(np.abs(Z[-1, :nd] - np.array(y0))))}
