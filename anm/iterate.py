"""Continuation as an iterator: ``init / step / terminate / postprocess``, one step at a time.

As Optimistix's ``_iterate.py``: a :class:`Continuation` is made (init: the start point is
solved, the linear solver chosen), each ``next()`` returns one finished :class:`anm.Step`
(step: cut at the range boundary, corrected where needed, events located on its series), it
stops by itself when the branch ends (terminate: :attr:`Continuation.status`, an
:class:`anm.status.Status`), and :meth:`Continuation.branch` makes the :class:`anm.Branch` of the
steps so far (postprocess) -- also after an interruption::

    problem = anm.PeriodicProblem.from_system(system)
    run = anm.steps(problem, anm.ANM(order=20), anm.Options(start=0.5, end=1.6))
    for step in run:
        print(step.U_end[-1])
    branch = run.branch()

:func:`anm.continuation` is this loop with a progress bar, a callback and Ctrl-C handling.

Where steps are cheap, the compiled kernel (:func:`anm.series.anm_steps`) computes several per
call (as many as take about BATCH_TIME, measured on the previous call) and the next call is
launched from the kernel's own end point before the host has looked at this batch (its steps'
Python runs while the device computes); the launch ahead is kept only where the host ends the
batch exactly there (no cut, correction or stop), so the steps are those of one call at a time.
The iterator hands the buffered steps out one by one: stepping by hand gives the branch of one
call, bitwise.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

from .branch import Branch, Step, horner, series_derivative
from .taylor import geometric_tail, without_geometric
from .bifurcations import Monitor, with_multipliers, without_coincident_folds
from .events import Event, Fold, Kind, locate_events
from .floquet import floquet
from .fourier import max_abs
from .linsolve import linear_solver
from .newton import converged, correct, relative_residual_jit, solve_start
from .options import ANM, PALC, Options
from .problem import PeriodicProblem
from .series import anm_steps, host_series
from .status import Status

#: Wall time one call of the step kernel aims at (it chains steps up to that).
BATCH_TIME = 0.05

#: Launch the next kernel call from the kernel's own end point before the host has looked at
#: the batch (kept only where the host ends the batch exactly there).
SPECULATE = True


class Continuation:
    """The continuation of `problem` by `algorithm` over `options`' range, one step at a time.

    Parameters
    ----------
    problem: the :class:`anm.problem.PeriodicProblem`.
    algorithm: an :class:`anm.options.ANM` (default: ``ANM()``).
    options: an :class:`anm.options.Options` (the range is required).
    U_start: the start vector (the problem's layout) instead of the system's initial guess;
        Newton at ``lambda = options.start`` from it.
    tangent: start from `U_start` as a point of a branch (its parameter kept, Newton
        orthogonal to `tangent`) in the direction `tangent` (e.g. a point and the tangent of
        an earlier branch: a restart from its middle) instead of at ``options.start`` along the
        parameter.
    events: :class:`anm.events.Event` objects (e.g. user test functions) located on every
        step's series as it is taken, besides the fold (:class:`anm.events.Fold`), which is
        always located.
    stability: also compute the Floquet multipliers at every point as it is reached and
        locate the period doublings, Neimark-Sacker and branch points on each step's series
        (:class:`anm.bifurcations.Monitor`; a step is examined when the next one is taken,
        whose LU gives the branch-point test at its end): the Branch then has its
        ``floquet`` and ``special`` fields filled, also when the run is stopped.

    The instance is an iterator of :class:`anm.Step`; :attr:`status` and :attr:`message` say
    why it stopped (None while it runs), :attr:`special_points` holds the events found,
    :meth:`branch` gives the Branch.  Bad input raises InputError, a start point that does not
    converge ConvergenceError.
    """

    def __init__(self, problem: PeriodicProblem, algorithm: ANM | None = None,
                 options: Options | None = None, *, U_start=None, tangent=None,
                 events=(), stability: bool = False):
        if options is None:
            raise TypeError("give the options (at least the range: anm.Options(start=..., "
                            "end=...))")
        self.problem, self.options = problem, options
        self.algorithm = ANM() if algorithm is None else algorithm
        self.events = (Fold(), *events)
        for ev in self.events:
            if not isinstance(ev, Event):
                raise TypeError(f"events must be anm.events.Event objects, got {ev!r}")
            ev.bind(problem.variables, problem.H)
        hb = problem.hb
        self.solver = linear_solver(hb, self.algorithm.linear_solver)
        self.wall0 = time.perf_counter()
        self.lo, self.hi = options.bounds
        if tangent is None:
            self.U0, start_iters = solve_start(problem, self.solver, options.start,
                                               options.newton_tol, options.max_newton,
                                               U_start)
            self.t_prev = np.zeros(hb.size)
            self.t_prev[-1] = options.direction
        else:
            self.U0, start_iters = _start_on_branch(problem, self.solver, U_start, tangent,
                                                    options)
            self.t_prev = np.asarray(tangent, dtype=float) / np.linalg.norm(tangent)
        self.start = problem.expand(self.U0)
        self._bounds = _bounds(problem, self.start, options.bound_factor)
        self.steps: list[Step] = []
        self.special_points: list = []
        self._event_state = [None] * len(self.events)
        self.stats = {"newton_corrections": 0, "newton_iterations": 0,
                      "start_newton_iterations": start_iters, "stride": hb.stride}
        self.status: Status | None = None
        self.message: str | None = None
        self._s0 = 0.0
        self._starts = np.empty((64, hb.size))
        self._capacity = max(1, min(32, 2 ** 17 // ((self.algorithm.order + 1) * hb.size)))
        self._ds = getattr(self.algorithm, "ds", None)
        self._buffer: list = []
        self._pending = None
        self._speculative = None
        self._last = None
        self._limit = 1
        self._t_call = 0.0
        #: Floquet results at the points so far and the special points of the Floquet tests
        #: (stability=True), else None
        self.floquet = self.stability_points = None
        self._monitor = None
        if stability:
            try:
                self.floquet = [floquet(problem, self.start)]
                self._monitor, self.stability_points = Monitor(problem), []
            except _STABILITY_ERRORS as exc:
                self._drop_stability(exc)

    # -- the iterator ------------------------------------------------------------------------

    def __iter__(self):
        return self

    def __next__(self) -> Step:
        while self.status is None:
            if not self._buffer:
                self._refill()
            entry = self._buffer.pop(0)
            before = len(self.steps)
            stop = self._take(*entry)
            if stop is None and len(self.steps) >= self.options.max_steps:
                stop = (Status.MAX_STEPS, {})
            if stop is not None:
                self.terminate(*stop)
            if len(self.steps) > before:
                return self.steps[-1]
        raise StopIteration

    def terminate(self, status: Status, context: dict | None = None) -> None:
        """End the continuation with `status` (its message filled from `context`); the steps
        so far are kept.  Used by the iterator itself and by callers that stop it (Ctrl-C)."""
        if self.status is not None:
            return
        context = dict(context or {})
        context.setdefault("parameter", self.problem.parameter)
        context.setdefault("max_steps", self.options.max_steps)
        context.setdefault("steps", len(self.steps))
        context.setdefault("cause", "by the user")
        self.status = Status(status)
        self.message = self.status.message(**context)
        self._buffer, self._pending, self._speculative = [], None, None
        if self._monitor is not None:
            try:
                self.stability_points += self._monitor.finish()
            except KeyboardInterrupt:      # the points found so far are kept
                pass

    def branch(self) -> Branch:
        """The :class:`anm.Branch` of the steps taken so far (postprocess)."""
        stats = dict(self.stats)
        stats["steps"] = len(self.steps)
        stats["solver"] = solver_summary(self.problem, self.solver)  # after the steps
        stats["wall_time"] = time.perf_counter() - self.wall0
        status, message = self.status, self.message
        if status is None:
            status, message = Status.INTERRUPTED, ("stopped by the caller after "
                                                   f"{len(self.steps)} steps; the branch so far "
                                                   "is kept")
        return Branch.from_steps(system=self.problem.system, variables=self.problem.variables,
                                 H=self.problem.H, harmonics=self.problem.harmonics,
                                 parameter=self.problem.parameter,
                                 steps=self.steps, start=self.start, status=status,
                                 message=message, stats=stats, stride=self.problem.stride,
                                 problem=self.problem, algorithm=self.algorithm,
                                 options=self.options, events=list(self.special_points),
                                 floquet=None if self.floquet is None else list(self.floquet),
                                 special=self._special())

    def _special(self):
        """The complete special-point record (folds with their multipliers, the Floquet tests'
        points), where stability was asked for."""
        if self.stability_points is None:
            return None
        folds = [with_multipliers(self.problem, p) for p in without_coincident_folds(
            [p for p in self.special_points if p.kind is Kind.FOLD], self.stability_points)]
        return sorted(folds + self.stability_points, key=lambda p: p.s)

    # -- one kernel call: several steps --------------------------------------------------------

    def _launch(self, U, t, n):
        alg, hb = self.algorithm, self.problem.hb
        if isinstance(alg, PALC):
            return self._predict_correct(U, t)
        if not self.solver.compiled:        # one step, on the host, in the kernel's layout
            step = host_series(hb, self.solver, U, t, alg.tolerance, alg.max_step, alg.order)
            return (1, False, step[4], step[5], *(np.asarray(v)[None] for v in step))
        return anm_steps(hb.ops, U, t, alg.tolerance, alg.max_step, alg.residual_tol,
                         self.lo, self.hi, n, order=alg.order, capacity=self._capacity)

    def _predict_correct(self, U, t):
        """One step of the predictor-corrector (PALC) as a one-step batch: the Hermite cubic
        between U and the corrected end as its series."""
        alg, hb = self.algorithm, self.problem.hb
        U, t = np.asarray(U, dtype=float), np.asarray(t, dtype=float)
        ds = self._ds
        while True:
            V, it, res = correct(hb, self.solver, U + ds * t, t, alg.tol, alg.max_iter)
            res, it = float(res), int(it)
            if np.isfinite(res) and res <= alg.tol:
                break
            ds /= 2
            if ds < self.options.min_step:     # no corrected end: the driver's correction
                series = np.stack([U, t, 0 * t, 0 * t])    # fails too, and says so
                return (1, False, U + ds * t, t, series[None], np.array([ds]),
                        np.array([True]), np.array([np.inf]), (U + ds * t)[None], t[None],
                        np.array([np.nan]))
        V = np.asarray(V)
        e = np.zeros(hb.size)
        e[-1] = 1.0
        t1 = self.solver.factor(hb, V, t).solve(e)
        t1 = t1 / np.linalg.norm(t1)
        # Hermite cubic in a = t . (U(a) - U): U(0) = U, U'(0) = t, U(ds) = V, U'(ds) = t1/(t.t1)
        m0, m1 = t, t1 / (t @ t1)
        c2 = (3 * (V - U) / ds - 2 * m0 - m1) / ds
        c3 = (2 * (U - V) / ds + m0 + m1) / ds ** 2
        series = np.stack([U, m0, c2, c3])
        self._ds = min(ds * 1.5, alg.ds_max) if it <= 2 else ds / 1.5 if it >= 5 else ds
        # (the sign of det [J; t] is the start's: unknown here, found from the points later)
        return (1, False, V, t1, series[None], np.array([ds]), np.array([True]),
                np.array([float(relative_residual_jit(hb.ops, jnp.asarray(V)))]), V[None],
                t1[None], np.array([np.nan]))

    def _refill(self):
        """The next batch of kernel steps into the buffer (launching the call after it)."""
        remaining = self.options.max_steps - len(self.steps)
        if self._pending is None:
            if (self._speculative is not None and self._last is not None
                    and np.array_equal(self.U0, self._last[0])
                    and np.array_equal(self.t_prev, self._last[1])):
                self._pending = self._speculative
            else:
                n = 1 if not self.steps else min(self._limit, remaining)
                self._pending = self._launch(self.U0, self.t_prev, n)
                self._t_call = time.perf_counter()
            self._speculative = None
        pending = self._pending
        count, clean, U_last, t_last, *batch = jax.device_get(pending)
        count = int(count)
        per_step = (time.perf_counter() - self._t_call) / max(count, 1)
        self._limit = max(1, min(self._capacity, int(BATCH_TIME / per_step)))
        ahead = min(self._limit, remaining - count)
        if SPECULATE and clean and ahead > 0:
            self._speculative = self._launch(pending[2], pending[3], ahead)
        self._t_call = time.perf_counter()
        self._last = (U_last, t_last)
        self._pending = None
        self._buffer = [tuple(b[j] for b in batch) for j in range(count)]

    def _take(self, series, a_max, ok, res, U_a, t_a, sign=np.nan):
        """Finish one kernel step (cut, correct, record, events); (status, context) if it ends
        the branch, else None, with U0 and t_prev moved to its end."""
        problem, options, alg = self.problem, self.options, self.algorithm
        if not ok:
            return Status.SINGULAR, {"value": self.U0[-1]}
        a_kernel = a_max = float(a_max)
        over = _across_branch_point(series, a_max, alg)
        if over is not None:        # the step's end beyond the branch point that shortened it
            series, a_max = over
            a_kernel, res, U_a = np.nan, None, None
            self._buffer, self._speculative = [], None  # the kernel's next steps start short
            self.stats["branch_points_crossed"] = self.stats.get("branch_points_crossed", 0) + 1
        cut = _boundary_cut(series[:, -1], a_max, self.lo, self.hi, self.hi - self.lo)
        if cut is not None:
            a_max, res, U_a = cut, None, None
        step, U_end, ok, iters = _finish_step(problem, self.solver, alg, options, series,
                                              a_max, self._s0, res,
                                              fixed_lambda=cut is not None, U_end=U_a)
        if not ok:
            return Status.CORRECTION_FAILED, {"value": self.U0[-1]}
        self.stats["newton_iterations"] += iters
        self.stats["newton_corrections"] += step.corrected
        step.det_sign = float(sign)
        if problem.size != problem.full_size:       # a lattice, or auxiliaries with more harmonics
            step = dataclasses.replace(step, U_end=problem.expand(step.U_end),
                                       slots=problem.hb.slots, full_size=problem.full_size)
        steps = self.steps
        steps.append(step)
        if len(steps) > len(self._starts):              # the step starts, one row each
            self._starts = np.concatenate([self._starts, np.empty_like(self._starts)])
        self._starts[len(steps) - 1] = series[0]
        found = self._locate_events(len(steps) - 1, step)
        if self._monitor is not None:
            try:
                fl = floquet(problem, step.U_end)
                k = len(steps) - 1
                self.stability_points += self._monitor.push(
                    k, step, steps[-2].U_end if k else self.start,
                    self.floquet[-1], step.U_end, fl,
                    [p for p in found if p.kind is Kind.FOLD])
                self.floquet.append(fl)
            except _STABILITY_ERRORS as exc:
                self._drop_stability(exc)
        self._s0 += step.length
        away = _outside(self._bounds, step.U_end)
        if away is not None:
            return Status.OUT_OF_BOUNDS, {"value": step.U_end[-1], **away}
        if cut is not None and step.length == a_max:
            end = abs(U_end[-1] - options.end) <= abs(U_end[-1] - options.start)
            return (Status.END if end else Status.START), {"value": U_end[-1]}
        if _returned(steps, self._starts, U_end):
            return Status.CLOSED, {"value": U_end[-1]}
        if step.length < options.min_step:
            return Status.STEP_COLLAPSED, {"value": U_end[-1], "length": step.length}
        if step.length == a_kernel:
            self.t_prev = t_a                   # the kernel's unit tangent at the step end
        else:
            tangent = horner(series_derivative(series), step.length)
            self.t_prev = tangent / np.linalg.norm(tangent)
        self.U0 = U_end
        return None

    def _drop_stability(self, exc) -> None:
        """Go on without the in-loop stability (Branch.stability() says why if asked)."""
        self._monitor = self.floquet = self.stability_points = None
        self.stats["stability_error"] = f"{type(exc).__name__}: {exc}"

    def _locate_events(self, k: int, step: Step) -> list:
        if not self.events:
            return []
        found, self._event_state = locate_events(self.events, k, step, self._event_state)
        self.special_points.extend(found)
        return found


#: what a Floquet computation raises on a system it cannot take (InputError and numpy's
#: LinAlgError are ValueErrors)
_STABILITY_ERRORS = (ValueError, ArithmeticError)


def steps(problem: PeriodicProblem, algorithm: ANM | None = None, options: Options | None = None,
          **kwargs) -> Continuation:
    """The continuation as an iterator of steps (:class:`Continuation`)."""
    return Continuation(problem, algorithm, options, **kwargs)


def _start_on_branch(problem, solver, U, tangent, options):
    """A start point on a branch: Newton orthogonal to `tangent` from `U` (the problem's
    layout), or ConvergenceError."""
    from .errors import ConvergenceError, InputError

    if U is None:
        raise InputError("a start `tangent` needs the start point `U_start` with it")
    U = np.array(U, dtype=float).reshape(-1)
    t = np.array(tangent, dtype=float).reshape(-1)
    if U.shape != (problem.size,) or t.shape != (problem.size,):
        raise InputError(f"the start point and tangent need {problem.size} entries each (the "
                         f"problem's layout), got {U.size} and {t.size}")
    Uc, it, res = correct(problem.hb, solver, U, t / np.linalg.norm(t), options.newton_tol,
                          max(50, options.max_newton))
    if not converged(res, options.newton_tol):
        raise ConvergenceError(f"the start point at {problem.parameter} = {U[-1]:.10g} is not "
                               f"on a branch (relative residual {float(res):.3g} after Newton): "
                               "give a point of a computed branch", source=problem.system.source)
    return np.asarray(Uc), int(it)


def _bounds(problem: PeriodicProblem, start, factor: float) -> list:
    """(unknown, its coefficients' slice in the full layout, bound, why) of every bounded
    natural unknown: the system's `bounds`, else `factor` times the largest peak of the start
    point's natural unknowns (none where the factor is 0 or the start is zero)."""
    qs = problem.qs
    w = 2 * problem.H + 1
    rows = qs.oscillating
    X = np.asarray(start)[:-1].reshape(qs.n, w)
    peak = float(np.max(max_abs(X[rows]), initial=0.0)) if rows else 0.0
    given = problem.system.bounds or {}
    out = []
    for i in rows:
        name, where = qs.variables[i], slice(i * w, (i + 1) * w)
        if name in given:
            out.append((name, where, given[name], "the system's `bounds`"))
        elif factor > 0 and peak > 0:
            out.append((name, where, factor * peak,
                        f"bound_factor {factor:g} x the start's largest peak {peak:.3g}"))
    return out


def _outside(bounds: list, U) -> dict | None:
    """The first bounded unknown whose peak at U (full layout) exceeds its bound, else None."""
    for name, where, bound, why in bounds:
        X = U[where]
        if np.sum(np.abs(X)) <= bound:       # the peak is at most the sum of the coefficients
            continue
        peak = float(max_abs(X)[0])
        if peak > bound:
            return {"unknown": name, "peak": peak, "bound": bound, "why": why}
    return None


def solver_summary(problem: PeriodicProblem, solver) -> str:
    """One line saying how the steps are solved (for summaries and the HDF5 file)."""
    hb = problem.hb
    full = hb.full_size
    dense = solver.name == "dense"
    lu = solver.describe(hb)
    if hb.keep is not None:
        aux = (f"{hb.size} of its {hb.unmasked.size} unknowns: auxiliaries with {hb.H_full} "
               f"harmonics, primaries with {hb.harmonics}")
        if hb.stride > 1:
            return (f"harmonic lattice of {hb.stride} (harmonics 0, {hb.stride}, ... solved, "
                    f"the others exactly zero); {lu}, {aux}")
        return f"dense LU of the full Jacobian ({aux})" if dense else f"{lu} ({aux})"
    if hb.stride == 1:
        return (f"dense LU of the full Jacobian ({full} unknowns)" if dense
                else f"{lu}: every harmonic")
    return (f"harmonic lattice of {hb.stride}: harmonics 0, {hb.stride}, ..., "
            f"{hb.stride * hb.H} solved, the others exactly zero; {lu} instead of {full}")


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


#: a step is taken across a simple branch point ahead of it (its series' geometric part, see
#: :func:`anm.taylor.geometric_tail`) where the point lies within CROSS_REACH of the step's
#: range (it is what shortened the step) and the series without its geometric part reaches
#: CROSS_BEYOND times as far as the point
CROSS_REACH = 4.0
CROSS_BEYOND = 1.2


def _across_branch_point(series, a_max, alg):
    """(series, range) of a step taken across the simple branch point that shortens it: the
    series without its geometric part and that series' own range of validity; None where the
    step's series is not geometric at its end or the point is not just ahead.

    Without it the steps shrink towards the point one after another (the series' radius is
    the distance to it), and may slide onto the other branch there; the regular part of the
    series is the branch through the point (Cochelin and Medale 2013), and the step's end,
    past it, is corrected as any step's is where its residual is too large."""
    if not isinstance(alg, ANM):
        return None
    tail = geometric_tail(np.asarray(series))
    if tail is None:
        return None
    alpha, v = tail
    a_point = 1.0 / alpha
    if not a_max < a_point < CROSS_REACH * a_max:
        return None
    clean = without_geometric(np.asarray(series), alpha, v)
    N = clean.shape[0] - 1
    a_clean = min((alg.tolerance / np.linalg.norm(clean[N - 1])) ** (1.0 / (N - 2)),
                  alg.max_step)
    if a_clean < CROSS_BEYOND * a_point:
        return None
    return clean, a_clean


def _finish_step(problem, solver, alg, options, series, a_max, s0, res=None,
                 fixed_lambda=False, U_end=None):
    """End point of a step: evaluate, correct only if needed; halve the step if Newton fails.
    `res`, `U_end`: the relative residual and the series at `a_max` if already known;
    `fixed_lambda`: correct at the end's parameter value (the last step, cut at the range
    boundary) instead of orthogonally.  Newton uses the steps' linear solver."""
    hb = problem.hb
    for _ in range(6):
        if U_end is None:
            U_end = horner(series, a_max)
        if res is None:
            res = float(relative_residual_jit(hb.ops, jnp.asarray(U_end)))
        if res <= alg.residual_tol:
            return Step(series=series, length=a_max, s0=s0, corrected=False,
                        residual=res, U_end=U_end), U_end, True, 0
        if fixed_lambda:
            direction = np.zeros(hb.size)
            direction[-1] = 1.0
        else:
            tangent = horner(series_derivative(series), a_max)
            direction = tangent / np.linalg.norm(tangent)
        Uc, it, rc = correct(hb, solver, U_end, direction, options.newton_tol,
                             options.max_newton)
        if converged(rc, options.newton_tol):
            Uc = np.asarray(Uc)
            return Step(series=series, length=a_max, s0=s0, corrected=True, residual=res,
                        U_end=Uc), Uc, True, int(it)
        a_max *= 0.5
        res = U_end = None
    return None, None, False, 0
