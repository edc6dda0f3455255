"""A branch of periodic solutions: points, per-step Taylor series, and what users ask of them.

A branch read back from HDF5 (:func:`anm.load`) works without compiling anything (its problem,
:attr:`Branch.problem`, is rebuilt from the system text only where stability or switching asks).
Coefficient layout of an unknown: ``[c0, c1, s1, ..., cH, sH]`` (see :mod:`anm.hbm`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Sequence

import numpy as np
from scipy.optimize import brentq

from .bifurcations import special_points, without_coincident_folds
from .events import Fold, Kind, scan
from .floquet import floquets
from .fourier import max_abs, max_value, synthesize, torus_values
from .problem import PeriodicProblem
from .status import Status
from .taylor import Step, horner, series_derivative
from . import torus as _torus
from .writer import save

__all__ = ["Branch", "Step", "horner", "max_abs", "max_value", "series_derivative",
           "synthesize"]



class Branch:
    """A continued branch of periodic solutions.

    Attributes
    ----------
    system: the :class:`anm.System` it was computed for.
    variables: the unknowns; H: harmonics; parameter: the continuation parameter.
    steps: the ANM steps (each with its Taylor series and length).
    points: array (P, size): the start point and every step end point.
    s: arclength of each point.
    status: why the continuation stopped (an :class:`anm.status.Status`, equal to its code:
        "end", "start", "max_steps", "closed", "singular", "step_collapsed",
        "correction_failed", "interrupted", "error"); message: the same, said for a user.
    stats: counters (steps, newton_corrections, newton_iterations, wall_time, ...).
    problem, algorithm, options: what computed it (:class:`anm.problem.PeriodicProblem`,
        :class:`anm.options.ANM`, :class:`anm.options.Options`); a loaded branch rebuilds its
        problem from the system on first use, and has no algorithm or options objects (the
        settings are in the file).
    events: the special points located while it was continued (folds and the user's events,
        :class:`anm.events.SpecialPoint`), or None (then found on first use).
    special: the special-point analysis of :meth:`special_points` (None until computed).
    floquet: the Floquet results at every point (:meth:`stability`; None until computed).
    """

    def __init__(self, *, system, variables: Sequence[str], H: int, parameter: str,
                 steps: list[Step], points: np.ndarray, status: str, message: str,
                 stats: dict[str, Any], stride: int = 1, problem=None, algorithm=None,
                 options=None, events: list | None = None, special: list | None = None,
                 floquet: list | None = None, harmonics: int | None = None):
        self.system = system
        self.variables = tuple(variables)
        #: harmonics of the layout of the points (those of the auxiliaries where they carry
        #: more than the primaries: then the primaries' coefficients above `harmonics` are 0)
        self.H = int(H)
        #: harmonics of the primary unknowns (the system's `harmonics`)
        self.harmonics = self.H if harmonics is None else int(harmonics)
        #: the harmonic lattice solved: only harmonics that are multiples of `stride` are
        #: nonzero (1: all); stability is then computed on that lattice (anm.stability)
        self.stride = int(stride)
        self.parameter = parameter
        self.steps = steps
        self.points = np.asarray(points, dtype=float).reshape(-1, len(self.variables) *
                                                                (2 * self.H + 1) + 1)
        self.status = Status.parse(status)
        self.message = message
        self.stats = dict(stats)
        self.s = np.concatenate([[0.0], np.cumsum([st.length for st in steps])])[
            : len(self.points)]
        self._problem = problem
        self.algorithm = algorithm
        self.options = options
        self.events = events
        self.special = special
        self.floquet = floquet
        #: the error estimates at the points (anm.accuracy.error_estimates; None until computed)
        self.accuracy = None
        #: the physical quantities stored in the file it was read from (anm.units.Table), or
        #: None: anm.units.table(branch) computes them from the points
        self.physical = None
        #: a torus' (Lyapunov exponents (P, n), stable (P,)) where computed
        #: (anm.quasiperiodic.torus_stability), else None
        self.torus_stability = None

    @property
    def problem(self):
        """The :class:`anm.problem.PeriodicProblem` the branch solves (built from the system,
        once, where the branch was loaded from a file)."""
        if self._problem is None:
            self._problem = PeriodicProblem.from_system(self.system, self.parameter,
                                                        harmonics=self.harmonics,
                                                        stride=self.stride,
                                                        auxiliary_harmonics=self.H)
        return self._problem

    @classmethod
    def from_steps(cls, *, start, steps, **fields):
        """The branch of `steps` from the point `start` (the other fields as for the class)."""
        points = [start] + [st.U_end for st in steps]
        return cls(steps=steps, points=np.array(points), **fields)

    # -- basic columns -----------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        lo, hi = (self.param.min(), self.param.max()) if len(self) else (np.nan, np.nan)
        return (f"Branch({self.system.name!r}, {len(self.steps)} steps, {len(self)} points, "
                f"{self.parameter} in [{lo:.6g}, {hi:.6g}], status={str(self.status)!r})")

    @property
    def period(self) -> int:
        return self.system.period

    @property
    def param(self) -> np.ndarray:
        """The continuation parameter at the points."""
        return self.points[:, -1]

    @property
    def omega(self) -> np.ndarray:
        """The angular frequency omega at the points (NaN if the system has none)."""
        if self.parameter == "omega":
            return self.param.copy()
        if "omega" in self.variables:   # solved for: autonomous, or a fold curve's constant
            return self.coefficients("omega")[:, 0].copy()
        return np.full(len(self), self.system.parameters.get("omega", np.nan))

    @property
    def length(self) -> float:
        """Total arclength."""
        return float(sum(st.length for st in self.steps))

    @functools.cached_property
    def torus(self):
        """How the unknowns map onto the torus of a quasi-periodic branch
        (:class:`anm.torus.Torus`); None for periodic solutions (found once)."""
        qp = self.system.quasi_periodic
        return None if qp is None else _torus.Torus.of(self.variables, qp)

    @property
    def omega2(self) -> np.ndarray:
        """The second base frequency at the points of a quasi-periodic branch."""
        t = self.torus
        if t is None:
            raise ValueError("omega2 is the second frequency of a quasi-periodic branch")
        if t.free:
            return self.coefficients(t.frequency)[:, 0].copy()
        if self.parameter == t.frequency:
            return self.param.copy()
        return np.full(len(self), self.system.parameters[t.frequency])

    def lines(self, i: int, var: str) -> list:
        """The spectral lines (k1, k2, frequency, amplitude) of unknown `var` of a quasi-periodic
        branch at point `i`, largest first (:func:`anm.torus.lines`)."""
        if self.torus is None:
            raise ValueError("spectral lines k1 omega + k2 omega2 are those of a quasi-periodic "
                             "branch: a periodic one has the harmonics of .coefficients")
        return _torus.lines(self.coefficients(var)[i], self.omega[i] / self.period,
                            self.omega2[i])

    def coefficients(self, var: str, U: np.ndarray | None = None) -> np.ndarray:
        """Fourier coefficients [c0, c1, s1, ...] of `var` at every point (P, 2H+1), or of the
        given vectors `U` (..., size).  For an unknown of a quasi-periodic system (`var` as
        written, e.g. "x") its slots in theta2, (..., 2 H2 + 1, 2H+1) (see anm.torus)."""
        t = self.torus
        if t is not None and var in t.names:
            return np.stack([self.coefficients(v, U) for v in t.expanded(var)], axis=-2)
        try:
            i = self.variables.index(var)
        except ValueError:
            raise KeyError(f"{var!r} is not an unknown of this branch; unknowns: "
                           f"{', '.join(self.variables)}") from None
        U = self.points if U is None else np.asarray(U)
        w = 2 * self.H + 1
        return U[..., i * w:(i + 1) * w]

    # -- continuous representation -----------------------------------------------------------

    def _locate(self, s):
        edges = np.array([st.s0 for st in self.steps])
        i = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(self.steps) - 1)
        return i, s - edges[i]

    def evaluate(self, s) -> np.ndarray:
        """The branch at arclength `s` (scalar or array), from the step series.

        Between 0 and :attr:`length`; each step covers ``[s0, s0 + length]``.
        """
        if not self.steps:
            raise ValueError("the branch has no steps")
        s = np.asarray(s, dtype=float)
        if np.any(s < -1e-12) or np.any(s > self.length * (1 + 1e-12) + 1e-12):
            raise ValueError(f"s must lie in [0, {self.length:.6g}] (the branch arclength)")
        flat = s.reshape(-1)
        i, a = self._locate(flat)
        out = np.array([self.steps[k].evaluate(ak) for k, ak in zip(i, a)])
        return out.reshape(s.shape + (self.points.shape[1],))

    def dense(self, per_step: int = 12) -> tuple[np.ndarray, np.ndarray]:
        """(s, U) sampled `per_step` times per step: the continuous curve for plots."""
        ss, us = [], []
        for st in self.steps:
            a = np.linspace(0, st.length, per_step, endpoint=False)
            ss.append(st.s0 + a)
            us.append(st.evaluate(a))
        if self.steps:
            ss.append([self.length])
            us.append(self.steps[-1].evaluate(self.steps[-1].length)[None])
        if not ss:
            return self.s.copy(), self.points.copy()
        return np.concatenate(ss), np.concatenate(us)

    # -- derived quantities ------------------------------------------------------------------

    def amplitude(self, var: str, harmonic: int | None = None, U=None) -> np.ndarray:
        """max over one period of |var(t)| (``harmonic=None``), or the magnitude
        ``sqrt(ck^2 + sk^2)`` of harmonic k of the base frequency omega/period (|c0| for k = 0)."""
        X = self.coefficients(var, U)
        if self.torus is not None and var in self.torus.names:
            if harmonic is not None:     # the line k1 = harmonic, k2 = 0
                X = X[..., 0, :]
            else:
                return _torus.max_abs(X)
        if harmonic is None:
            return max_abs(X.reshape(-1, X.shape[-1])).reshape(X.shape[:-1])
        if not 0 <= harmonic <= self.H:
            raise ValueError(f"harmonic must be between 0 and H = {self.H}")
        if harmonic == 0:
            return np.abs(X[..., 0])
        return np.hypot(X[..., 2 * harmonic - 1], X[..., 2 * harmonic])

    def rms(self, var: str, U=None) -> np.ndarray:
        """Root mean square of var(t) over one period (mean included); over the torus for an
        unknown of a quasi-periodic system."""
        X = self.coefficients(var, U)
        if self.torus is not None and var in self.torus.names:
            return _torus.rms(X)
        return np.sqrt(X[..., 0] ** 2 + 0.5 * np.sum(X[..., 1:] ** 2, axis=-1))

    def time_series(self, i: int, var: str, n: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """(t, var(t)) at point `i` over one period ``T = period * 2 pi / omega``, n samples
        (quasi-periodic: the same span of t, which is not a period of the solution)."""
        X = self.coefficients(var)[i]
        omega = self.omega[i]
        tau = 2 * np.pi * np.arange(n) / n
        t = tau * self.period / omega if np.isfinite(omega) else tau
        if X.ndim == 2:
            return t, torus_values(X, tau, self.omega2[i] * t)
        return t, synthesize(X, tau)

    def at(self, value: float) -> list[np.ndarray]:
        """All points of the continuous branch where the continuation parameter equals `value`
        (root finding on the step series), in branch order."""
        return self.at_many([value])[0]

    def at_many(self, values) -> list[list[np.ndarray]]:
        """:meth:`at` for several values at once (one pass over the steps)."""
        from numpy.polynomial import polynomial as P

        values = np.asarray(values, dtype=float)
        found = [[] for _ in values]
        for st in self.steps:
            c = st.series[:, -1]
            grid = np.linspace(0.0, st.length, 65)
            lam = P.polyval(grid, c)
            lo, hi = lam.min(), lam.max()
            for i in np.flatnonzero((values >= lo) & (values <= hi)):
                d = lam - values[i]
                for j in np.flatnonzero(d == 0.0):
                    found[i].append(st.s0 + grid[j])
                for j in np.flatnonzero(d[:-1] * d[1:] < 0):
                    a = brentq(lambda x: P.polyval(x, c) - values[i], grid[j], grid[j + 1],
                               xtol=1e-15, rtol=1e-15)
                    found[i].append(st.s0 + a)
        out = []
        for f in found:
            pts, last = [], None
            for s in sorted(f):
                if last is None or s - last > 1e-12 * max(1.0, self.length):
                    pts.append(self.evaluate(min(s, self.length)))
                last = s
            out.append(pts)
        return out

    def peak(self, var: str, harmonic: int | None = None) -> dict:
        """The maximum of :meth:`amplitude` along the continuous branch (located on the series
        with a bounded scalar search around the best sample).  Returns s, param, value, U."""
        from scipy.optimize import minimize_scalar

        s, U = self.dense(16)
        amp = self.amplitude(var, harmonic, U=U)
        j = int(np.argmax(amp))
        lo, hi = s[max(j - 1, 0)], s[min(j + 1, len(s) - 1)]

        def f(x):
            return -float(self.amplitude(var, harmonic, U=self.evaluate(x)[None])[0])

        best = s[j]
        if hi > lo:
            r = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-13 * max(1.0, self.length)})
            if -r.fun >= amp[j]:
                best = r.x
        Ub = self.evaluate(best)
        return {"s": float(best), "param": float(Ub[-1]), "value": -f(best), "U": Ub}

    def folds(self) -> list:
        """Limit points of the continuation parameter (d lambda / ds = 0), located on the
        series by root finding (:class:`anm.events.Fold`): :class:`anm.events.SpecialPoint`
        records (kind, s, step, param, U; indexable as ``f["param"]``).  Where the special
        points are known, a limit point at a branch point is not listed (it is one: the branch
        crosses another there)."""
        folds = [p for p in self.located_events() if p.kind is Kind.FOLD]
        return folds if not self.special else without_coincident_folds(folds, self.special)

    def located_events(self) -> list:
        """The events located on the series while the branch was continued (the folds and
        the user's events), found now for a branch that has none recorded (a loaded file)."""
        if self.events is None:
            self.events = scan([Fold()], self.steps)
        return self.events

    # -- stability ---------------------------------------------------------------------------

    def stability(self):
        """Floquet results at every point (the monodromy matrix of the harmonic-balance orbit,
        Hill's method where it does not apply: :mod:`anm.floquet`): a list of
        anm.floquet.Floquet, computed once (:attr:`floquet`) and stored in the HDF5 file."""
        if self.torus is not None:
            raise ValueError("a quasi-periodic branch has no Floquet multipliers (those of the "
                             "balance's periodic form are not the torus'): its stability is "
                             "anm.quasiperiodic.torus_stability(branch) (Lyapunov exponents)")
        if self.floquet is None or len(self.floquet) != len(self):
            self.floquet = floquets(self, self.points)
        return self.floquet

    @property
    def stable(self) -> np.ndarray:
        """Whether each point is stable (all Floquet multipliers inside the unit circle)."""
        return np.array([f.stable for f in self.stability()], dtype=bool)

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers at each point, (P, n_states) complex."""
        return np.array([f.multipliers for f in self.stability()])

    def special_points(self, samples_per_step: int = 1) -> list:
        """Folds, period doublings, Neimark-Sacker and simple branch points, located on the
        series (see anm.bifurcations.special_points): :class:`anm.events.SpecialPoint` records;
        computed once (:attr:`special`) and stored in the HDF5 file."""
        if self.special is None:
            # a torus: its folds (its bifurcations are not those of the balance's periodic form)
            self.special = special_points(self, samples_per_step) if self.torus is None else \
                list(self.folds())
        return self.special

    def has_stability(self) -> bool:
        return self.floquet is not None and len(self.floquet) == len(self)

    # -- files -------------------------------------------------------------------------------

    def save(self, path, settings: dict | None = None) -> None:
        """Write the branch to an HDF5 file (layout: ``docs/hdf5.md``)."""
        save(self, path, settings=settings)
