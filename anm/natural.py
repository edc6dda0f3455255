"""The natural equations as a numerical right-hand side, for time integration and checks.

``natural_rhs(system)`` returns ``f(t, y)`` of the system as the user wrote it (second-order
equations become ``x, x_dot``), with the smoothed forms smoothed, or with ``exact=True`` their
exact non-smooth twins (``abs``, ``sign``, ``max``, ``min`` and the piecewise dead zone). No
recast is involved: this is the independent reference of the recast and of harmonic balance.
"""

from __future__ import annotations

from typing import Callable, Mapping

import numpy as np
import sympy as sp

from .errors import InputError
from .system import System


def natural_rhs(system: System, exact: bool = False,
                parameters: Mapping[str, float] | None = None) -> tuple[Callable, list[str]]:
    """(f, names): ``dy/dt = f(t, y)`` with y ordered as `names` (the unknowns, each
    second-order unknown followed by its velocity ``x_dot``).

    Only systems made of differential equations have one; an algebraic equation (``0 = ...``)
    makes a DAE and is rejected with a message.
    """
    from .quadratic import natural_parser

    values = {**system.parameters, **(parameters or {})}
    parser, names = natural_parser(system, exact)
    for v in system.equations:
        residuals = parser.equation(v, system.equations[v])
        if not all(diff for _, _, diff in residuals) or v in parser.rate_vars:
            raise InputError(f"the equation of {v!r} is algebraic (or a relation between rates): "
                             "natural_rhs needs an ODE system x' = f", source=system.source,
                             line=system.equation_line(v), where=f"equation {v!r}")
    omega_over_n = sp.Float(values.get("omega", 1.0)) / system.period
    t = sp.Symbol("t")
    qp = system.quasi_periodic
    w2 = sp.Float(values[qp.frequency]) if qp is not None else None
    trig = {s: getattr(sp, kind.rstrip("2"))(m * (w2 if kind.endswith("2") else omega_over_n) * t)
            for s, (kind, m) in parser.trig_syms.items()}
    params = {parser.params[p]: v for p, v in values.items()}
    exprs = [parser.rhs[n].xreplace(trig).xreplace(params) for n in names]
    y = [parser.sym[n] for n in names]
    fn = sp.lambdify([t, y], exprs, "numpy")

    def f(t_, y_):
        return np.array(fn(t_, list(y_)), dtype=float)

    return f, names
