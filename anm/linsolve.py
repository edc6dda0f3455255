"""Linear solvers of the bordered Jacobian ``K = [J(U); b^T]``, behind one protocol.

Every factorisation the continuation needs is of that form: the ANM step factors
``[J(U0); t_prev^T]`` once and solves it for the tangent and every order; Newton factors
``[J(U); d^T]`` (d: the tangent of a step end, or e_lambda at a fixed parameter).  As
BifurcationKit's bordered linear solvers, a solver here says how ``K`` is factored, and nothing
else: the harmonic lattice is the problem's (:mod:`anm.problem`), the choice of solver the
algorithm's (:class:`anm.algorithms.ANM`), independently.

Rules for implementers (a new solver is a subclass with these):

- ``name``: the short name of the YAML key ``linear_solver``.
- ``factor(hb, U, border) -> Factorisation``: the factorisation of ``[J(U); border^T]`` for
  the harmonic balance ``hb`` (:class:`anm.hbm.HarmonicBalance`), ``U`` in its layout; the
  result has ``solve(b) -> x`` (numpy in, numpy out) and may be solved many times.
- ``compiled``: True where the solver's factorisation can be traced by JAX; the compiled step
  kernel (:func:`anm.series.anm_steps`) and the compiled Newton then run it inside one jitted
  call (:func:`dense_factor`, :func:`dense_solve`); False: the step runs on the host and calls
  ``factor`` once per step.
- ``check(hb)``: raise :class:`InputError` where the solver cannot take the balance (a size
  limit of its own: no other layer enforces it).
- ``describe(hb) -> str``: one line for summaries and files.
- ``pays(hb) -> bool``: whether ``linear_solver: auto`` should take it for ``hb``.
- optionally, the factorisation's ``sign() -> float``: the sign of det ``[J; b^T]`` (the
  branch-point test; NaN or absent where the factorisation does not know it:
  :func:`det_sign` then asks a solver that does).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import lu_factor, lu_solve

from .errors import InputError
from .hbm import HarmonicBalance, jacobian_matrix
from .sparse import SPARSE_MIN_SIZE, jacobian_pattern, sparse_pays

LINEAR_SOLVERS = ("auto", "dense", "sparse")


def dense_factor(ops, U, border):
    """LU of ``[J(U); border^T]`` (traceable: used inside the compiled kernels)."""
    return lu_factor(jnp.vstack([jacobian_matrix(ops, U), border[None, :]]))


def lu_sign(lu):
    """The sign of the determinant of a :func:`dense_factor` factorisation (traceable): of
    U's diagonal, times the parity of the row interchanges."""
    m, piv = lu
    swaps = jnp.sum(piv != jnp.arange(piv.shape[0]))
    return jnp.prod(jnp.sign(jnp.diag(m))) * (1.0 - 2.0 * (swaps % 2))


def dense_solve(lu, b):
    """Solve with a :func:`dense_factor` factorisation (traceable)."""
    return lu_solve(lu, b)


_dense_factor = jax.jit(dense_factor)
_dense_solve = jax.jit(dense_solve)


class LinearSolver:
    """A way to factor ``[J(U); b^T]`` (see the module docstring for the rules)."""

    name: str = ""
    compiled: bool = False

    def factor(self, hb: HarmonicBalance, U, border):
        raise NotImplementedError

    def check(self, hb: HarmonicBalance) -> None:
        return None

    def describe(self, hb: HarmonicBalance) -> str:
        return f"{self.name} LU of {hb.size} unknowns"

    def pays(self, hb: HarmonicBalance) -> bool:
        return True

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __eq__(self, other) -> bool:
        return type(self) is type(other)

    def __hash__(self) -> int:
        return hash(type(self))


class _DenseFactorisation:
    def __init__(self, lu):
        self.lu = lu

    def solve(self, b) -> np.ndarray:
        return np.asarray(_dense_solve(self.lu, jnp.asarray(b)))

    def sign(self) -> float:
        """sign det [J; b^T] (the branch-point test)."""
        return float(lu_sign(self.lu))


class DenseLU(LinearSolver):
    """LAPACK's LU of the whole bordered Jacobian (JAX, compiled into the step kernel)."""

    name = "dense"
    compiled = True
    #: the largest balance it takes (a dense matrix of 12000^2 doubles is 1.2 GB)
    MAX_SIZE = 12000

    def factor(self, hb: HarmonicBalance, U, border):
        return _DenseFactorisation(_dense_factor(hb.ops, jnp.asarray(U), jnp.asarray(border)))

    def check(self, hb: HarmonicBalance) -> None:
        if hb.size > self.MAX_SIZE:
            raise InputError(f"{hb.n} unknowns with H = {hb.H} harmonics make {hb.size} HBM "
                             f"unknowns, more than the dense LU's limit of {self.MAX_SIZE}: "
                             "lower `harmonics`, or take `linear_solver: sparse`")


class SparseLU(LinearSolver):
    """A sparse LU of the Jacobian's structural nonzeros (:mod:`anm.sparse`), on the host.

    method: "bordered" (SuperLU of [J; t^T] by bordering elimination,
    :class:`anm.sparse.BorderedLU`), "condensed" (the Schur complement onto the unknowns of
    the dense blocks by LAPACK, the rest inverted block by block, :class:`anm.sparse.CondensedLU`;
    where the Jacobian has no such partition, or a factorisation's backward error is too large,
    the bordered one), or "auto" (default): whichever the first factorisation measures faster
    (:meth:`anm.sparse.Pattern.factor`).
    """

    name = "sparse"
    METHODS = ("auto", "bordered", "condensed")

    def __init__(self, method: str = "auto"):
        if method not in self.METHODS:
            raise InputError(f"the sparse LU's method must be one of {', '.join(self.METHODS)}, "
                             f"got {method!r}")
        self.method = method

    def factor(self, hb: HarmonicBalance, U, border):
        pattern = jacobian_pattern(hb)
        if self.method != "auto" and pattern.condense is None:
            pattern.condense = self.method == "condensed"     # no measurement: as asked
        J = pattern.matrix(hb.ops, np.asarray(U, dtype=float))
        border = np.asarray(border, dtype=float)
        if self.method == "bordered":
            pattern.factorisations["bordered"] += 1
            return pattern.bordered(J, border)
        return pattern.factor(J, border)

    def __repr__(self) -> str:
        return f"SparseLU({self.method!r})"

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.method == other.method

    def __hash__(self) -> int:
        return hash((type(self), self.method))

    def describe(self, hb: HarmonicBalance) -> str:
        pattern = jacobian_pattern(hb)
        return (f"sparse LU of {hb.size} unknowns, {100 * pattern.density:.1f} % of the "
                f"Jacobian nonzero, {pattern.describe()}")

    def pays(self, hb: HarmonicBalance) -> bool:
        """From SPARSE_MIN_SIZE unknowns, where the structural density of the Jacobian, or its
        condensation, makes it pay (:func:`anm.sparse.sparse_pays`; the pattern is found only
        from that size)."""
        if hb.size < SPARSE_MIN_SIZE:
            return False
        pattern = jacobian_pattern(hb)
        return sparse_pays(hb.size, pattern.density, pattern.condensed_share())


SOLVERS = {"dense": DenseLU, "sparse": SparseLU}


def linear_solver(hb: HarmonicBalance, choice: "str | LinearSolver" = "auto") -> LinearSolver:
    """The solver of `choice` ("dense", "sparse", a :class:`LinearSolver`), or for "auto" the
    sparse LU where it pays for `hb` (:meth:`SparseLU.pays`) and the dense LU otherwise;
    checked against `hb` (:meth:`LinearSolver.check`)."""
    if isinstance(choice, LinearSolver):
        solver = choice
    elif choice == "auto":
        sparse = SparseLU()
        solver = sparse if sparse.pays(hb) else DenseLU()
    elif choice in SOLVERS:
        solver = SOLVERS[choice]()
    else:
        raise InputError(f"`linear_solver` must be one of {', '.join(LINEAR_SOLVERS)} or an "
                         f"anm.linsolve.LinearSolver, got {choice!r}", where="continuation")
    solver.check(hb)
    return solver


def det_sign(hb: HarmonicBalance, U, border) -> float:
    """sign det [J(U); border^T] by the solver `auto` takes for `hb` (the dense LU, or the
    sparse LU by bordering, whose SuperLU factors know their determinant's sign)."""
    solver = linear_solver(hb)
    if isinstance(solver, SparseLU):
        solver = SparseLU("bordered")
    return float(solver.factor(hb, np.asarray(U, dtype=float),
                               np.asarray(border, dtype=float)).sign())
