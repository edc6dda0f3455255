"""The algorithm and the options of a continuation, validated on construction.

As BifurcationKit keeps ``PALC()``/``ANM(order, tol)`` apart from ``ContinuationPar``, a
continuation here is a problem (:class:`anm.problem.PeriodicProblem`: what is solved), an
algorithm (:class:`ANM`: how a step is computed) and options (:class:`Options`: the range and
when to stop).  Both are frozen dataclasses whose bad values raise :class:`InputError` quoting
them.  The YAML block ``continuation:`` (:class:`anm.system.ContinuationSettings`) is the flat
record of all three; its ``algorithm`` and ``options`` are these objects.

These are plain records: the machinery that runs an algorithm is :mod:`anm.iterate` (and
:mod:`anm.series` for the ANM step).
"""

from __future__ import annotations

import dataclasses
import math

from .errors import InputError

#: the values of ``linear_solver`` (or an anm.linsolve.LinearSolver instance)
LINEAR_SOLVERS = ("auto", "dense", "sparse")
#: the values of ``lattice``
LATTICES = ("auto", "full")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) or (
        isinstance(v, float) and v.is_integer())


def _coerce(obj, floats=(), ints=()):
    for f in floats:
        v = getattr(obj, f)
        if _finite(v):
            object.__setattr__(obj, f, float(v))
    for f in ints:
        v = getattr(obj, f)
        if _is_int(v):
            object.__setattr__(obj, f, int(v))


def _linear_solver_check(value):
    """The check of a `linear_solver` setting: a name of LINEAR_SOLVERS or a solver object."""
    ok = value in LINEAR_SOLVERS if isinstance(value, str) else hasattr(value, "factor")
    return ok, (f"`linear_solver` must be one of {', '.join(LINEAR_SOLVERS)} or an "
                f"anm.linsolve.LinearSolver, got {value!r}")


def _check(checks):
    for ok, msg in checks:
        if not ok:
            raise InputError(msg, where="continuation")


@dataclasses.dataclass(frozen=True)
class ANM:
    """The Asymptotic Numerical Method: Taylor series of order `order` in a pseudo-arclength,
    one factorisation of the bordered Jacobian per step (:mod:`anm.series`).

    order: order N of each step's series.
    tolerance: range-of-validity tolerance epsilon: a step ends where the last series term
        reaches epsilon (``a_max = (epsilon/||U_N||)**(1/(N-1))``, ``||U_1|| = 1``).
    residual_tol: a step end whose relative residual exceeds this is corrected by Newton.
    max_step: cap on the step length (for nearly linear problems whose series end early).
    linear_solver: how the bordered Jacobian is factored (:mod:`anm.linsolve`): "dense" (the
        compiled kernel's LU), "sparse" (SuperLU on the host, bordered or condensed), "auto"
        (the sparse LU where it pays: :meth:`anm.linsolve.SparseLU.pays`), or a
        :class:`anm.linsolve.LinearSolver`.
    """

    order: int = 20
    tolerance: float = 1e-8
    residual_tol: float = 1e-7
    max_step: float = 1e3
    linear_solver: object = "auto"

    def __post_init__(self):
        _coerce(self, floats=("tolerance", "residual_tol", "max_step"), ints=("order",))
        _check([
            (_is_int(self.order) and 2 <= self.order <= 60,
             f"`order` must be an integer between 2 and 60, got {self.order!r}"),
            (_finite(self.tolerance) and 0 < self.tolerance < 1,
             f"`tolerance` must be a number in (0, 1), e.g. 1e-8, got {self.tolerance!r}"),
            (_finite(self.residual_tol) and self.residual_tol > 0,
             f"`residual_tol` must be a positive number, got {self.residual_tol!r}"),
            (_finite(self.max_step) and self.max_step > 0,
             f"`max_step` must be a positive number, got {self.max_step!r}"),
            _linear_solver_check(self.linear_solver),
        ])


@dataclasses.dataclass(frozen=True)
class PALC:
    """Newton pseudo-arclength continuation, the predictor-corrector of AUTO, MatCont and
    NLvib: a tangent predictor of length ds, Newton on [R(U) = 0, t . (U - U_pred) = 0], the
    step adapted to Newton's iteration count (x 1.5 at <= 2 iterations, / 1.5 at >= 5, / 2 where
    Newton fails); between its points the branch is the cubic Hermite interpolant of the ends
    and their tangents (the folds and events are located on it).

    ds: the first step; ds_max: the largest; tol: Newton's relative residual; max_iter: Newton
    iterations per step; linear_solver: as for :class:`ANM`.
    """

    ds: float = 0.05
    ds_max: float = 0.5
    tol: float = 1e-9
    max_iter: int = 8
    linear_solver: object = "auto"

    #: the Hermite interpolant's degree (the order of its steps' series)
    order = 3
    #: a step end is a Newton solution: corrected only at the range boundary's cut
    residual_tol = 1e-7

    def __post_init__(self):
        _coerce(self, floats=("ds", "ds_max", "tol"), ints=("max_iter",))
        _check([
            (_finite(self.ds) and self.ds > 0, f"`ds` must be a positive number, got {self.ds!r}"),
            (_finite(self.ds_max) and self.ds_max >= self.ds,
             f"`ds_max` must be a number >= ds = {self.ds!r}, got {self.ds_max!r}"),
            (_finite(self.tol) and 0 < self.tol < 1,
             f"`tol` must be a number in (0, 1), got {self.tol!r}"),
            (_is_int(self.max_iter) and self.max_iter >= 1,
             f"`max_iter` must be a positive integer, got {self.max_iter!r}"),
            _linear_solver_check(self.linear_solver),
        ])


@dataclasses.dataclass(frozen=True)
class Options:
    """Where a continuation runs and when it stops.

    start, end: the range of the continuation parameter; the branch starts at `start` and
        stops when it leaves [start, end] (either side).
    max_steps: the continuation stops after this many steps.
    min_step: a step shorter than this (in arclength) stops the continuation.
    newton_tol: Newton (start point, corrections) stops below this relative residual.
    max_newton: Newton iterations allowed per correction (the start point: at least 50).
    bound_factor: the continuation stops (status ``out_of_bounds``) when the peak of an unknown
        exceeds this factor times the largest peak of the start point's unknowns (a branch that
        runs away); 0: no such bound.  Explicit bounds per unknown: the system's `bounds`.
    """

    start: float
    end: float
    max_steps: int = 500
    min_step: float = 1e-9
    newton_tol: float = 1e-11
    max_newton: int = 15
    bound_factor: float = 1e5

    def __post_init__(self):
        _coerce(self, floats=("start", "end", "min_step", "newton_tol", "bound_factor"),
                ints=("max_steps", "max_newton"))
        _check([
            (_finite(self.start), f"`start` must be a finite number, got {self.start!r}"),
            (_finite(self.end), f"`end` must be a finite number, got {self.end!r}"),
            (_is_int(self.max_steps) and self.max_steps >= 1,
             f"`max_steps` must be a positive integer, got {self.max_steps!r}"),
            (_finite(self.newton_tol) and self.newton_tol > 0,
             f"`newton_tol` must be a positive number, got {self.newton_tol!r}"),
            (_is_int(self.max_newton) and self.max_newton >= 1,
             f"`max_newton` must be a positive integer, got {self.max_newton!r}"),
            (_finite(self.min_step) and self.min_step > 0,
             f"`min_step` must be a positive number, got {self.min_step!r}"),
            (_finite(self.bound_factor) and self.bound_factor >= 0,
             f"`bound_factor` must be a number >= 0 (0: no bound), got {self.bound_factor!r}"),
        ])
        if self.start == self.end:
            raise InputError("`start` and `end` are equal: give a range to continue over",
                             where="continuation")

    @property
    def bounds(self) -> tuple[float, float]:
        """(lo, hi): the range, ordered."""
        return min(self.start, self.end), max(self.start, self.end)

    @property
    def direction(self) -> float:
        """+1 when the range runs upwards (start < end), -1 downwards."""
        return 1.0 if self.end > self.start else -1.0
