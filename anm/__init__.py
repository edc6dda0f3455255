"""anm: branches of periodic solutions by harmonic balance and the Asymptotic Numerical Method.

Quick start::

    import anm
    system = anm.load_system("systems/duffing.yaml")
    branch = anm.continuation(system)             # the whole branch, folds included
    print(branch.folds())
    branch.save("duffing.h5")
"""

from __future__ import annotations

import importlib
import sys
import types

from .version import __version__

#: the public names and the modules they live in: imported on first use, so that `import anm`
#: (and `anm --help`) loads neither JAX nor matplotlib
_PUBLIC = {
    "Branch": "branch", "Step": "branch",
    "continuation": "continuation", "periodic_solution": "continuation",
    "error_estimates": "accuracy",
    "AnmError": "errors", "ConvergenceError": "errors", "InputError": "errors",
    "Event": "events", "Fold": "events", "Kind": "events", "Point": "events",
    "SpecialPoint": "events",
    "HarmonicBalance": "hbm",
    "load": "io",
    "Continuation": "iterate", "steps": "iterate",
    "DenseLU": "linsolve", "LinearSolver": "linsolve", "SparseLU": "linsolve",
    "ANM": "options", "PALC": "options", "Options": "options",
    "PeriodicProblem": "problem",
    "QuadraticSystem": "quadratic", "build": "quadratic",
    "Status": "status",
    "ContinuationSettings": "system", "System": "system", "load_system": "system",
    "systems_path": "system",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        try:        # a submodule (anm.stability, anm.gears, ...), as after `import anm.<name>`
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module 'anm' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__


class _Package(types.ModuleType):
    """The package module: a public name that is also a submodule's (``continuation``) stays
    the public object when the submodule is imported later (the import system would otherwise
    set the attribute to the module)."""

    def __setattr__(self, name, value):
        if (name in _PUBLIC and isinstance(value, types.ModuleType)
                and value.__name__ == f"{__name__}.{name}"):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
