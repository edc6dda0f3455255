"""Branch switching at simple branch points and period doublings.

At a simple branch point U* the Jacobian J (n x n+1) has a two-dimensional null space: the
tangents of the two branches. At a period doubling the same holds in the period-2 harmonic
balance (period 2n, harmonics 2H): the period-1 solution, re-expanded on the half base
frequency, meets the period-2 branch there in a pitchfork. :func:`switch` takes the null
direction phi orthogonal to the known branch's tangent, moves a distance `delta` along it,
corrects with Newton on ``[R(U) = 0, phi . (U - U*) = delta]`` and continues from there.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .fourier import stretch


def embed_period(branch, U, factor: int = 2):
    """U of period n (H harmonics) as a vector of the period factor*n system with factor*H
    harmonics: harmonic k becomes harmonic factor*k."""
    n = len(branch.variables)
    X2 = stretch(np.asarray(U[:-1]).reshape(n, 2 * branch.H + 1), factor)
    return np.concatenate([X2.reshape(-1), [U[-1]]])


def switch(branch, point: dict, delta: float | None = None, end: float | None = None,
           **options):
    """Continue the branch crossing `branch` at a special point (a record of
    :meth:`Branch.special_points` of kind "branch_point" or "period_doubling").

    Returns the new Branch (for a period doubling, of the system with twice the period and twice
    the harmonics). `delta`: distance along the new branch's direction for the first point
    (default 1e-3 of the point's size); `end`: where to continue to, from the new point along
    the parameter (default: the original range, either side, from the new point along the new
    branch).
    """
    import jax.numpy as jnp

    from .continuation import continuation
    from .newton import newton
    from .problem import PeriodicProblem
    from .hbm import HarmonicBalance, jacobian
    from .quadratic import build

    kind = point.get("kind")
    if kind not in ("branch_point", "period_doubling"):
        raise InputError(f"cannot switch branches at a {str(kind).replace('_', ' ')!r} point: "
                         "use a branch_point or a period_doubling record of "
                         "branch.special_points()")
    system = branch.system
    U = np.asarray(point["U"], dtype=float)
    H, Ha = getattr(branch, "harmonics", branch.H), branch.H
    k = branch.steps[min(point["step"], len(branch.steps) - 1)]
    t_old = k.derivative(point["s"] - k.s0)
    if kind == "period_doubling":
        system = system.replace(period=2 * system.period)
        t_old = embed_period(branch, t_old)
        U = embed_period(branch, U)
        H, Ha = 2 * H, 2 * Ha
    # on the branch's harmonic lattice (a doubled period maps lattice g of period n onto the
    # odd and even multiples of g of period 2n: the stride stays g)
    stride = getattr(branch, "stride", 1)
    hb = branch.problem.hb if kind == "branch_point" else HarmonicBalance.build(
        build(system), H, stride=stride, auxiliary_harmonics=Ha)
    U, t_old = hb.compress(U), hb.compress(t_old)
    J = np.asarray(jacobian(hb.ops, jnp.asarray(U)))
    _, sv, Vt = np.linalg.svd(J)
    null = Vt[-2:].T if J.shape[0] + 1 == J.shape[1] else Vt[-1:].T
    # the null direction orthogonal to the known branch
    t_old = t_old / np.linalg.norm(t_old)
    cand = null - np.outer(t_old, t_old @ null)
    phi = cand[:, np.argmax(np.linalg.norm(cand, axis=0))]
    phi /= np.linalg.norm(phi)
    delta = delta if delta is not None else 1e-3 * max(1.0, np.linalg.norm(U[:-1]))
    settings = system.continuation
    for sign in (1.0, -1.0):
        guess = U + sign * delta * phi
        Uc, it, res = newton(hb.ops, jnp.asarray(guess), jnp.asarray(phi), settings.newton_tol,
                             max(50, settings.max_newton))
        if np.isfinite(float(res)) and float(res) < 1e-9:
            Uc = np.asarray(Uc)
            if np.linalg.norm(Uc - U) > 0.1 * delta:     # not fallen back onto the old branch
                break
    else:
        raise InputError(f"could not step onto the crossing branch at {branch.parameter} = "
                         f"{point['param']:.10g} (Newton did not converge); try another `delta`")
    lam = float(Uc[-1])
    # continued on the problem already built (the branch's own at a branch point)
    problem = branch.problem if kind == "branch_point" else PeriodicProblem(
        system, hb, branch.parameter)
    if end is not None:     # from the new point towards `end` along the parameter
        return continuation(system, harmonics=H, U_start=hb.expand(Uc), start=lam, end=end,
                            problem=problem, **options)
    # from the new point along the new branch (away from the crossing), over the original
    # range: a branch that turns back past the crossing's parameter goes on, and a loop
    # through the crossing closes on itself
    return continuation(system, harmonics=H, U_start=hb.expand(Uc),
                        tangent=hb.expand((Uc - U) / np.linalg.norm(Uc - U)),
                        start=settings.start, end=settings.end, problem=problem, **options)
