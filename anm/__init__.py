"""anm: branches of periodic solutions by harmonic balance and the Asymptotic Numerical Method.

Quick start::

    import anm
    system = anm.load_system("systems/duffing.yaml")
    branch = anm.continuation(system)             # the whole branch, folds included
    print(branch.folds())
    branch.save("duffing.h5")
"""

from __future__ import annotations

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from .branch import Branch, Step  # noqa: E402
from .continuation import continuation, periodic_solution  # noqa: E402
from .errors import AnmError, ConvergenceError, InputError  # noqa: E402
from .events import Event, Fold, Kind, Point, SpecialPoint  # noqa: E402
from .hbm import HarmonicBalance  # noqa: E402
from .io import load  # noqa: E402
from .iterate import Continuation, steps  # noqa: E402
from .linsolve import DenseLU, LinearSolver, SparseLU  # noqa: E402
from .options import ANM, PALC, Options  # noqa: E402
from .problem import PeriodicProblem  # noqa: E402
from .quadratic import QuadraticSystem, build  # noqa: E402
from .status import Status  # noqa: E402
from .system import ContinuationSettings, System, load_system  # noqa: E402

from .version import __version__  # noqa: E402
from . import gears  # noqa: E402,F401  (registers the `gears:` system files)

__all__ = ["ANM", "AnmError", "Branch", "Continuation", "ContinuationSettings",
           "ConvergenceError", "DenseLU", "Event", "Fold", "HarmonicBalance", "InputError",
           "Kind", "LinearSolver", "Options", "PALC", "PeriodicProblem", "Point", "QuadraticSystem",
           "SparseLU", "SpecialPoint", "Status", "Step", "System", "build", "continuation",
           "load", "load_system", "periodic_solution", "steps", "__version__"]
