"""The elementary functions the recast knows, one file each, registered here.

An elementary function f of the unknowns becomes an auxiliary unknown z = f(B) with a
*differential* relation in tau (quadratic in z, the other unknowns and B'), anchored at tau = 0
by z(0) = f(B(0)) (see :class:`anm.recast.Auxiliary`).  Each file defines one
:class:`anm.functions.base.ElementaryFunction` (sin and cos, which are created together, share
one): its sympy match, its quadratic relations (built through the recaster's public helpers),
its value and derivative for the anchor rows (JAX), and the Taylor remainder of f(B(a)) in the
ANM path parameter (JAX), from which the series orders of the anchors follow.

How to add a function: write ``anm/functions/<name>.py`` with a subclass of
``ElementaryFunction`` (see ``atan.py``, about 40 lines), add it to ``REGISTRY`` below, and test
its relation and remainder (``tests/test_functions.py``: a property test of the relations on
random series, and a shooting check of a system that uses it).  Nothing else changes: the
parser, the recast, the harmonic balance's anchors and the ANM's recursion read this list.
"""

from __future__ import annotations

from .atan import Atan
from .base import ElementaryFunction
from .exp import Exp
from .log import Log
from .power import Power
from .sincos import Cos, Sin
from .tanh import Tanh

#: the registered functions; an anchor's kind is its index here (the compiled kernels select
#: by it), so the order is fixed once written
REGISTRY: tuple[ElementaryFunction, ...] = (Exp(), Log(), Sin(), Cos(), Tanh(), Power(), Atan())

#: the functions by name
BY_NAME = {f.name: f for f in REGISTRY}

#: the names, in the order of the kinds
KINDS = tuple(f.name for f in REGISTRY)


def matching(expr):
    """The registered function that `expr` (a sympy expression) applies, or None (a real power
    B**p is :class:`Power`'s only where the recast has no exact root for it)."""
    for f in REGISTRY:
        if f.sympy is not None and isinstance(expr, f.sympy):
            return f
    return None


__all__ = ["BY_NAME", "KINDS", "REGISTRY", "ElementaryFunction", "matching"]
