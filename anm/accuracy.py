"""Error estimates of the points of a branch, from the system's natural equations (before any
recast), so that they judge the recast's auxiliaries as well as the truncation at H harmonics.

At a point, the primary unknowns' Fourier series y(t) (H harmonics) are put into the natural
equations ``y' = f(t, y)`` on a fine time grid (M samples, harmonics up to M/2 > 4H): the
residual ``r = y' - f(t, y)`` holds what the balance at H left out -- the harmonics above H that
the nonlinearity makes, and what a truncated auxiliary got wrong in the low ones.  The estimate
is the Newton correction that residual asks for, ``delta' - A(t) delta = -r``
(``A = df/dy`` along the orbit), solved in two parts:

* the omitted harmonics k > H, each with the mean Jacobian:
  ``(i k omega/n - mean A) delta_k = -r_k``;
* the harmonics 0..H with the whole A(t) (the balance's Jacobian of the natural equations),
  forced by the residual's low harmonics and by the omitted harmonics fed back through A(t):
  ``J_H delta_low = -(r)_low + (A delta_high)_low``; dense up to :data:`DENSE_MAX` unknowns,
  else GMRES preconditioned by the mean Jacobian per harmonic.  Autonomous systems (and a
  `free` parameter) have their frequency (parameter) as one more unknown, fixed by the phase
  condition.

The error of an unknown is ``max_t |delta_i| / max_t |y_i|``; a point's estimate is the largest
over the unknowns.  On the Duffing it is within a few percent of the true error wherever the
harmonics limit the accuracy (tests/test_accuracy.py); where the continuation's own tolerance
does (a converged H), it is that tolerance's effect, up to some 20 times the true error.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import InputError
from .floquet import blas_threads
from .fourier import synthesis_matrices

#: the accuracy a point is expected to have: above it, `anm continue` advises more harmonics
TARGET = 1e-6
#: an estimated error above this makes a point, and a special point between such points,
#: under-resolved: its place (and whether it exists) is in doubt at that level; flagged in the
#: summary and on the branch diagram
UNDER_RESOLVED = 1e-3
#: the largest low-harmonic system n (2H + 1) solved by a dense LU; larger ones by GMRES
DENSE_MAX = 1500
#: the fine grid holds harmonics up to OVERSAMPLE * H (at least 64 samples)
OVERSAMPLE = 4


@dataclasses.dataclass
class Estimate:
    """Error estimates at the points of a branch (arrays over the points).

    error: the estimated relative error of the worst unknown (see the module).
    unknown: the name of that unknown at each point.
    errors: (points, unknowns) the estimate of each unknown (in the order of `names`).
    residual: the natural equations' relative residual, max |r| / max |y'|.
    tail: the amplitude of the highest harmonic H relative to the largest, over the unknowns.
    names: the unknowns judged (the natural state: the user's unknowns and velocities).
    """

    error: np.ndarray
    unknown: list
    errors: np.ndarray
    residual: np.ndarray
    tail: np.ndarray
    names: tuple

    def worst(self) -> int:
        """The index of the point with the largest estimate (NaN-safe; -1 if none)."""
        ok = np.isfinite(self.error)
        return int(np.nanargmax(np.where(ok, self.error, -np.inf))) if ok.any() else -1


def _fine_grid(H: int) -> int:
    M = 64
    while M < 2 * OVERSAMPLE * H + 2:
        M *= 2
    return M


def error_estimates(branch) -> Estimate:
    """The error estimates at every point of `branch`, computed once and kept in
    ``branch.accuracy`` (written to its HDF5 file)."""
    if getattr(branch, "accuracy", None) is None or len(branch.accuracy.error) != len(branch):
        branch.accuracy = estimate(branch)
    return branch.accuracy


def estimate(branch, points=None) -> Estimate:
    """The error estimates at the branch's points (all, or the indices `points`)."""
    idx = range(len(branch)) if points is None else list(points)
    return estimate_points(branch.system, branch.variables, branch.H, branch.parameter,
                           branch.points[list(idx)], getattr(branch, "harmonics", None))


def estimate_points(system, variables, H: int, parameter: str, points,
                    harmonics: int | None = None) -> Estimate:
    """The error estimates at `points` (rows of the full layout of `variables` at H harmonics,
    the continuation parameter last); `harmonics`: those of the primary unknowns where the
    auxiliaries carry more (H), the primaries' coefficients above them being zero."""
    from .timeint import ode

    try:
        o = ode(system)
    except InputError as exc:
        raise InputError(f"no error estimate: the natural equations cannot be written as "
                         f"y' = f(t, y) ({exc.message})", source=system.source) from None
    names = o.names
    variables = list(variables)
    missing = [n for n in names if n not in variables]
    if missing:
        raise InputError(f"no error estimate: the branch has no unknown {missing[0]!r} of the "
                         "natural equations", source=system.source)
    layout = 2 * H + 1
    H = H if harmonics is None else int(harmonics)
    w, n = 2 * H + 1, len(names)
    M = _fine_grid(H)
    tau = 2 * np.pi * np.arange(M) / M
    E, Ed = synthesis_matrices(H, tau)          # (M, w): values, d/dtau
    An = E.T * (2.0 / M)
    An[0] /= 2.0
    free = "omega" if system.autonomous else system.free
    rows = [variables.index(v) for v in names]
    free_row = variables.index(free) if free else None
    points = np.atleast_2d(np.asarray(points, dtype=float))
    with blas_threads(n * w):          # one BLAS thread for the small dense solves
        return _estimates(system, points, o, names, rows, parameter, free_row, free, E, Ed, An,
                          tau, H, M, n, layout)


def _estimates(system, points, o, names, rows, parameter, free_row, free, E, Ed, An, tau, H,
               M, n, layout) -> Estimate:
    import jax.numpy as jnp

    f, dfdy, dfdp = _kernels(o)
    pi = o.params.index(free) if free else None
    w = 2 * H + 1
    err, worst, res, tail, each = [], [], [], [], []
    for U in points:
        X = np.stack([U[r * layout:r * layout + w] for r in rows])           # (n, w)
        values = {parameter: U[-1]}
        if free:
            values[free] = U[free_row * layout]
        omega = float(values.get("omega", system.parameters.get("omega", np.nan)))
        if not (np.isfinite(omega) and omega > 0):
            err.append(np.nan), worst.append(""), res.append(np.nan), tail.append(np.nan)
            each.append(np.full(n, np.nan))
            continue
        nu = omega / system.period                    # d/dt = nu d/dtau
        p = o.p(**values)
        Y, dY = X @ E.T, nu * (X @ Ed.T)              # (n, M)
        t = jnp.asarray(tau / nu)
        Yt = jnp.asarray(Y.T)
        r = dY - np.asarray(f(t, Yt, p)).T            # (n, M)
        A = np.asarray(dfdy(t, Yt, p))                # (M, n, n)
        delta = _correction(r, A, An, E, Ed, nu, H, M,
                            None if free is None else
                            (dY / omega if free == "omega" else
                             -np.asarray(dfdp(t, Yt, p))[:, :, pi].T))
        size = np.max(np.abs(Y), axis=1)
        scale = np.maximum(size, 1e-12 * max(size.max(), 1e-300))
        e = np.max(np.abs(delta), axis=1) / scale
        each.append(e)
        k = int(np.argmax(e))
        err.append(float(e[k]) if np.all(np.isfinite(e)) else np.nan)
        worst.append(names[k])
        res.append(float(np.max(np.abs(r)) / max(np.max(np.abs(dY)), 1e-300)))
        amp = np.hypot(X[:, 1::2], X[:, 2::2])
        tail.append(float(np.max(amp[:, -1]) / max(np.max(amp), 1e-300)) if H else np.nan)
    return Estimate(error=np.array(err), unknown=worst, errors=np.array(each).reshape(-1, n),
                    residual=np.array(res), tail=np.array(tail), names=names)


class Guard:
    """A continuation callback that stops the branch (status ``under_resolved``) at the first
    step end whose error estimate exceeds `max_error`: ``anm.continuation(system,
    callback=Guard(1e-2))``; anm.continuation adds it itself where the settings give
    ``max_error``."""

    def __init__(self, max_error: float):
        self.max_error = float(max_error)
        self.problem = None

    def bind(self, problem) -> None:
        """The problem continued (anm.continuation calls it before the first step)."""
        self.problem = problem

    def __call__(self, step):
        from .status import Status

        pb = self.problem
        est = estimate_points(pb.system, pb.variables, pb.H, pb.parameter, step.U_end[None],
                              pb.harmonics)
        e = est.error[0]
        if e > self.max_error:
            return Status.UNDER_RESOLVED, {"value": step.U_end[-1], "error": e,
                                           "unknown": est.unknown[0],
                                           "max_error": self.max_error, "H": pb.harmonics}
        return None


_KERNELS: dict = {}


def _kernels(o):
    """f, df/dy and df/dp of the ODE `o` over a grid of samples, jitted once per ODE (the ODEs
    are cached per system: anm.timeint.ode)."""
    import jax

    if id(o) not in _KERNELS:
        over = lambda g: jax.jit(jax.vmap(g, in_axes=(0, 0, None)))  # noqa: E731
        _KERNELS[id(o)] = (o, over(o.f), over(jax.jacfwd(o.f, argnums=1)),
                           over(jax.jacfwd(o.f, argnums=2)))
    return _KERNELS[id(o)][1:]


def _correction(r, A, An, E, Ed, nu, H, M, dfree):
    """delta(t) (n, M): the Newton correction of the natural equations for the residual r
    (n, M), A(t) (M, n, n) their Jacobian; `dfree` (n, M): the residual's derivative in the
    free unknown (omega of an autonomous system, a `free` parameter), else None."""
    n = r.shape[0]
    Abar = A.mean(axis=0)
    # the omitted harmonics k > H, one n x n solve each with the mean Jacobian
    rk = np.fft.fft(r, axis=1) / M                    # r = sum_k rk e^{i k tau}
    ks = np.arange(H + 1, M // 2)
    dk = np.zeros((n, M), complex)
    if ks.size:                   # r is real: the harmonic -k is the conjugate of k
        Kmat = 1j * ks[:, None, None] * nu * np.eye(n) - Abar
        dk[:, ks] = np.linalg.solve(Kmat, -rk[:, ks].T[:, :, None])[:, :, 0].T
        dk[:, -ks] = np.conj(dk[:, ks])
    high = np.real(np.fft.ifft(dk, axis=1)) * M       # (n, M)
    # the low harmonics with the whole A(t)
    fed = np.einsum("mij,jm->im", A, high)
    rhs = (-(r @ An.T) + fed @ An.T).reshape(-1)      # (n w)
    w = 2 * H + 1
    D = np.zeros((w, w))
    for k in range(1, H + 1):
        D[2 * k - 1, 2 * k], D[2 * k, 2 * k - 1] = k * nu, -k * nu
    if dfree is not None or n * w <= DENSE_MAX:
        M = A.shape[0]            # the blocks An diag(A_ij) E, as one product
        B = (An @ (A.reshape(M, n * n)[:, :, None] * E[:, None, :]).reshape(M, -1))
        J = np.kron(np.eye(n), D) - B.reshape(w, n, n, w).transpose(1, 0, 2, 3).reshape(
            n * w, n * w)
        if dfree is not None:        # one more unknown, fixed by the phase: s1 of the first
            col = (dfree @ An.T).reshape(-1)
            row = np.zeros(n * w)
            row[2] = 1.0
            J = np.block([[J, col[:, None]], [row[None, :], np.zeros((1, 1))]])
            rhs = np.r_[rhs, 0.0]
        try:
            low = np.linalg.solve(J, rhs)[:n * w].reshape(n, w)
        except np.linalg.LinAlgError:
            return np.full((n, M), np.nan)
    else:
        low = _gmres(A, An, E, D, Abar, nu, H, rhs)
        if low is None:
            return np.full((n, M), np.nan)
    return high + low @ E.T


def _gmres(A, An, E, D, Abar, nu, H, rhs):
    """J_H x = rhs by GMRES, preconditioned by the mean Jacobian per harmonic (None if it does
    not converge)."""
    from scipy.sparse.linalg import LinearOperator, gmres

    n, w = A.shape[1], 2 * H + 1

    def matvec(x):
        X = x.reshape(n, w)
        return (X @ D.T - (np.einsum("mij,jm->im", A, X @ E.T) @ An.T)).reshape(-1)

    blocks = [np.linalg.inv(-Abar)]
    for k in range(1, H + 1):
        v = k * nu * np.eye(n)
        # [c; s] of x' - Abar x: cos part v s - Abar c, sin part -v c - Abar s
        blocks.append(np.linalg.inv(np.block([[-Abar, v], [-v, -Abar]])))

    def precondition(x):
        X = x.reshape(n, w)
        out = np.empty_like(X)
        out[:, 0] = blocks[0] @ X[:, 0]
        for k in range(1, H + 1):
            cs = blocks[k] @ np.r_[X[:, 2 * k - 1], X[:, 2 * k]]
            out[:, 2 * k - 1], out[:, 2 * k] = cs[:n], cs[n:]
        return out.reshape(-1)

    op = LinearOperator((n * w, n * w), matvec=matvec)
    pre = LinearOperator((n * w, n * w), matvec=precondition)
    x, info = gmres(op, rhs, M=pre, rtol=1e-4, restart=60, maxiter=20)
    return x.reshape(n, w) if info == 0 else None
