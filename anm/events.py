"""Events: test functions located on each step's Taylor series, and the special-point records.

An event is a scalar test function g of a point of the branch; where g changes sign along a
step's series the event is located there by root finding in the step's path parameter (brentq
on the series, no new point solved), and a :class:`SpecialPoint` is recorded.  The iterator
(:mod:`anm.iterate`) runs its events on every step as it is taken; :func:`scan` runs events
over the steps of a finished branch (the same location, e.g. for a loaded file or for the
Floquet-based test functions of :mod:`anm.stability`, which cost a Hill eigenproblem a sample).

Built in: :class:`Fold` (d lambda / ds = 0, on the series' parameter row alone) here; the period
doubling, Neimark-Sacker and branch-point test functions in :mod:`anm.stability`.  A user event
is ``Event("contact lost", lambda p: p.min("d_g1_g2"))`` (zero where the minimum over a period
of ``d_g1_g2`` crosses 0): `p` is a :class:`Point` (the full vector and the layout).

How to add an event: subclass :class:`Event`, set ``kind`` and ``name``, and implement
``values(step, a) -> array`` (the test function at path parameters `a` of `step`; a vector in,
a vector out) or pass a function of a :class:`Point` to :class:`Event`.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Callable

import numpy as np
from scipy.optimize import brentq

from .fourier import max_abs, max_value
from .taylor import Step, horner, series_derivative


class Kind(str, enum.Enum):
    """The one vocabulary of special points (values: the names files and records use)."""

    FOLD = "fold"
    BRANCH_POINT = "branch_point"
    PERIOD_DOUBLING = "period_doubling"
    NEIMARK_SACKER = "neimark_sacker"
    USER = "user"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


@dataclasses.dataclass
class SpecialPoint:
    """A located event.

    kind: a :class:`Kind`; name: the event's name (the kind's value for built-in ones);
    step: the step it lies on; s: its arclength; param: the continuation parameter there;
    U: the full vector there (from the step's series); test: the test function's value there
    (about zero); label: the test in words; interval: the arclengths (s_lo, s_hi) that
    bracketed the sign change; omega, multipliers: where known (Floquet-based kinds).

    Indexing by field name (``point["param"]``) works as for the dicts of earlier versions.
    """

    kind: Kind
    step: int
    s: float
    param: float
    U: np.ndarray
    name: str = ""
    test: float = np.nan
    label: str = ""
    interval: tuple = (np.nan, np.nan)
    omega: float = np.nan
    multipliers: np.ndarray | None = None

    def __post_init__(self):
        self.kind = Kind(self.kind)
        if not self.name:
            self.name = self.kind.value
        if not self.label:
            self.label = f"{self.name} test = 0"

    def __repr__(self) -> str:
        what = self.name if self.kind is Kind.USER else self.kind.value
        return f"SpecialPoint({what!r}, param={self.param:.10g}, step={self.step}, s={self.s:.6g})"

    def __getitem__(self, key):
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key, default=None):
        return getattr(self, key, default)

    def __contains__(self, key) -> bool:
        return key in self.keys() and getattr(self, key) is not None

    def keys(self):
        return [f.name for f in dataclasses.fields(self)]


class Point:
    """A point of a branch as a user's test function sees it: ``U`` (the full vector),
    ``param``, and the Fourier series of each unknown by name."""

    def __init__(self, U: np.ndarray, variables, H: int):
        self.U = U
        self.variables = tuple(variables)
        self.H = H

    @property
    def param(self) -> float:
        return float(self.U[-1])

    def coefficients(self, var: str) -> np.ndarray:
        """[c0, c1, s1, ..., cH, sH] of unknown `var`."""
        try:
            i = self.variables.index(var)
        except ValueError:
            raise KeyError(f"{var!r} is not an unknown; unknowns: "
                           f"{', '.join(self.variables)}") from None
        w = 2 * self.H + 1
        return self.U[i * w:(i + 1) * w]

    def max(self, var: str) -> float:
        """max over one period of var(t) (accurate to round-off, as Branch.amplitude)."""
        return float(max_value(self.coefficients(var))[0])

    def min(self, var: str) -> float:
        """min over one period of var(t)."""
        return -float(max_value(-self.coefficients(var))[0])

    def amplitude(self, var: str) -> float:
        """max over one period of |var(t)|."""
        return float(max_abs(self.coefficients(var)[None])[0])

    def rms(self, var: str) -> float:
        X = self.coefficients(var)
        return float(np.sqrt(X[0] ** 2 + 0.5 * np.sum(X[1:] ** 2)))


class Event:
    """A test function located on the series: ``Event(name, function)``, `function` of a
    :class:`Point` returning a float (the event is where it crosses zero).

    samples: the test function's samples per step (a sign change between two is located);
    kind: :class:`Kind` (USER for functions given here).
    """

    kind: Kind = Kind.USER
    samples: int = 17

    def __init__(self, name: str, function: Callable[[Point], float], samples: int = 17):
        if not callable(function):
            raise TypeError(f"the test function of event {name!r} must be callable")
        self.name, self.function, self.samples = str(name), function, int(samples)
        self._layout = None

    def bind(self, variables, H: int) -> "Event":
        """The layout its points are read in (set by the continuation)."""
        self._layout = (tuple(variables), int(H))
        return self

    def constant_sign(self, step: Step) -> float | None:
        """The sign of the test function on the whole step where it is certain without
        sampling (then no zero lies on it), else None (the default: sample)."""
        return None

    def on(self, step: Step) -> Callable[[float], float]:
        """The test function on `step` as a function of one path parameter (root finding)."""
        return lambda a: float(self.values(step, np.array([a]))[0])

    def values(self, step: Step, a) -> np.ndarray:
        variables, H = self._layout
        U = step.evaluate(np.atleast_1d(np.asarray(a, dtype=float)))
        return np.array([float(self.function(Point(u, variables, H))) for u in U])

    def __repr__(self) -> str:
        return f"Event({self.name!r})"


class Fold(Event):
    """Limit points of the continuation parameter: d lambda / ds = 0 (on the parameter row of
    the series alone)."""

    kind = Kind.FOLD
    label = "d(parameter)/ds = 0"
    samples = 65

    def __init__(self):
        self.name, self.function, self._layout = Kind.FOLD.value, None, None
        self._last = (None, None)

    def bind(self, variables, H: int) -> "Fold":
        return self

    def _dlam(self, step: Step) -> np.ndarray:
        """d lambda/da's coefficients on `step` (kept for the step last asked about)."""
        if self._last[0] is not step:
            self._last = (step, series_derivative(step.series[:, -1:])[:, 0])
        return self._last[1]

    def values(self, step: Step, a) -> np.ndarray:
        # by one product with the powers (a Horner loop over the orders in numpy costs 0.1 ms)
        d = self._dlam(step)
        a = np.asarray(a, dtype=float)
        return (a[..., None] ** np.arange(d.size)) @ d

    def on(self, step: Step) -> Callable[[float], float]:
        coeffs = [float(c) for c in self._dlam(step)[::-1]]

        def dlam(a: float) -> float:          # Horner on floats: a few us a call
            v = 0.0
            for c in coeffs:
                v = v * a + c
            return v
        return dlam

    def constant_sign(self, step: Step) -> float | None:
        """sign(d lambda/da(0)) where |d lambda/da(a) - d lambda/da(0)| stays below
        |d lambda/da(0)| on the whole step (about half the steps: no sampling)."""
        d = self._dlam(step)
        L, reach, p = step.length, 0.0, 1.0
        for c in d[1:].tolist():
            p *= L
            reach += abs(c) * p
        d0 = float(d[0])
        return (1.0 if d0 > 0 else -1.0) if reach < abs(d0) else None

    def __repr__(self) -> str:
        return "Fold()"


def locate(event: Event, k: int, step: Step, previous_sign):
    """The zeros of `event` on step `k`: [(a, a_lo, a_hi)], and the sign of its test function
    at the step's end (passed back as `previous_sign` for the next step; a sign change between
    the end of one step and the start of the next is located at the start of the next)."""
    known = event.constant_sign(step)
    if known is not None:
        roots = [(0.0, 0.0, 0.0)] if previous_sign is not None and previous_sign != known \
            else []
        return roots, known
    grid = np.linspace(0.0, step.length, event.samples)
    sg = np.sign(event.values(step, grid))
    roots = []
    if previous_sign is not None and sg[0] != 0 and previous_sign != sg[0]:
        roots.append((0.0, 0.0, 0.0))
    changes = np.flatnonzero(sg[:-1] * sg[1:] < 0)
    g = event.on(step) if changes.size else None
    for j in changes:
        a = brentq(g, grid[j], grid[j + 1], xtol=1e-15, rtol=1e-15)
        roots.append((a, grid[j], grid[j + 1]))
    return roots, sg[-1]


def record(event: Event, k: int, step: Step, a: float, lo: float, hi: float) -> SpecialPoint:
    U = step.evaluate(a)
    return SpecialPoint(kind=event.kind, name=event.name, step=k, s=step.s0 + a,
                        param=float(U[-1]), U=U, label=getattr(event, "label", ""),
                        test=event.on(step)(a),
                        interval=(step.s0 + lo, step.s0 + hi))


def locate_events(events, k: int, step: Step, state):
    """Every event's zeros on step `k`, as SpecialPoints in the order of the arclength, and
    the events' state for the next step."""
    found, new_state = [], []
    for event, prev in zip(events, state):
        roots, last = locate(event, k, step, prev)
        found += [record(event, k, step, *r) for r in roots]
        new_state.append(last)
    found.sort(key=lambda p: p.s)
    return found, new_state


def scan(events, steps, variables=None, H: int | None = None) -> list[SpecialPoint]:
    """Run `events` over the `steps` of a finished branch (as the iterator does step by
    step)."""
    events = [ev.bind(variables, H) if variables is not None else ev for ev in events]
    out, state = [], [None] * len(events)
    for k, st in enumerate(steps):
        found, state = locate_events(events, k, st, state)
        out += found
    return out
