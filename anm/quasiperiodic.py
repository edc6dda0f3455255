"""Quasi-periodic branches: tori born at Neimark-Sacker points, and the torus' own stops.

The discretisation is :mod:`anm.torus` (a quasi-periodic system is expanded in the second angle
and balanced in the first like any periodic one), so a forced two-frequency system is continued
by :func:`anm.continuation` as it stands.  This module adds what starts and guards a torus:

- :func:`torus_branch`: the torus of a Neimark-Sacker point of a periodic branch.  Its second
  frequency nu is the critical Floquet exponent's (Hill's method: the copy whose mode lies on
  the lowest harmonics); the first point is the periodic orbit plus a small multiple of the
  critical mode, ``U0 + eps (p cos theta2 - q sin theta2)``, corrected by Newton with that
  amplitude held (the parameter and nu free), then continued from there away from the
  Neimark-Sacker point.

Where a torus breaks up, :class:`anm.torus.TorusGuard` ends its branch (status
``torus_unresolved``).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ConvergenceError, InputError
from .events import Kind

#: the first point of a torus: the critical mode's amplitude, relative to the orbit's RMS
START_AMPLITUDE = 1e-2


def torus_system(system, H2: int, nu: float, name: str | None = None):
    """The quasi-periodic system of `system` with a free second frequency (first guess `nu`):
    its parameter is `name` (default ``omega2``, or ``nu2`` ... where taken)."""
    if name is None:
        name = next(n for n in ("omega2", "nu", "omega_2", "nu2")
                    if n not in system.parameters and n not in system.equations)
    return system.replace(parameters={**system.parameters, name: float(nu)},
                          quasi_periodic={"frequency": name, "harmonics": int(H2), "free": True})


def torus_branch(branch, point, *, harmonics2: int = 5, amplitude: float | None = None,
                 progress: bool = False, callback=None, **overrides):
    """The branch of quasi-periodic solutions born at the Neimark-Sacker point `point` (a
    record of ``branch.special_points()``) of the periodic `branch`, continued in the branch's
    parameter over its range (``overrides`` as for :func:`anm.continuation`: ``end=``,
    ``max_steps=``, ...) with `harmonics2` harmonics of the second frequency.

    The range runs from the Neimark-Sacker point to ``end`` (default: the end of the branch's
    range on the side the torus grows to); the recast's auxiliaries get the branch's harmonics
    (not more, unlike a periodic continuation: ``auxiliary_harmonics=`` sets them).
    `amplitude`: the critical mode's amplitude at the first point (default
    :data:`START_AMPLITUDE` times the orbit's RMS).  Returns the :class:`anm.Branch`; its
    system is the quasi-periodic one (``system.quasi_periodic``: the second frequency free)."""
    from .continuation import continuation, problem_of
    from .linsolve import linear_solver
    from .newton import converged, correct
    from .twoparam import ns_mode

    kind = getattr(point, "kind", None) or point.get("kind")
    if str(Kind(kind).value if isinstance(kind, Kind) else kind) != "neimark_sacker":
        raise InputError(f"a torus starts at a Neimark-Sacker point, got a "
                         f"{str(getattr(kind, 'value', kind)).replace('_', ' ')} point")
    system = branch.system
    if system.quasi_periodic is not None:
        raise InputError("the branch is quasi-periodic already: a torus starts at a "
                         "Neimark-Sacker point of a periodic branch", source=system.source)
    if system.autonomous or system.free:
        raise InputError("a torus of an autonomous system (or one with a `free` parameter) is "
                         "not supported: its periodic orbits have no forced frequency",
                         source=system.source)
    if branch.stride > 1:
        raise InputError(f"the branch is solved on a harmonic lattice (every {branch.stride}th "
                         "harmonic): its Neimark-Sacker mode need not be; continue the branch "
                         "with `lattice: full` first (anm continue --lattice full)",
                         source=system.source)
    lam = branch.parameter
    U = np.asarray(point["U"], dtype=float)
    base = branch.problem
    nu, p, q = ns_mode(system, U, base.harmonics, base.auxiliary_harmonics, lam)
    H_full = branch.H
    w = 2 * H_full + 1
    n = len(branch.variables)
    P, Q = p.reshape(n, w), q.reshape(n, w)
    # rotate the mode e^{i nu t}(p + i q) so that the phase condition of the torus holds at
    # the start: the mean of the first oscillating unknown's sin(theta2) part, -q[0], is 0
    tsys = torus_system(system, harmonics2, nu)
    unknown = set(overrides) - set(_SETTINGS)
    if unknown:
        raise InputError(f"unknown continuation option(s) of a torus: {', '.join(sorted(unknown))}"
                         f"; allowed: {', '.join(_SETTINGS)}")
    settings = {"auxiliary_harmonics": base.harmonics, **overrides}
    end = settings.pop("end", None)
    lo, hi = sorted((system.continuation.start, system.continuation.end))
    # the range: from the Neimark-Sacker point to `end` (default: the side the torus takes)
    tsys = tsys.replace(continuation={**settings, "start": float(U[-1]),
                                      "end": float(end if end is not None else hi)})
    problem = problem_of(tsys)
    qs = problem.qs
    first = qs.base.oscillating[0] if qs.base.oscillating else 0
    phi = math.atan2(-Q[first, 0], P[first, 0])
    z = np.exp(1j * phi) * (P + 1j * Q)
    if abs(z[first, 0]) < 1e-6 * np.max(np.abs(z)):
        raise InputError(f"the critical mode of the Neimark-Sacker point at {lam} = "
                         f"{U[-1]:.8g} has no mean part in {qs.base.variables[first]!r}: the "
                         "torus' phase condition (its mean sin(theta2) part vanishes) does not "
                         "fix it", source=system.source)
    P, Q = z.real, z.imag
    X = U[:-1].reshape(n, w)
    orbit = float(np.sqrt(np.mean([branch.rms(v, U[None])[0] ** 2 for v in qs.base.natural
                                   if v in branch.variables])))
    scale = np.sqrt(np.sum(P[first] ** 2 + Q[first] ** 2))
    eps = (amplitude if amplitude is not None else START_AMPLITUDE * max(orbit, 1e-12)) / scale
    S, H = qs.torus.slots, problem.H
    wt = 2 * H + 1
    U0 = np.zeros(problem.full_size)
    m = min(w, wt)                      # the branch's layout cut or padded to the torus'
    for b, var in enumerate(qs.base.variables):
        j = branch.variables.index(var)
        k = b * S * wt
        U0[k:k + m] = X[j, :m]
        U0[k + wt:k + wt + m] = eps * P[j, :m]
        U0[k + 2 * wt:k + 2 * wt + m] = -eps * Q[j, :m]
    U0[qs.variables.index(qs.torus.frequency) * wt] = nu
    U0[-1] = U[-1]
    # Newton with the mode's amplitude held: the parameter and nu are free
    amp = first * S * wt + wt           # x@c1's mean in the full layout
    border = np.zeros(problem.full_size)
    border[amp] = 1.0
    hb = problem.hb
    solver = linear_solver(hb, tsys.continuation.linear_solver)
    Ub, e = problem.compress(U0), problem.compress(border)
    Uc, it, res = correct(hb, solver, Ub, e, tsys.continuation.newton_tol,
                          max(50, tsys.continuation.max_newton))
    Uc = np.asarray(Uc)
    if not converged(res, tsys.continuation.newton_tol):
        raise ConvergenceError(f"the torus of the Neimark-Sacker point at {lam} = {U[-1]:.8g} "
                               f"did not converge at amplitude {eps * scale:.3g} (relative "
                               f"residual {float(res):.3g}): try a smaller `amplitude` or more "
                               "harmonics", source=system.source)
    # the tangent: amplitude growing
    t = np.asarray(solver.factor(hb, Uc, e).solve(np.r_[np.zeros(hb.size - 1), 1.0]))
    t = t / np.linalg.norm(t)
    if end is None and t[-1] < 0:          # the torus lies below the Neimark-Sacker point
        tsys = tsys.replace(continuation={"end": float(lo)})
    U_start, tangent = problem.expand(Uc), problem.expand(t)
    return continuation(tsys, problem=problem, U_start=U_start, tangent=tangent,
                        progress=progress, callback=callback)


#: the continuation settings torus_branch passes on
_SETTINGS = ("start", "end", "max_steps", "order", "tolerance", "linear_solver", "newton_tol",
             "max_newton", "max_step", "min_step", "residual_tol", "lattice",
             "auxiliary_harmonics")



def lyapunov(branch, U, periods: int = 100, steps_per_period: int = 128) -> np.ndarray:
    """The Lyapunov exponents (largest first, 1/time) of the torus at the point `U` (full
    layout) of a quasi-periodic branch: the variational equation ``y' = A(t) y`` of the natural
    equations (anm.timeint.ode, its Jacobian by JAX) along the torus' own trajectory
    ``X(omega t/period, omega2 t)``, integrated with RK4 over `periods` periods of the slower
    of omega and omega2, re-orthonormalised (QR) after each period of omega; the RK4 step is
    `steps_per_period` a period, or shorter where the stiffest A(t) needs it; at most
    MAX_STEPS steps (a stiff system's span is cut to them, at least 10 periods of omega).  Independent of the balance's Jacobian; accurate to
    about 1/(periods T) -- the sign is trustworthy away from a bifurcation."""
    import jax

    from .fourier import torus_values
    from .timeint import ode

    t = branch.torus
    if t is None:
        raise InputError("Lyapunov exponents of a torus: the branch is periodic (its Floquet "
                         "multipliers are branch.stability())")
    system = branch.system
    o = ode(system)
    U = np.asarray(U, dtype=float)
    params = dict(system.parameters)
    params[branch.parameter] = float(U[-1])
    omega = params["omega"]
    w1 = omega / system.period
    nu = float(branch.coefficients(t.frequency, U[None])[0, 0]) if t.free else \
        params[t.frequency]
    coefficients = [branch.coefficients(name, U[None])[0] for name in o.names]  # (S, 2H+1)
    jac = jax.jit(jax.vmap(jax.jacfwd(o.f, argnums=1), in_axes=(0, 0, None)))
    p = o.p(**params)

    def along(times):
        """A(t) along the torus' trajectory."""
        Y = np.stack([torus_values(C, w1 * times, nu * times) for C in coefficients], axis=1)
        return np.asarray(jac(times, Y, p))

    T1 = 2 * np.pi / w1
    # the RK4 step: `steps_per_period`, or what the stiffest A(t) allows (|lambda| dt <= 1)
    probe = along(np.linspace(0.0, T1, 65))
    rho = float(np.max(np.abs(np.linalg.eigvals(probe))))
    steps_per_period = max(int(steps_per_period), int(np.ceil(rho * T1)))
    # at least `periods` periods of omega and of omega2 (the slower sets the span), within
    # MAX_STEPS RK4 steps (a stiff system: fewer periods of the slower, at least 10 of omega)
    span = periods * max(T1, 2 * np.pi / max(nu, 1e-300))
    n_periods = int(np.ceil(span / T1))
    n_periods = max(min(n_periods, MAX_STEPS // steps_per_period), 10)
    dt = T1 / steps_per_period
    n_steps = n_periods * steps_per_period
    times = 0.5 * dt * np.arange(2 * n_steps + 1)
    A = along(times)                                                # (2N + 1, n, n)
    a, m, b = A[0:-1:2], A[1::2], A[2::2]
    eye = np.eye(len(o.names))
    k1 = a
    k2 = m @ (eye + 0.5 * dt * k1)
    k3 = m @ (eye + 0.5 * dt * k2)
    k4 = b @ (eye + dt * k3)
    steps = eye + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)              # (N, n, n)
    steps = steps.reshape(n_periods, steps_per_period, *eye.shape)
    # the product of each period's step matrices, by halving (later steps on the left)
    while steps.shape[1] > 1:
        if steps.shape[1] % 2:
            steps = np.concatenate([steps, np.broadcast_to(eye, (n_periods, 1) + eye.shape)],
                                   axis=1)
        steps = steps[:, 1::2] @ steps[:, 0::2]
    Q = eye.copy()
    logs = np.zeros(len(o.names))
    for M in steps[:, 0]:
        Q, R = np.linalg.qr(M @ Q)
        d = np.diag(R)
        Q = Q * np.sign(d)
        logs += np.log(np.abs(d))
    return np.sort(logs / (n_steps * dt))[::-1]


#: the most RK4 steps of one :func:`lyapunov` (the span is cut to them, the accuracy of the
#: exponents, about 1 / span, with it)
MAX_STEPS = 200_000

#: a torus is stable where its exponents (but the free torus' one along theta2) are below
#: -LYAPUNOV_TOL (1/time)
LYAPUNOV_TOL = 1e-3


def transversal(branch, exponents) -> np.ndarray:
    """The exponents (:func:`lyapunov`) that say whether the torus attracts: all of them, but
    for a free torus the one nearest 0 (its rotation in theta2)."""
    e = np.asarray(exponents, dtype=float)
    if branch.torus.free:
        e = np.delete(e, int(np.argmin(np.abs(e))), axis=-1)
    return e


def torus_stable(branch, exponents) -> bool:
    """Whether the exponents (:func:`lyapunov`) say the torus attracts: its
    :func:`transversal` ones all below -LYAPUNOV_TOL."""
    return bool(np.all(transversal(branch, exponents) < -LYAPUNOV_TOL))


def torus_stability(branch, points=None, progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(exponents (P, n), stable (P,)) at the points (default: all; or the given vectors) of a
    quasi-periodic branch, from :func:`lyapunov`."""
    U = branch.points if points is None else np.asarray(points, dtype=float)
    rows = U if not progress else _bar(U)
    exps = np.array([lyapunov(branch, u) for u in rows])
    return exps, np.array([torus_stable(branch, e) for e in exps], dtype=bool)


def _bar(rows):
    from tqdm.auto import tqdm

    return tqdm(rows, desc="torus stability", unit="point", leave=False)
