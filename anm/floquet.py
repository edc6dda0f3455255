"""Floquet exponents and multipliers of a periodic solution.

Two methods (``method=``):

- ``"monodromy"`` (:mod:`anm.monodromy`): the monodromy matrix of the linearised equations
  along the harmonic-balance orbit, integrated over one period by a Gauss-Legendre method whose
  step count is checked; its cost hardly grows with H (about a millisecond a point), and it
  gives exactly the n_d multipliers (no selection).
- ``"hill"``: Hill's eigenproblem below, of size n(2H+1); the reference the tests compare the
  monodromy with, and the fallback where the monodromy does not apply (a structure that does
  not pair derivatives with unknowns one to one, a singular pointwise block) or cannot be
  trusted (its step check fails, or the matrix is so large that its small multipliers drown in
  round-off).
- ``"auto"`` (default): the monodromy where it applies and holds, Hill's method elsewhere.

Hill's method (see :func:`anm.hbm.hill_matrices`): the generalised eigenproblem
``J p = -mu (period/omega) B p`` of size n(2H+1) has, for each of the n_d physical Floquet
exponents mu, the 2H+1 copies ``mu + i k omega/period`` (k = -H..H), plus infinite eigenvalues
for the algebraic unknowns (the recast's differential auxiliaries enter it through their
linearised definitions, dz = f'(B) dB, so their constants add no spurious exponent).
**Selection rule:** discard infinite eigenvalues and eigenvectors with (almost) no weight on the natural state unknowns; keep those in the
fundamental strip |Im mu| <= omega/(2 period) (each physical exponent has one copy there); among
them keep the n_d whose eigenvectors are most concentrated on the central harmonics (smallest
mean harmonic index of the natural state components, weights |p_k|^2).  The selection is
reported as not clean (with a warning) when the n_d-th and the next candidate are nearly as central.

Floquet multipliers are exp(mu T), T = period 2 pi / omega; a point is stable when every
multiplier lies inside the unit circle (to `tol`; a limit cycle's trivial multiplier, the one
nearest 1, excepted).

A branch solved on a harmonic lattice of g (``branch.stride``, :func:`anm.hbm.lattice`) has the
period T/g: Hill's method runs on the lattice (base frequency g omega/period), and the exponents
and multipliers are those of that period (``Floquet.period = T/g``).  A bifurcation that breaks
the T/g periodicity (the full Jacobian's residue class r singular) then shows as a multiplier
exp(2 pi i r/g) on the unit circle: -1 (period doubling) for r = g/2, a Neimark-Sacker pair
otherwise.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import warnings

import jax.numpy as jnp
import numpy as np
import scipy.linalg

from .errors import InputError
from .fourier import slot_harmonics
from .hbm import hill_matrices
from .monodromy import monodromy

#: the values of ``method``
METHODS = ("auto", "monodromy", "hill")


@dataclasses.dataclass
class Floquet:
    exponents: np.ndarray      # (n_d,) complex
    multipliers: np.ndarray    # (n_d,) complex, exp(mu T)
    stable: bool
    n_unstable: int
    clean: bool                # the selection had a clear gap (always, by the monodromy)
    period: float
    method: str = "hill"       # "monodromy" or "hill"


def _problem(of):
    """The PeriodicProblem of a Branch (kept on it) or a PeriodicProblem itself."""
    return getattr(of, "problem", of)


def hill_eig(J, B, size: int):
    """Eigenpairs (w, V) of J p = w B p, Hill's generalised eigenproblem.

    B is zero in the blocks (of `size` coefficients) of the algebraic equations (rows) and of
    the algebraic unknowns (columns): with R, C the others and E, A those, p_A = -J_EA^-1 J_EC
    p_C eliminates them, leaving the standard problem B_RC^-1 (J_RC - J_RA J_EA^-1 J_EC) p_C
    = w p_C, of the differential unknowns only (several times faster than the QZ of the whole
    pencil, whose infinite eigenvalues it drops).  Falls back to the QZ (scipy.linalg.eig of
    the pencil) where the blocks do not pair up or J_EA or B_RC is ill-conditioned.
    """
    nb = J.shape[0] // size
    rows = np.any(B.reshape(nb, size, -1) != 0, axis=(1, 2))
    cols = np.any(B.reshape(-1, nb, size) != 0, axis=(0, 2))
    R, C = np.repeat(rows, size), np.repeat(cols, size)
    if R.sum() == C.sum() and R.any():
        E, A = ~R, ~C
        S = J[np.ix_(R, C)]
        X = None
        ok = True
        if E.any():
            lu, ok = _factor(J[np.ix_(E, A)])
            if ok:
                X = scipy.linalg.lu_solve(lu, J[np.ix_(E, C)], check_finite=False)
                S = S - J[np.ix_(R, A)] @ X
        if ok:
            lu, ok = _factor(B[np.ix_(R, C)])
        if ok:
            M = scipy.linalg.lu_solve(lu, S, check_finite=False)
            if np.all(np.isfinite(M)):
                w, Vc = scipy.linalg.eig(M, check_finite=False, overwrite_a=True)
                V = np.zeros((J.shape[1], w.size), dtype=complex)
                V[C] = Vc
                if X is not None:
                    V[A] = -X @ Vc
                return w, V
    return scipy.linalg.eig(J, B)


# The threads policy.  numpy and scipy each bundle an OpenBLAS with its own threads, and
# JAX's CPU LU calls scipy's.  On a machine whose other cores are busy (a laptop at work, CI,
# a Dask worker beside others) their spinning threads collapse small dense work: the forced
# Duffing's branch at H = 25 took 1.55 s with default threads and the other core busy against
# 57 ms on one thread (H = 100: 3.6 s against 0.66 s; idle, one thread costs 20 % there), and
# Hill's problems of a few hundred unknowns ran 2-5x slower (benchmarks/bench_core.py --busy,
# bench_stability.py).  So below ONE_BLAS_THREAD_BELOW unknowns anm.continuation and Hill's
# method run on one BLAS thread; from about a thousand the threads pay again.  XLA's own
# threads matter less here (measured); set XLA_FLAGS to bound them.
ONE_BLAS_THREAD_BELOW = 1000


@functools.lru_cache(maxsize=None)
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def blas_threads(n: int):
    """A context: one BLAS thread (numpy's and scipy's) for a dense problem of size n below
    :data:`ONE_BLAS_THREAD_BELOW`, the libraries' own setting otherwise."""
    if n >= ONE_BLAS_THREAD_BELOW:
        return contextlib.nullcontext()
    return _blas_controller().limit(limits=1, user_api="blas")


def _factor(M, rcond_min=1e-12):
    """(LU of M, whether M is well-conditioned: LAPACK's estimate of 1/cond_1 above
    `rcond_min`)."""
    lu = scipy.linalg.lu_factor(M, check_finite=False)
    rcond, info = scipy.linalg.lapack.dgecon(lu[0], np.linalg.norm(M, 1), norm="1")
    return lu, bool(info == 0 and np.isfinite(rcond) and rcond > rcond_min)


def floquet(branch, U, tol: float = 1e-7, method: str = "auto") -> Floquet:
    """Floquet exponents and multipliers of the periodic solution U (full layout) of a
    branch's problem (`branch`: an anm.Branch or an anm.problem.PeriodicProblem), by `method`
    (see the module docstring)."""
    return floquets(branch, np.asarray(U, dtype=float)[None], tol, method)[0]


def _omega(problem, U) -> float:
    """The solution's angular frequency at U (the problem's uniform layout)."""
    hb, qs = problem.hb, problem.hb.qs
    omega = U[-1] if problem.parameter == "omega" else problem.system.parameters.get("omega")
    if qs.phase is not None and qs.variables[qs.phase[0]] == "omega":
        omega = float(U[qs.phase[0] * (2 * hb.H + 1)])
    if not omega:
        raise InputError("stability needs omega (the solution's angular frequency)")
    return float(omega)


def _unstable(mult, tol: float, autonomous: bool) -> int:
    """How many multipliers lie outside the unit circle (by more than `tol`); a limit cycle's
    trivial multiplier (the one nearest 1: the phase direction, exactly 1 for an exact orbit,
    1 + the truncation error for a harmonic-balance one) is not counted."""
    out = np.abs(mult) > 1 + tol
    if autonomous and mult.size:
        out[int(np.argmin(np.abs(mult - 1)))] = False
    return int(np.sum(out))


def floquets(branch, Us, tol: float = 1e-7, method: str = "auto") -> list[Floquet]:
    """:func:`floquet` at every point of Us (P, full size), the monodromy matrices of all of
    them computed together."""
    if method not in METHODS:
        raise InputError(f"the Floquet method must be one of {', '.join(METHODS)}, got "
                         f"{method!r}")
    problem = _problem(branch)
    hb = problem.hb.unmasked      # Hill and the monodromy matrix work on the uniform layout
    if hb.qs.cyclic:
        raise InputError("stability is not computed for a system with cyclic_sum: the shifted "
                         "copies make Hill's eigenproblem depend on the exponent itself; "
                         "check stability on the full model (all copies written out), e.g. "
                         "by time integration")
    Uc = hb.compress(np.atleast_2d(np.asarray(Us, dtype=float)))
    out: list = [None] * Uc.shape[0]
    if method != "hill":
        res = monodromy(hb, Uc)
        if res is not None:
            Phi, _, _ = res
            for i in np.flatnonzero(np.all(np.isfinite(Phi), axis=(1, 2))):
                T = 2 * np.pi * hb.qs.period / (hb.stride * _omega(problem, Uc[i]))
                mult = np.linalg.eigvals(Phi[i]).astype(complex)
                with np.errstate(divide="ignore"):
                    mu = np.log(mult) / T
                n_unstable = _unstable(mult, tol, hb.qs.phase is not None)
                out[i] = Floquet(exponents=mu, multipliers=mult, stable=n_unstable == 0,
                                 n_unstable=n_unstable, clean=True, period=T,
                                 method="monodromy")
        if method == "monodromy" and any(f is None for f in out):
            why = ("the system's derivatives do not pair with its differential unknowns one "
                   "to one" if res is None else "the step check did not converge or the "
                   "monodromy matrix is too large for its small multipliers")
            raise InputError(f"the monodromy matrix cannot be trusted here ({why}): use "
                             "method='hill'")
    for i, f in enumerate(out):
        if f is None:
            out[i] = _hill(problem, Uc[i], tol)
    unclear = [i for i, f in enumerate(out) if f.method == "hill" and not f.clean]
    if unclear:
        warnings.warn(f"Hill's method: the choice of the Floquet exponents among their "
                      f"harmonic copies is ambiguous at {len(unclear)} of {len(out)} points "
                      f"(first: point {unclear[0]}); check those with "
                      "anm.stability.check_stability(branch, i), or raise `harmonics`",
                      stacklevel=2)
    return out


def _hill(problem, U, tol: float) -> Floquet:
    """Hill's method at U (the problem's uniform layout)."""
    hb = problem.hb.unmasked
    qs = hb.qs
    omega = _omega(problem, U)
    n, size = hb.n, 2 * hb.H + 1
    J, B = (np.asarray(m) for m in hill_matrices(hb.ops, jnp.asarray(U)))
    if qs.phase is not None:   # linearise at fixed frequency: drop omega's row and column
        keep_idx = np.r_[0:qs.phase[0] * size, (qs.phase[0] + 1) * size:n * size]
        J, B = J[np.ix_(keep_idx, keep_idx)], B[np.ix_(keep_idx, keep_idx)]
    scale = qs.period / omega
    # on a harmonic lattice of g the solution's own period is T/g, its base frequency
    # g omega/period: the exponents are defined modulo i g omega/period, the multipliers over T/g
    base = hb.stride * omega / qs.period
    with blas_threads(J.shape[0]):
        w, V = hill_eig(J, -scale * B, size)
    finite = np.isfinite(w) & (np.abs(w) < 1e12)
    w, V = w[finite], V[:, finite]
    state = [i for i, f in enumerate(qs.forms) if f == "differential"]   # the natural states
    n_d = len(state)
    if qs.phase is not None:   # block indices after removing omega's block
        state = [i - (i > qs.phase[0]) for i in state]
    Vs = np.concatenate([V[i * size:(i + 1) * size] for i in state], axis=0)
    weight = np.sum(np.abs(Vs) ** 2, axis=0) / np.maximum(np.sum(np.abs(V) ** 2, axis=0), 1e-300)
    harm = slot_harmonics(hb.H)
    k = np.tile(harm, n_d)
    energy = np.abs(Vs) ** 2
    mean_k = (k @ energy) / np.maximum(energy.sum(axis=0), 1e-300)
    half = base / 2
    keep = weight > 1e-6
    # each physical exponent has one copy in the fundamental strip |Im mu| <= base/2
    in_strip = keep & (np.abs(w.imag) <= half * (1 + 1e-9))
    if in_strip.sum() >= n_d:
        keep = in_strip
    order = np.flatnonzero(keep)[np.argsort(mean_k[keep])]
    if len(order) < n_d:
        raise InputError(f"Hill's method found only {len(order)} candidate exponents for "
                         f"{n_d} states; raise the harmonics")
    T = 2 * np.pi / base
    # on the strip's edges mu and conj(mu) are the same (real negative) multiplier: keep one
    chosen, seen = [], []
    for c in order:
        mc = np.exp(w[c] * T)
        edge = abs(abs(w[c].imag) - half) < 1e-6 * half
        if edge and any(abs(mc - m0) < 1e-8 * (1 + abs(mc)) for m0 in seen):
            continue
        chosen.append(c)
        seen.append(mc)
        if len(chosen) == n_d:
            break
    rest = [c for c in order if c not in chosen]
    order = np.array(chosen + rest)
    chosen = order[:n_d]
    clean = True
    if len(order) > n_d:
        gap = mean_k[order[n_d]] - mean_k[order[n_d - 1]]
        # an ambiguity between two copies of the same multiplier is harmless
        nxt = abs(np.exp(w[order[n_d]] * T))
        same = np.any(np.abs(np.abs(np.exp(w[chosen] * T)) - nxt) < 1e-6 * max(1.0, nxt))
        clean = bool(gap > 0.25 or same)     # not clean: said once per call by floquets
    # fold each exponent into the fundamental strip |Im mu| <= base/2
    mu = w[chosen]
    mu = mu.real + 1j * (np.mod(mu.imag + half, 2 * half) - half)
    mult = np.exp(mu * T)
    n_unstable = _unstable(mult, tol, qs.phase is not None)
    return Floquet(exponents=mu, multipliers=mult, stable=n_unstable == 0,
                   n_unstable=n_unstable, clean=clean, period=T)
