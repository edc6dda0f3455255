"""The user's description of a system: YAML or Python, validated on construction.

A :class:`System` holds the equations as text (one per unknown), the parameters, the harmonic
count and the continuation settings.  It knows nothing of harmonic balance; turning it into a
quadratic form is :func:`anm.quadratic.build`'s job.

YAML format (see ``docs/yaml.md``)::

    name: duffing
    parameters: {zeta: 0.05, gamma: 0.1, F: 0.18, omega: 0.5}
    equations:
      x: "x' = v"
      v: "v' = -2*zeta*v - x - gamma*x*r + F*cos(omega*t)"
      r: "0 = r - x*x"
    harmonics: 7
    continuation: {parameter: omega, start: 0.5, end: 1.6}
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import InputError
from .options import ANM, LATTICES, Options

# --------------------------------------------------------------------------------------------
# Continuation settings


#: the legacy setting ``solver``: (lattice, linear_solver) it stands for
SOLVERS = {"auto": ("auto", "auto"), "full": ("full", "dense"), "sparse": ("full", "sparse")}


@dataclasses.dataclass(frozen=True)
class ContinuationSettings:
    """The YAML block ``continuation:``: what to continue and how, as one flat record.

    It maps onto the three objects of a continuation: the problem's parameter and `lattice`
    (:class:`anm.problem.PeriodicProblem`), the algorithm (:attr:`algorithm`, an
    :class:`anm.options.ANM`: order, tolerance, residual_tol, max_step, linear_solver) and the
    options (:attr:`options`, an :class:`anm.options.Options`: start, end, max_steps, min_step,
    newton_tol, max_newton); each field is documented there and validated on construction.

    Attributes
    ----------
    parameter: name of the continuation parameter (any parameter, ``omega`` included).
    lattice: "auto" (default): when every time function of the system is a harmonic of
        g omega/period (g > 1, e.g. a gear mesh: g = number of teeth when omega is the shaft
        speed) and the start lies on that lattice, solve only the harmonics 0, g, 2g, ...
        (the others stay exactly zero on the branch; see :func:`anm.hbm.lattice`); "full":
        every harmonic 0..H.
    linear_solver: "auto" (default): the sparse LU where the size and the Jacobian's density
        make it pay (anm.sparse.sparse_pays: from 500 unknowns at most 5 % nonzero or
        condensed onto at most half its unknowns, from 1000 at most 20 % nonzero: chains of
        gears, the pump, a gear pair from about 36 mesh harmonics), else the dense LU;
        "dense": one dense LU of the bordered Jacobian per step (compiled); "sparse": a sparse
        LU (SuperLU, on the host) of the Jacobian bordered by the tangent (:mod:`anm.sparse`).
    bound_factor: stop (status out_of_bounds) where a peak exceeds this factor times the start's
        largest (0: off; see :class:`anm.options.Options`; the system's `bounds` per unknown).
    max_error: stop (status under_resolved) at the first step end whose error estimate
        (:mod:`anm.accuracy`) exceeds it; 0 (default): no such stop, the summary reports the
        estimates.
    auxiliary_harmonics: harmonics of the recast's auxiliaries (the unknowns it adds: square
        roots of the backlash, quotients, ...): "auto" (default) gives them
        AUXILIARY_FACTOR (3) times H where the balance at H is small enough for the dense LU
        (below 500 unknowns), H otherwise; an integer >= H gives them that many.  Their
        harmonics above H fall back below H through their products (with the mesh stiffness,
        with each other): carried, they make the primaries at H as accurate as a balance that
        evaluates the natural nonlinearity exactly (docs/method.md, "Auxiliaries with more
        harmonics").  The primary unknowns keep H either way.
    solver: the older single setting for both: "auto" (lattice auto, linear_solver auto),
        "full" (lattice full, linear_solver dense), "sparse" (lattice full, linear_solver
        sparse).
    """

    parameter: str
    start: float
    end: float
    order: int = 20
    tolerance: float = 1e-8
    max_steps: int = 500
    residual_tol: float = 1e-7
    newton_tol: float = 1e-11
    max_newton: int = 15
    min_step: float = 1e-9
    max_step: float = 1e3
    bound_factor: float = 1e5
    max_error: float = 0.0
    solver: str | None = None
    lattice: str | None = None
    linear_solver: str | None = None
    auxiliary_harmonics: Any = "auto"

    def __post_init__(self):
        if not (isinstance(self.parameter, str) and self.parameter.isidentifier()):
            raise InputError(f"`parameter` must be a parameter name, got {self.parameter!r}",
                             where="continuation")
        lattice, linear = "auto", "auto"
        if self.solver is not None:
            if self.solver not in SOLVERS:
                raise InputError(f"`solver` must be one of {', '.join(SOLVERS)}, got "
                                 f"{self.solver!r}", where="continuation")
            lattice, linear = SOLVERS[self.solver]
            for key, implied in (("lattice", lattice), ("linear_solver", linear)):
                given = getattr(self, key)
                if given is not None and given != implied:
                    raise InputError(f"`solver: {self.solver}` means `{key}: {implied}`, but "
                                     f"`{key}: {given}` is given too: give `lattice` and "
                                     "`linear_solver` alone", where="continuation")
        if self.lattice is None:
            object.__setattr__(self, "lattice", lattice)
        if self.linear_solver is None:
            object.__setattr__(self, "linear_solver", linear)
        if not (finite(self.max_error) and self.max_error >= 0):
            raise InputError(f"`max_error` must be a number >= 0 (0: no such stop), got "
                             f"{self.max_error!r}", where="continuation")
        object.__setattr__(self, "max_error", float(self.max_error))
        aux = self.auxiliary_harmonics
        if _is_int(aux) and 1 <= aux <= 5000:
            object.__setattr__(self, "auxiliary_harmonics", int(aux))
        elif aux != "auto":
            raise InputError(f"`auxiliary_harmonics` must be auto or an integer between 1 "
                             f"and 5000 (at least `harmonics`), got {aux!r}",
                             where="continuation")
        if self.lattice not in LATTICES:
            raise InputError(f"`lattice` must be one of {', '.join(LATTICES)}, got "
                             f"{self.lattice!r}", where="continuation")
        options = Options(start=self.start, end=self.end, max_steps=self.max_steps,
                          min_step=self.min_step, newton_tol=self.newton_tol,
                          max_newton=self.max_newton, bound_factor=self.bound_factor)
        algorithm = ANM(order=self.order, tolerance=self.tolerance,
                        residual_tol=self.residual_tol, max_step=self.max_step,
                        linear_solver=self.linear_solver)
        if algorithm.max_step < options.min_step:
            raise InputError(f"`max_step` ({algorithm.max_step:g}) is below `min_step` "
                             f"({options.min_step:g}): every step would be too short; give a "
                             "max_step above min_step", where="continuation")
        for obj in (options, algorithm):           # the coerced values (1 -> 1.0, 5.0 -> 5)
            for f in dataclasses.fields(obj):
                object.__setattr__(self, f.name, getattr(obj, f.name))
        object.__setattr__(self, "_options", options)
        object.__setattr__(self, "_algorithm", algorithm)

    @property
    def options(self) -> Options:
        """The range and the stops (:class:`anm.options.Options`)."""
        return self._options

    @property
    def algorithm(self) -> ANM:
        """The algorithm (:class:`anm.options.ANM`)."""
        return self._algorithm

    def to_dict(self) -> dict:
        """The settings as YAML keys (the legacy `solver` only where it was given)."""
        d = dataclasses.asdict(self)
        if d["solver"] is None:
            del d["solver"]
        return d

    @staticmethod
    def merged(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict:
        """`base` settings updated by `changes`, where `solver` and the pair `lattice`,
        `linear_solver` it stands for replace each other."""
        base = dict(base)
        if "solver" in changes:
            base.pop("lattice", None)
            base.pop("linear_solver", None)
        if "lattice" in changes or "linear_solver" in changes:
            if base.get("solver") is not None:
                lattice, linear = SOLVERS[base["solver"]]
                base.setdefault("lattice", lattice)
                base.setdefault("linear_solver", linear)
            base.pop("solver", None)
        base.update(changes)
        return base


CONTINUATION_KEYS = {f.name for f in dataclasses.fields(ContinuationSettings)}
TOP_KEYS = ("name", "description", "parameters", "equations", "harmonics", "period",
            "continuation", "initial_guess", "output", "recast", "definitions", "autonomous",
            "free", "bounds", "units", "quasi_periodic")


def finite(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


# --------------------------------------------------------------------------------------------
# Quasi-periodic solutions

QUASI_PERIODIC_KEYS = ("frequency", "harmonics", "free")


@dataclasses.dataclass(frozen=True)
class QuasiPeriodic:
    """The YAML block ``quasi_periodic:``: solutions on a two-torus of the frequencies omega
    (the first base frequency, with its ``harmonics``) and a second one (docs/method.md,
    "Quasi-periodic solutions").

    Attributes
    ----------
    frequency: the parameter that is the second base frequency omega2: time functions
        ``cos(k1*omega*t + k2*omega2*t + phase)`` with integer k1, k2 are allowed.  A forced
        second frequency is a parameter like any other (fixed, or the continuation parameter).
    harmonics: H2, the harmonics of the second frequency kept: the truncation is the box
        |k1| <= harmonics (the system's), |k2| <= H2.
    free: the second frequency is an unknown (its parameter value the first guess), fixed by
        a phase condition: the torus of a self-excited oscillation beside a forced one, born
        at a Neimark-Sacker point.  It may not appear in the time functions then.
    """

    frequency: str
    harmonics: int = 5
    free: bool = False

    def to_dict(self) -> dict:
        return {"frequency": self.frequency, "harmonics": self.harmonics, "free": self.free}


def _quasi_periodic(value, err, params) -> QuasiPeriodic:
    if isinstance(value, QuasiPeriodic):
        data = value.to_dict()
    elif isinstance(value, Mapping):
        data = dict(value)
    else:
        raise err("`quasi_periodic` must be a mapping such as {frequency: omega2, harmonics: 5}"
                  " (omega2 a parameter: the second base frequency)", "quasi_periodic")
    for key in data:
        if key not in QUASI_PERIODIC_KEYS:
            raise err(f"unknown quasi_periodic setting {key!r}{suggest(key, QUASI_PERIODIC_KEYS)}"
                      f"; allowed: {', '.join(QUASI_PERIODIC_KEYS)}", f"quasi_periodic.{key}")
    f = data.get("frequency")
    if not isinstance(f, str) or f not in params:
        raise err(f"`quasi_periodic.frequency` must name a parameter (the second base frequency "
                  f"omega2; for a free one, its first guess), got {f!r}"
                  f"{suggest(str(f), params) if isinstance(f, str) else ''}",
                  "quasi_periodic.frequency")
    if f == "omega":
        raise err("`quasi_periodic.frequency` is the second base frequency: omega is the first; "
                  "name another parameter", "quasi_periodic.frequency")
    H2 = data.get("harmonics", 5)
    if not _is_int(H2) or not 1 <= H2 <= 200:
        raise err(f"`quasi_periodic.harmonics` (harmonics of the second frequency) must be an "
                  f"integer between 1 and 200, got {H2!r}", "quasi_periodic.harmonics")
    free = data.get("free", False)
    if not isinstance(free, bool):
        raise err(f"`quasi_periodic.free` must be true or false, got {free!r}",
                  "quasi_periodic.free")
    if not params[f] > 0:
        raise err(f"the second frequency {f} must be positive, got {params[f]:g}",
                  f"parameters.{f}")
    return QuasiPeriodic(frequency=f, harmonics=int(H2), free=free)


# --------------------------------------------------------------------------------------------
# System


@dataclasses.dataclass(frozen=True)
class System:
    """A dynamical system as the user states it.

    Parameters
    ----------
    name: a short identifier.
    equations: mapping unknown -> equation text, ``"x' = expr"`` (differential) or
        ``"0 = expr"`` (algebraic).  The order of the mapping is the order of the unknowns.
    parameters: mapping name -> value.  ``omega`` is the angular frequency of the periodic
        solution (the forcing frequency of a forced system).
    harmonics: number H of harmonics of the Fourier series.
    period: n for subharmonic solutions of period ``n*2*pi/omega`` (default 1).
    continuation: a :class:`ContinuationSettings` or a mapping of its fields.
    initial_guess: mapping unknown -> mean value, or unknown -> {"c0": .., "c1": .., "s1": ..}.
    description, output: free text; default output path of ``anm continue``.
    recast: recast natural equations to quadratic form automatically (default True); with
        False every equation must already be quadratic, as MANLAB requires.
    autonomous: the equations do not depend on time: omega becomes an unknown (its value in
        `parameters` is the first guess) fixed by the phase condition s1(first unknown) = 0.
    free: a parameter made a constant unknown fixed by the same phase condition (the unfolding
        parameter of a conservative system: with ``- eps*x'`` in its equations and
        ``free: eps``, continuing omega gives its backbone curve, eps staying 0).
    definitions: explicit definitions of unknowns (e.g. {"v1": "sqrt((x - 1)**2 + 4*eta**2)"}):
        their initial guesses are computed from them, and an unknown with a relation between
        rates (``z' = z*x'``) is anchored by its definition at t = 0 (``exp(x)``).
    units: what the model units are in physical units (an :class:`anm.units.Units` or its
        mapping, the YAML key ``units``): the speed of omega (rpm), the time, the unknowns'
        units; None (default): a dimensionless system.  Written by the geartrain and pump
        models; results are then reported, stored and exported in those units.
    quasi_periodic: a :class:`QuasiPeriodic` (or its mapping): solve for quasi-periodic
        solutions of omega and a second frequency instead of periodic ones.
    source, text, lines: where the description came from (file name, full text, and the
        YAML line of each key) -- used in error messages and stored in result files.
    subsystem_text: the subsystem description the equations were generated from (a
        geartrain's or a pump's file text; None for a system file): stored in result files
        beside the equations (``subsystem_yaml``), so that a branch finds its model again
        (e.g. ``anm.gears.model_of_branch``, the mesh forces of `anm continue --from`).
    """

    name: str
    equations: Mapping[str, str]
    parameters: Mapping[str, float]
    harmonics: int = 5
    period: int = 1
    continuation: ContinuationSettings | Mapping[str, Any] | None = None
    initial_guess: Mapping[str, Any] | None = None
    description: str = ""
    output: str | None = None
    recast: bool = True
    definitions: Mapping[str, str] | None = None
    autonomous: bool = False
    free: str | None = None
    bounds: Mapping[str, float] | None = None
    units: Any = None
    quasi_periodic: QuasiPeriodic | Mapping[str, Any] | None = None
    source: str | None = None
    text: str | None = None
    lines: Mapping[str, int] = dataclasses.field(default_factory=dict, repr=False)
    subsystem_text: str | None = dataclasses.field(default=None, repr=False, compare=False)

    def __post_init__(self):
        err = self._error
        if not isinstance(self.name, str) or not self.name:
            raise err("`name` must be a non-empty string", "name")
        if not isinstance(self.equations, Mapping) or not self.equations:
            raise err("`equations` must be a mapping `unknown: \"x' = expr\"` with at least one "
                      "equation", "equations")
        for var, eq in self.equations.items():
            if not isinstance(var, str) or not var.isidentifier():
                raise err(f"unknown name {var!r} is not a valid identifier (letters, digits, _)",
                          f"equations.{var}")
            if not isinstance(eq, str):
                raise err(f"the equation of {var!r} must be a string such as \"{var}' = ...\" "
                          f"or \"0 = ...\", got {type(eq).__name__}", f"equations.{var}")
        if not isinstance(self.parameters, Mapping):
            raise err("`parameters` must be a mapping `name: value`", "parameters")
        params = {}
        for p, v in self.parameters.items():
            if not isinstance(p, str) or not p.isidentifier():
                raise err(f"parameter name {p!r} is not a valid identifier", f"parameters.{p}")
            if not finite(v):
                raise err(f"parameter {p!r} must be a finite number, got {v!r}",
                          f"parameters.{p}")
            if p in self.equations:
                raise err(f"{p!r} is both a parameter and an unknown: rename one of them",
                          f"parameters.{p}")
            if p == "t":
                raise err("`t` is time and cannot be a parameter", f"parameters.{p}")
            params[p] = float(v)
        object.__setattr__(self, "parameters", params)
        object.__setattr__(self, "equations", dict(self.equations))
        if "t" in self.equations:
            raise err("`t` is time and cannot be an unknown", "equations.t")
        if _is_int(self.harmonics):
            object.__setattr__(self, "harmonics", int(self.harmonics))
        if _is_int(self.period):
            object.__setattr__(self, "period", int(self.period))
        if not _is_int(self.harmonics) or not 1 <= self.harmonics <= 5000:
            raise err(f"`harmonics` must be an integer between 1 and 5000, got "
                      f"{self.harmonics!r}", "harmonics")
        if not _is_int(self.period) or self.period < 1:
            raise err(f"`period` must be a positive integer (n for period n*2*pi/omega), got "
                      f"{self.period!r}", "period")
        if isinstance(self.continuation, Mapping):
            object.__setattr__(self, "continuation", _settings_from_mapping(
                self.continuation, self._error))
        elif self.continuation is not None and not isinstance(self.continuation,
                                                              ContinuationSettings):
            raise err("`continuation` must be a mapping such as "
                      "{parameter: omega, start: 0.5, end: 1.6}", "continuation")
        if self.continuation is not None and self.continuation.parameter not in params:
            raise err(f"continuation parameter {self.continuation.parameter!r} is not among "
                      f"the parameters ({_names(params)}){suggest(self.continuation.parameter, params)}",
                      "continuation.parameter")
        if self.definitions is not None:
            if not isinstance(self.definitions, Mapping) or not all(
                    isinstance(k, str) and isinstance(v, str) for k, v in self.definitions.items()):
                raise err("`definitions` must map unknowns to expressions (strings)", "definitions")
            object.__setattr__(self, "definitions", dict(self.definitions))
        if not isinstance(self.autonomous, bool):
            raise err(f"`autonomous` must be true or false, got {self.autonomous!r}", "autonomous")
        if self.autonomous and "omega" not in params:
            raise err("an autonomous system needs a first guess of its frequency: "
                      "parameters: {omega: ...}", "parameters")
        if self.autonomous and self.continuation is not None and \
                self.continuation.parameter == "omega":
            raise err("in an autonomous system omega is an unknown: continue another parameter",
                      "continuation.parameter")
        if self.free is not None:
            if self.autonomous:
                raise err("`free` and `autonomous` exclude each other (autonomous: true is "
                          "free: omega)", "free")
            if not isinstance(self.free, str) or self.free not in params:
                raise err(f"`free` must name a parameter (the unfolding parameter solved for), "
                          f"got {self.free!r}", "free")
            if self.continuation is not None and self.continuation.parameter == self.free:
                raise err("the `free` parameter is an unknown: continue another parameter", "free")
        if not isinstance(self.recast, bool):
            raise err(f"`recast` must be true or false, got {self.recast!r}", "recast")
        if "omega" in params and params["omega"] <= 0 and not (
                self.continuation is not None and self.continuation.parameter == "omega"):
            raise err(f"omega is the angular frequency of the periodic solutions (the first "
                      f"guess of it in an autonomous system): it must be positive, got "
                      f"{params['omega']:g}", "parameters.omega")
        if self.continuation is not None and self.continuation.parameter == "omega":
            for key in ("start", "end"):
                value = getattr(self.continuation, key)
                if value <= 0:
                    raise err(f"a continuation in omega, the angular frequency, must stay at "
                              f"positive values: `{key}` is {value:g}; harmonic balance has no "
                              "solution at omega = 0 (give e.g. a small positive value)",
                              f"continuation.{key}")
        if self.definitions:
            _check_definitions(self.definitions, err)
        if self.initial_guess is not None:
            _check_guess(self.initial_guess, self.equations, self._error, self.harmonics,
                         self.quasi_periodic)
        if self.bounds is not None:
            if not isinstance(self.bounds, Mapping):
                raise err("`bounds` must map unknowns to the largest |x(t)| allowed, e.g. "
                          "{x: 10.0}", "bounds")
            for var, v in self.bounds.items():
                if var not in self.equations:
                    raise err(f"`bounds` names {var!r}, which is not an unknown "
                              f"({_names(self.equations)}){suggest(var, self.equations)}",
                              f"bounds.{var}")
                if not (finite(v) and v > 0):
                    raise err(f"the bound of {var!r} must be a positive number (the largest "
                              f"|{var}(t)| allowed), got {v!r}", f"bounds.{var}")
            object.__setattr__(self, "bounds", {k: float(v) for k, v in self.bounds.items()})
        if self.quasi_periodic is not None:
            qp = _quasi_periodic(self.quasi_periodic, err, params)
            object.__setattr__(self, "quasi_periodic", qp)
            if self.autonomous or self.free:
                raise err("`quasi_periodic` cannot be combined with `autonomous` or `free` (a "
                          "free second frequency is `quasi_periodic: {free: true}`)",
                          "quasi_periodic")
            if qp.free and self.continuation is not None and \
                    self.continuation.parameter == qp.frequency:
                raise err("the free second frequency is an unknown: continue another parameter",
                          "quasi_periodic.free")
            if "omega" not in params:
                raise err("a quasi-periodic system needs omega, its first base frequency, among "
                          "the parameters", "parameters")
        if self.units is not None:
            from .units import Units

            if not isinstance(self.units, Units):
                object.__setattr__(self, "units", Units.from_dict(self.units, self.equations,
                                                                  self._error))
            if self.units.speed is not None and "omega" not in params:
                raise err("`units.speed` converts omega, the angular frequency, but the system "
                          "has no parameter omega", "units.speed")

    def _error(self, message: str, key: str | None = None) -> InputError:
        return System._error_static(message, key, self.source, self.lines)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_yaml(cls, path: str | Path) -> "System":
        """Read a system from a YAML file (errors name the file and line)."""
        return cls.from_yaml_text(read_text(path), source=str(path))

    @classmethod
    def from_yaml_text(cls, text: str, source: str = "<string>") -> "System":
        """Read a system from YAML text."""
        data, lines = load_yaml(text, source)
        if isinstance(data, Mapping) and "equations" not in data:
            load_subsystems()
            for key, loader in LOADERS.items():
                if key in data:      # a subsystem's description, e.g. a geartrain (`gears:`)
                    system = loader(data, source=source, text=text, lines=lines)
                    if system.subsystem_text is None:
                        object.__setattr__(system, "subsystem_text", text)
                    return system
        return cls.from_dict(data, source=source, text=text, lines=lines)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None,
                  text: str | None = None, lines: Mapping[str, int] | None = None) -> "System":
        """Build a system from a mapping with the YAML keys."""
        lines = dict(lines or {})

        def err(msg, key=None):
            return System._error_static(msg, key, source, lines)

        if not isinstance(data, Mapping):
            raise err("the system must be a mapping with keys name, parameters, equations, "
                      "harmonics, continuation")
        for key in data:
            if key not in TOP_KEYS:
                raise err(f"unknown key {key!r}{suggest(key, TOP_KEYS)}; allowed keys: "
                          f"{', '.join(TOP_KEYS)}", str(key))
        for key in ("name", "equations", "parameters"):
            if key not in data:
                raise err(f"missing required key `{key}`")
        desc = data.get("description", "")
        if desc is None:
            desc = ""
        if not isinstance(desc, str):
            raise err("`description` must be a string", "description")
        out = data.get("output")
        if out is not None and not isinstance(out, str):
            raise err("`output` must be a file path", "output")
        if text is None:
            text = yaml.safe_dump(_plain(data), sort_keys=False)
        return cls(name=data["name"], equations=data["equations"],
                   parameters=data["parameters"], harmonics=data.get("harmonics", 5),
                   period=data.get("period", 1), continuation=data.get("continuation"),
                   initial_guess=data.get("initial_guess"), description=desc, output=out,
                   recast=data.get("recast", True), definitions=data.get("definitions"),
                   autonomous=data.get("autonomous", False), free=data.get("free"),
                   bounds=data.get("bounds"), units=data.get("units"),
                   quasi_periodic=data.get("quasi_periodic"), source=source,
                   text=text, lines=lines)

    @staticmethod
    def _error_static(message, key, source, lines):
        line = None
        if key is not None:
            parts = key.split(".")
            while parts and line is None:
                line = lines.get(".".join(parts))
                parts.pop()
        if line == 0:   # an option set after loading (an override), not in the file
            return InputError(message, where=f"option {key.split('.')[-1]!r}")
        return InputError(message, source=source, line=line, where=None if line else key)

    def replace(self, **changes) -> "System":
        """A copy with some fields changed (e.g. ``harmonics=25``); the text is regenerated."""
        if "continuation" in changes and isinstance(changes["continuation"], Mapping):
            base = self.continuation.to_dict() if self.continuation else {}
            changes["continuation"] = ContinuationSettings.merged(base, changes["continuation"])
        # options changed here are not in the file: errors about them must not cite its lines
        lines = dict(self.lines)
        for c in changes:
            if c != "continuation":
                lines = {k: v for k, v in lines.items() if not k.startswith(c + ".")}
                lines[c] = 0
        if isinstance(changes.get("continuation"), Mapping):
            for k, v in changes["continuation"].items():
                if self.continuation is None or getattr(self.continuation, k, None) != v:
                    lines[f"continuation.{k}"] = 0
        new = dataclasses.replace(self, lines=lines, **changes)
        object.__setattr__(new, "text", yaml.safe_dump(new.to_dict(), sort_keys=False))
        return new

    def to_dict(self) -> dict:
        """The system as a plain mapping with the YAML keys."""
        d = {"name": self.name, "description": self.description,
             "parameters": dict(self.parameters), "equations": dict(self.equations),
             "harmonics": self.harmonics, "period": self.period}
        if self.continuation is not None:
            d["continuation"] = self.continuation.to_dict()
        if self.initial_guess is not None:
            d["initial_guess"] = _plain(self.initial_guess)
        if self.output is not None:
            d["output"] = self.output
        if not self.recast:
            d["recast"] = False
        if self.definitions:
            d["definitions"] = dict(self.definitions)
        if self.autonomous:
            d["autonomous"] = True
        if self.free:
            d["free"] = self.free
        if self.bounds:
            d["bounds"] = dict(self.bounds)
        if self.units is not None:
            d["units"] = self.units.to_dict()
        if self.quasi_periodic is not None:
            d["quasi_periodic"] = self.quasi_periodic.to_dict()
        return d

    @property
    def variables(self) -> list[str]:
        """The unknowns, in the order of the equations."""
        return list(self.equations)

    def equation_line(self, var: str) -> int | None:
        """The YAML line of the equation of `var`, if the system came from a file."""
        return self.lines.get(f"equations.{var}")


#: Loaders of subsystem descriptions by their top-level key (a file with that key and no
#: `equations` is theirs): loader(data, source=, text=, lines=) -> System.  Subsystems register
#: themselves (:func:`register_loader`), e.g. anm.gears for `gears:`.
LOADERS: dict = {}


def register_loader(key: str, loader) -> None:
    """Make files with the top-level `key` (and no `equations`) load through `loader`."""
    LOADERS[key] = loader


#: the subsystems shipped with anm, imported (so that they register their loaders) where the
#: package's metadata, which names them as entry points of the group "anm.subsystems", is
#: absent (a source tree on the path, not installed)
SHIPPED_SUBSYSTEMS = ("anm.gears",)
_SUBSYSTEMS_LOADED = []


def load_subsystems() -> None:
    """Import every subsystem once (each registers its loader): the entry points of the group
    ``anm.subsystems`` (a third-party package adds its own there), else the shipped ones."""
    if _SUBSYSTEMS_LOADED:
        return
    import importlib
    from importlib.metadata import entry_points

    found = list(entry_points(group="anm.subsystems"))
    for ep in found:
        ep.load()
    if not found:
        for name in SHIPPED_SUBSYSTEMS:
            importlib.import_module(name)
    _SUBSYSTEMS_LOADED.append(True)


#: the largest input file read (system, train, pump or study file): hand-written files are a few
#: kB, the quadratic form `anm recast -o` writes of the planar idler train 60 kB; a bigger file
#: is a mistake (a data file, a device), and parsing it would take long before any error
MAX_FILE_BYTES = 4 * 1024 * 1024


def read_text(path: str | Path, what: str = "system") -> str:
    """The text of an input file, with errors that name it.

    Only a regular file of at most :data:`MAX_FILE_BYTES` is read: the type and the size are
    checked before opening (a directory, a FIFO or a device such as the zero device is refused
    with what it is), the file is opened non-blocking (a FIFO put in its place cannot block)
    and at most the limit is read.  The text must be UTF-8 (a byte-order mark is dropped);
    line ends are normalised to ``\\n`` as in text mode.
    """
    import os
    import stat

    path = Path(path)
    source = str(path)

    def fail(message):
        return InputError(message, source=source)

    def kind(mode):
        for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                           (stat.S_ISCHR, "a character device"),
                           (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
            if test(mode):
                return name
        return "not a regular file"

    limit = f"the limit of {MAX_FILE_BYTES} bytes ({MAX_FILE_BYTES // 2**20} MiB)"
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise fail(f"the {what} path is {kind(st.st_mode)}, not a regular file: give the "
                       f"path of a YAML file")
        if st.st_size > MAX_FILE_BYTES:
            raise fail(f"the {what} file has {st.st_size} bytes, above {limit}: a {what} file "
                       "is a few kB of YAML; check the path")
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_CLOEXEC", 0))
        try:
            st = os.fstat(fd)          # the file opened, not the one looked at
            if not stat.S_ISREG(st.st_mode):
                raise fail(f"the {what} path is {kind(st.st_mode)}, not a regular file: give "
                           "the path of a YAML file")
            chunks, size = [], 0
            while size <= MAX_FILE_BYTES:
                chunk = os.read(fd, min(1 << 20, MAX_FILE_BYTES + 1 - size))
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
        finally:
            os.close(fd)
    except InputError:
        raise
    except OSError as exc:
        raise fail(f"cannot read the {what} file: {exc.strerror or exc}") from None
    except ValueError as exc:                         # a path with a NUL character
        raise fail(f"cannot read the {what} file: {exc}") from None
    if size > MAX_FILE_BYTES:
        raise fail(f"the {what} file is longer than {limit}: a {what} file is a few kB of YAML; "
                   "check the path")
    data = b"".join(chunks)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"the {what} file is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                         f"byte {exc.start}): save it as UTF-8", source=source,
                         line=line) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_yaml(path: str | Path, what: str = "system") -> tuple[Any, dict, str]:
    """(data, line numbers, text) of a YAML file, with errors that name it."""
    text = read_text(path, what)
    data, lines = load_yaml(text, str(path))
    return data, lines, text


def load_system(path: str | Path) -> System:
    """Read a :class:`System` from a YAML file."""
    return System.from_yaml(path)


def systems_path(name: str | Path = "") -> Path:
    """The bundled example folder ``systems/`` (with no `name`) or a file in it, found from the
    package itself, not from the working directory: ``anm.systems_path("trains/table1_pair.yaml")``
    works from any folder (a notebook's kernel runs in the notebook's).

    Looked for, in this order: the copy installed inside the package (a wheel carries
    ``systems/`` as ``anm/systems/``), then the ``systems/`` folder of the source checkout the
    package is imported from (a clone, an editable install: its edits are seen).  An
    :class:`InputError` when neither exists, or when `name` is not in it (the closest bundled
    file suggested)."""
    package = Path(__file__).resolve().parent
    checkout = package.parent
    folders = [package / "systems"]
    if (checkout / "pyproject.toml").is_file():
        folders.append(checkout / "systems")
    folder = next((f for f in folders if f.is_dir()), None)
    if folder is None:
        raise InputError("the bundled systems/ folder is neither in the installed package nor "
                         f"in a source checkout (looked in {', '.join(map(str, folders))}): "
                         "install anm from its wheel or work in a clone of the repository")
    if not str(name):
        return folder
    path = folder / name
    if not path.resolve().is_relative_to(folder.resolve()) or not path.is_file():
        files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.yaml"))
        raise InputError(f"{Path(name).as_posix()!r} is not a bundled system file"
                         f"{suggest(Path(name).as_posix(), files)}; the files in {folder}: "
                         f"{', '.join(files)}")
    return path


def _settings_from_mapping(m: Mapping[str, Any], err) -> ContinuationSettings:
    for key in m:
        if key not in CONTINUATION_KEYS:
            raise err(f"unknown continuation setting {key!r}{suggest(key, CONTINUATION_KEYS)}; "
                      f"allowed: {', '.join(sorted(CONTINUATION_KEYS))}", f"continuation.{key}")
    for key in ("parameter", "start", "end"):
        if key not in m:
            raise err(f"`continuation` needs `{key}` (e.g. {{parameter: omega, start: 0.5, "
                      f"end: 1.6}})", "continuation")
    try:
        return ContinuationSettings(**m)
    except InputError as exc:
        bad = next((k for k in m if f"`{k}`" in exc.message), None)
        raise err(exc.message, f"continuation.{bad}" if bad else "continuation") from None


def _check_definitions(definitions: Mapping[str, str], err) -> None:
    """Explicit definitions must not refer to themselves, directly (``r: "r + 1"``) or through
    each other (``a: "b"``, ``b: "a"``)."""
    uses = {name: [u for u in re.findall(r"[A-Za-z_]\w*", text) if u in definitions]
            for name, text in definitions.items()}
    for name in definitions:
        path, stack = [name], [iter(uses[name])]
        while stack:                      # depth first from `name`, looking for `name`
            nxt = next(stack[-1], None)
            if nxt is None:
                stack.pop()
                path.pop()
            elif nxt == name:
                chain = " -> ".join([*path, name])
                raise err(f"the definition of {name!r} ({definitions[name]!r}) refers to "
                          f"{name!r} itself ({chain}): define it from the other unknowns and "
                          "the parameters", f"definitions.{name}")
            elif nxt not in path and len(path) <= len(definitions):
                path.append(nxt)
                stack.append(iter(uses[nxt]))


def _check_guess(guess, equations, err, harmonics: int, quasi_periodic=None):
    if not isinstance(guess, Mapping):
        raise err("`initial_guess` must map unknowns to a mean value or to "
                  "{c0: .., c1: .., s1: ..}", "initial_guess")
    for var, val in guess.items():
        base, _, slot = str(var).partition("@")
        if slot and quasi_periodic is not None and base in equations:
            H2 = (quasi_periodic.get("harmonics", 5) if isinstance(quasi_periodic, Mapping)
                  else quasi_periodic.harmonics)
            if not (len(slot) >= 2 and slot[0] in "cs" and slot[1:].isdigit()
                    and int(slot[1:]) <= H2 and not (slot[0] == "s" and int(slot[1:]) == 0)):
                raise err(f"`initial_guess` names {var!r}: its part {slot!r} in theta2 is not one "
                          f"of c0, c1, s1, ..., c{H2}, s{H2} (quasi_periodic.harmonics = {H2})",
                          f"initial_guess.{var}")
            var = base
        elif var not in equations:
            raise err(f"`initial_guess` names {var!r}, which is not an unknown "
                      f"({_names(equations)}){suggest(var, equations)}", f"initial_guess.{var}")
        if finite(val):
            continue
        if not isinstance(val, Mapping):
            raise err(f"initial guess of {var!r} must be a number or a mapping such as "
                      "{c0: 0.0, c1: 0.5, s1: 0.0}", f"initial_guess.{var}")
        for k, v in val.items():
            if not (isinstance(k, str) and len(k) >= 2 and k[0] in "cs" and k[1:].isdigit()
                    and k[1:].isascii() and str(int(k[1:])) == k[1:]
                    and not (k[0] == "s" and int(k[1:]) == 0)):
                raise err(f"initial guess of {var!r}: {k!r} is not a coefficient name (c0, c1, "
                          "s1, c2, s2, ..., no leading zeros)", f"initial_guess.{var}")
            if int(k[1:]) > harmonics:
                raise err(f"initial guess of {var!r}: {k} is harmonic {int(k[1:])}, beyond the "
                          f"{harmonics} harmonics of the balance: raise `harmonics` or leave "
                          f"{k} out", f"initial_guess.{var}")
            if not finite(v):
                raise err(f"initial guess of {var!r}: {k} must be a finite number",
                          f"initial_guess.{var}")


def _names(d) -> str:
    return ", ".join(d) if d else "none"


def suggest(word, candidates) -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _plain(obj):
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


# --------------------------------------------------------------------------------------------
# YAML with line numbers


class _Values:
    """Constructor errors of one value (``!!bool maybe``, ``!!int 0x``, an integer of 5000
    digits, a document nested too deeply) as YAML errors at the value's line, not as the
    KeyError or ValueError of the constructor."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except RecursionError:
            raise yaml.constructor.ConstructorError(
                None, None, "the document is nested too deeply", node.start_mark) from None
        except Exception:  # noqa: BLE001 - any failure of a constructor is a bad value
            tag = str(node.tag).rsplit(":", 1)[-1]
            value = node.value if isinstance(node, yaml.ScalarNode) else None
            if isinstance(value, str):
                shown = repr(value) if len(value) <= 40 else \
                    f"{value[:40]!r}... ({len(value)} characters)"
                if tag == "int" and len(value) > 1000:
                    problem = f"an integer of {len(value)} characters is too long"
                else:
                    problem = f"{shown} is not a valid !!{tag}" + (
                        " (true or false)" if tag == "bool" else "")
            else:
                problem = f"this {type(node).__name__.removesuffix('Node').lower()} cannot be " \
                          f"read as !!{tag}"
            raise yaml.constructor.ConstructorError(None, None, problem,
                                                    node.start_mark) from None


_FLOAT_12 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X)


class _Loader(_Values, yaml.SafeLoader):
    """SafeLoader that also reads ``1e-8`` as a float (YAML 1.2; PyYAML's 1.1 rules need a dot)."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))

if getattr(yaml, "__with_libyaml__", False):
    class _FastLoader(_Values, yaml.CSafeLoader):
        """The same on libyaml's parser (ten times faster: 0.4 s for 4 MiB, against 4-30 s)."""

    _FastLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12,
                                      list("-+0123456789."))
else:                                              # pragma: no cover - PyYAML without libyaml
    _FastLoader = _Loader


#: the deepest nesting of mappings and lists read (a system file has three levels)
MAX_YAML_DEPTH = 32


def load_yaml(text: str, source: str) -> tuple[Any, dict[str, int]]:
    """Parse YAML safely, returning the data and the 1-based line of every mapping key path.

    The text is parsed by libyaml where PyYAML has it (the events once, to refuse aliases,
    then the node tree, from which the data is constructed), else by PyYAML's own parser."""
    loader = None
    try:
        for event in yaml.parse(text, Loader=_FastLoader):
            if isinstance(event, yaml.AliasEvent):
                raise InputError("YAML aliases (*name) are not supported in system files: "
                                 "write the value out", source=source,
                                 line=event.start_mark.line + 1)
        loader = _FastLoader(text)
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        context = getattr(exc, "context", None)
        kind = "YAML value error" if isinstance(exc, yaml.constructor.ConstructorError) else \
            "YAML syntax error"
        msg = f"{kind}: {problem}" + (f" ({context})" if context else "")
        line = mark.line + 1 if mark is not None else None
        position = getattr(exc, "position", None)      # a reader error: a bad character
        if line is None and isinstance(position, int):   # libyaml counts bytes of UTF-8
            before = text.encode("utf-8", "replace")[:position] if _FastLoader is not _Loader \
                else text[:position]
            line = before.count(b"\n" if isinstance(before, bytes) else "\n") + 1
        raise InputError(msg, source=source, line=line) from None
    except InputError:
        raise
    except (RecursionError, MemoryError):
        raise InputError("the YAML is nested too deeply to be read", source=source) from None
    except (ValueError, TypeError) as exc:
        raise InputError(f"YAML could not be read: {exc}", source=source) from None
    finally:
        if loader is not None:
            loader.dispose()
    lines: dict[str, int] = {}
    if node is not None:
        # iterative, each node once: aliases (even recursive ones) cannot make it loop
        stack, seen = [(node, "", 0)], set()
        while stack:
            n, prefix, depth = stack.pop()
            if id(n) in seen:
                continue
            seen.add(id(n))
            if depth > MAX_YAML_DEPTH:
                raise InputError(f"the YAML is nested more than {MAX_YAML_DEPTH} levels deep "
                                 "here; a system file needs a few levels", source=source,
                                 line=n.start_mark.line + 1)
            if isinstance(n, yaml.MappingNode):
                for k, v in n.value:
                    key = str(k.value)
                    path = f"{prefix}.{key}" if prefix else key
                    lines.setdefault(path, k.start_mark.line + 1)
                    stack.append((v, path, depth + 1))
            elif isinstance(n, yaml.SequenceNode):
                stack.extend((v, prefix, depth + 1) for v in n.value)
        # duplicate keys are a classic YAML typo: PyYAML silently keeps the last one
        _check_duplicates(node, source)
    if data is None:
        raise InputError("the file is empty: a system needs name, parameters, equations",
                         source=source)
    return data, lines


def _check_duplicates(node, source):
    stack, visited = [node], set()
    while stack:
        n = stack.pop()
        if id(n) in visited:
            continue
        visited.add(id(n))
        if isinstance(n, yaml.MappingNode):
            seen = {}
            for k, v in n.value:
                key = k.value
                if isinstance(key, str) and key in seen:
                    raise InputError(f"key {key!r} appears twice (first on line {seen[key]}); "
                                     "keep one", source=source, line=k.start_mark.line + 1)
                seen[key] = k.start_mark.line + 1
                stack.append(v)
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(n.value)
