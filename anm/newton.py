"""Newton's method on the bordered system [R(U) = 0, d . (U - U_guess) = 0].

The corrector of step end points (d: the branch tangent, orthogonal correction) and the start
point (d = e_lambda, fixed parameter).  Compiled for a compiled linear solver (the dense LU,
:func:`newton`), on the host for the others (:func:`host_newton`); :func:`correct` chooses.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .errors import ConvergenceError, InputError
from .hbm import HarmonicBalance, Operators, jacobian_matrix, relative_residual, residual
from .linsolve import LinearSolver
from .problem import PeriodicProblem
from .series import TRACES

#: the relative residual, compiled (host loops call it once per iteration)
relative_residual_jit = jax.jit(relative_residual)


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


def host_newton(hb: HarmonicBalance, solver: LinearSolver, U_guess, direction, tol, max_iter):
    """:func:`newton` with the factorisation of `solver` on the host (e.g. the sparse LU,
    bordered by `direction`): the same iteration and stops, for the balances whose steps run on
    the host, so that no dense Jacobian is ever formed for them.  Returns numpy (U,
    iterations, residual)."""
    ops = hb.ops
    U_guess = np.asarray(U_guess, dtype=float)
    direction = np.asarray(direction, dtype=float)
    U, it, step = U_guess.copy(), 0, np.inf
    res = float(relative_residual_jit(ops, jnp.asarray(U)))
    while it < max_iter and res > tol and np.isfinite(res) and step > 0.0:
        rhs = np.r_[-np.asarray(residual(ops, jnp.asarray(U))), direction @ (U_guess - U)]
        dU = solver.factor(hb, U, direction).solve(rhs)
        U = U + dU
        it += 1
        res = float(relative_residual_jit(ops, jnp.asarray(U)))
        step = float(np.linalg.norm(dU))
    return U, it, res


def correct(hb: HarmonicBalance, solver: LinearSolver, U_guess, direction, tol, max_iter):
    """Newton with the linear solver of the steps: compiled (:func:`newton`) for a compiled
    solver, else on the host (:func:`host_newton`)."""
    if not solver.compiled:
        return host_newton(hb, solver, U_guess, direction, tol, max_iter)
    return newton(hb.ops, jnp.asarray(U_guess), jnp.asarray(direction), tol, max_iter)


def converged(res, newton_tol: float) -> bool:
    """Whether Newton's relative residual `res` is accepted: finite and at most
    max(10 newton_tol, 1e-10) (the start point, step corrections, restarts)."""
    res = float(res)
    return bool(np.isfinite(res) and res <= max(newton_tol * 10, 1e-10))


def solve_start(problem: PeriodicProblem, solver: LinearSolver, start: float, newton_tol: float,
                max_newton: int, U_guess=None) -> tuple[np.ndarray, int]:
    """Newton at lambda = `start` from `U_guess` (the problem's layout) or the system's initial
    guess (default: zero, so the first step is the linear response), with the steps' linear
    solver.  Raises :class:`ConvergenceError` with the residual and what to try."""
    hb = problem.hb
    if U_guess is None:
        U = problem.initial_vector(start)
    else:
        U = np.array(U_guess, dtype=float).reshape(-1)
        if U.shape != (hb.size,):
            raise InputError(f"the start vector has {U.size} entries, expected {hb.size} "
                             f"({hb.n} unknowns x {2 * hb.H + 1} coefficients + the parameter)")
        U[-1] = start
    e_lam = np.zeros(hb.size)
    e_lam[-1] = 1.0
    Uc, it, res = correct(hb, solver, U, e_lam, newton_tol,
                          max(50, max_newton))
    res, it = float(res), int(it)
    if not converged(res, newton_tol):
        what = ("the Jacobian is singular or the iteration diverged" if not np.isfinite(res)
                else f"relative residual {res:.3g} after {it} Newton iterations")
        raise ConvergenceError(
            f"the start point at {problem.parameter} = {start:g} did not converge "
            f"({what}). Try: an `initial_guess` (unknowns defined by v*v = ... need a nonzero "
            "guess of the right sign), a start value where the response is nearly linear, "
            "more harmonics, or a smaller forcing", source=problem.system.source)
    Uc = np.asarray(Uc)
    if hb.qs.phase is not None:
        _refuse_equilibrium(problem, Uc, start)
    return Uc, it


#: an autonomous start whose oscillation is below this (relative to the unknowns' size) is an
#: equilibrium
EQUILIBRIUM = 1e-8


def _refuse_equilibrium(problem, U, start) -> None:
    """An autonomous start must be a limit cycle: ConvergenceError where Newton reached an
    equilibrium (every harmonic of the unknowns negligible), saying what to give."""
    qs, hb = problem.qs, problem.hb
    X = hb.unpack(U)[0]
    rows = qs.oscillating
    wave = np.max(np.abs(X[rows, 1:]), initial=0.0)
    size = max(np.max(np.abs(X[rows]), initial=0.0), 1.0)
    if wave > EQUILIBRIUM * size:
        return
    first = qs.variables[qs.phase[1]]
    raise ConvergenceError(
        f"the start point at {problem.parameter} = {start:g} converged to an equilibrium (no "
        f"oscillation: every harmonic below {EQUILIBRIUM:g}), not to a limit cycle. An "
        "autonomous start must be an oscillation: give `initial_guess` amplitudes near the "
        f"limit cycle (e.g. {first}: {{c1: A}} with A its amplitude; the guesses of velocities "
        "and algebraic unknowns follow from it) and a first guess of omega close to its "
        "frequency, or start where the limit cycle exists", source=problem.system.source)
