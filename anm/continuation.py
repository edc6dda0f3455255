"""The one-call continuation: a system and its settings in, a :class:`anm.Branch` out.

:func:`continuation` maps the system's ``continuation:`` settings (updated by keyword
overrides) onto the three objects of a continuation -- the problem
(:class:`anm.problem.PeriodicProblem`), the algorithm (:class:`anm.options.ANM`) and the options
(:class:`anm.options.Options`) -- and runs the iterator of :mod:`anm.iterate` to its end with a
progress bar, a callback per step and Ctrl-C handling (the steps done are always kept).
:func:`periodic_solution` is its start point alone.

Where the pieces live: the ANM step is :mod:`anm.series`, Newton :mod:`anm.newton`, the linear
solvers :mod:`anm.linsolve`, the stepping and the stops :mod:`anm.iterate`, events and special
points :mod:`anm.events`.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Callable

import numpy as np

from . import interrupt
from .accuracy import Guard
from .branch import Branch, Step
from .errors import InputError
from .floquet import blas_threads
from .iterate import Continuation
from .linsolve import linear_solver
from .newton import solve_start
from .problem import PeriodicProblem
from .status import Status
from .system import ContinuationSettings, System
from .torus import ExpandedSystem, TorusGuard


def problem_of(system: System, U_start=None, stride: int | None = None) -> PeriodicProblem:
    """The problem of `system`'s continuation settings (parameter, harmonics, lattice)."""
    settings = system.continuation
    return PeriodicProblem.from_system(system, settings.parameter, lattice=settings.lattice,
                                       U_start=U_start, stride=stride,
                                       auxiliary_harmonics=settings.auxiliary_harmonics)


def continuation(system: System, *, progress: bool = False,
                 callback: Callable[[Step], None] | None = None, U_start=None,
                 stride: int | None = None, events=(), algorithm=None,
                 stability: bool = False, problem: PeriodicProblem | None = None,
                 tangent=None, **overrides) -> Branch:
    """Continue the periodic solutions of `system` over its continuation range.

    Parameters
    ----------
    system: the system (its ``continuation`` settings are used, updated by `overrides`).
    progress: show a progress bar (parameter value and step count) on stderr.
    callback: called with each finished :class:`Step` (e.g. to write results incrementally);
        if it returns ``(status, context)`` the branch stops there with that
        :class:`anm.Status` (e.g. :class:`anm.accuracy.Guard`); one with a ``bind`` method is
        given the problem first.
    U_start: a full start vector (same layout as the HBM unknowns) instead of Newton from
        ``system.initial_guess``.
    tangent: with `U_start`, start from it as a point of a branch (its parameter kept, anywhere
        in the range) in the direction `tangent` (full layout), instead of at the range's
        ``start`` along the parameter (branch switching starts so).
    stride: the harmonic lattice to solve (default: chosen by the ``lattice`` setting, see
        :func:`anm.problem.choose_stride`); the branch is in the full layout of H harmonics
        either way.
    events: user events (:class:`anm.events.Event`) located on the series besides the folds;
        found in ``branch.events``.
    algorithm: the algorithm instead of the settings' ANM (e.g. ``anm.PALC(ds_max=0.1)``,
        the Newton predictor-corrector).
    problem: the problem to continue, already built (e.g. an earlier branch's
        ``branch.problem``: branch switching continues on it instead of building it again);
        its system, parameter and harmonics must be those of the settings.
    stability: compute the Floquet multipliers and locate the period doublings,
        Neimark-Sacker and branch points while continuing (``branch.floquet`` and
        ``branch.special`` filled; otherwise :meth:`Branch.stability` and
        :meth:`Branch.special_points` compute them afterwards, the same way).
    overrides: ``harmonics=`` and any field of :class:`ContinuationSettings`
        (``parameter, start, end, order, tolerance, max_steps, lattice, linear_solver, ...``).

    Returns
    -------
    Branch -- also when the continuation stops early (singular Jacobian, step collapse,
    Ctrl-C): ``branch.status`` and ``branch.message`` say why, and the points computed so far are
    kept.  Bad input raises :class:`InputError`, a start point that does not converge
    :class:`ConvergenceError`.
    """
    system = _with_overrides(system, overrides)
    settings = system.continuation
    if problem is None:
        problem = problem_of(system, U_start, stride)
    elif (problem.parameter != settings.parameter or problem.harmonics != system.harmonics
          or problem.system.period != system.period):
        raise InputError(f"the problem given ({problem!r}) is not the one of the settings "
                         f"(parameter {settings.parameter!r}, H = {system.harmonics}, period "
                         f"{system.period}): build it from them, or leave `problem` out",
                         where="continuation")
    if U_start is not None:
        U_start = problem.compress(problem.full_vector(U_start, "the start vector"))
    if tangent is not None:
        if U_start is None:
            raise InputError("a start `tangent` needs the start point `U_start` it leaves from",
                             where="continuation")
        tangent = problem.compress(problem.full_vector(tangent, "the start tangent"))
        lo, hi = settings.options.bounds
        if not lo <= float(U_start[-1]) <= hi:
            raise InputError(f"the start point's {settings.parameter} = {float(U_start[-1]):.10g}"
                             f" lies outside the range [{lo:.10g}, {hi:.10g}]: widen `start` and "
                             "`end` to hold it", where="continuation")
    qs = problem.qs
    if settings.max_error > 0 and isinstance(qs, ExpandedSystem):
        raise InputError("max_error (the error estimates of anm.accuracy) does not apply to a "
                         "torus: its resolution in theta2 is checked by anm.torus.TorusGuard "
                         "(status torus_unresolved); set max_error: 0", where="continuation")
    if stability and isinstance(qs, ExpandedSystem):
        raise InputError("stability=True computes Floquet multipliers, which a torus does not "
                         "have: its stability is anm.quasiperiodic.torus_stability(branch)",
                         where="continuation")
    if not any(t.trig for t in qs.terms) and qs.phase is None and \
            not isinstance(qs, ExpandedSystem):
        warnings.warn(f"{system.name}: no equation depends on time (an autonomous system): its "
                      "periodic solutions (limit cycles) need `autonomous: true` (omega an "
                      "unknown with a phase condition); this continuation follows the solution "
                      "the start point converges to (typically an equilibrium)",
                      stacklevel=2)
    run = Continuation(problem, settings.algorithm if algorithm is None else algorithm,
                       settings.options, U_start=U_start, tangent=tangent, events=events,
                       stability=stability)
    bar = _progress_bar(progress)
    callback = _callbacks(callback, settings.max_error)
    if isinstance(qs, ExpandedSystem):
        callback = _both(callback, TorusGuard())
    if hasattr(callback, "bind"):
        callback.bind(problem)
    try:
        # one BLAS thread for the small dense LUs (the threads policy: anm.floquet.blas_threads)
        with blas_threads(problem.hb.size):
            # a stop signal (anm.interrupt) ends the run at a step boundary
            for step in ([] if interrupt.requested() else run):
                stop = callback(step) if callback is not None else None
                if stop is not None:
                    run.terminate(*stop)
                    break
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"{problem.parameter}={step.U_end[-1]:.6g}")
                if interrupt.requested():
                    break
        if interrupt.requested():
            run.terminate(Status.INTERRUPTED, {"cause": f"by {interrupt.requested()}"})
    except KeyboardInterrupt:
        run.terminate(Status.INTERRUPTED, {"cause": f"by {interrupt.requested()}"
                                           if interrupt.requested() else "by the user"})
    except Exception as exc:  # noqa: BLE001 - never lose the steps already computed
        run.terminate(Status.ERROR, {"error": f"{type(exc).__name__}: {exc}"})
    finally:
        if bar is not None:
            bar.close()
    return run.branch()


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
    settings = system.continuation
    problem = problem_of(system, U_guess)
    if U_guess is not None:
        U_guess = problem.full_vector(U_guess, "U_guess")
        U_guess[-1] = settings.start
        U_guess = problem.compress(U_guess)
    solver = linear_solver(problem.hb, settings.linear_solver)
    options = settings.options
    return problem.expand(solve_start(problem, solver, options.start, options.newton_tol,
                                      options.max_newton, U_guess)[0])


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


def _callbacks(callback, max_error: float):
    """The user's callback and, where the settings give `max_error`, the accuracy guard
    (anm.accuracy.Guard), as one callback: the first stop either asks for wins."""
    if not max_error > 0 or isinstance(callback, Guard):
        return callback
    return _both(callback, Guard(max_error))


def _both(callback, guard):
    """The user's `callback` and a `guard` (bound to the problem too) as one callback: the
    first stop either asks for wins."""
    if callback is None:
        return guard

    class Both:
        def bind(self, problem):
            guard.bind(problem)
            if hasattr(callback, "bind"):
                callback.bind(problem)

        def __call__(self, step):
            stop = callback(step)
            return stop if stop is not None else guard(step)

    return Both()


def _progress_bar(enabled):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc="anm continue", unit="step", leave=False,
                dynamic_ncols=True)
