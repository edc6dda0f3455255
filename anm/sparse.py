"""Sparse LU of the step matrix [J; t^T], for large systems whose Jacobian is sparse.

A harmonic-balance Jacobian is zero outside the blocks (equation, unknown) that a term couples,
and inside a block it is the multiplication operator of that term's multiplier: dense where the
multiplier is an unknown's signal (it has every harmonic), banded where it is a known function
of a few harmonics (a mesh stiffness: harmonics k and l couple only where |k -+ l| is one of
them).  Chains of gears and the pump's hose segments couple few blocks; a gear pair at a large H
has few dense blocks.  :class:`Pattern` finds those nonzeros and gathers them from the blocks,
never forming the dense matrix.

The step matrix [J; t^T] of the ANM has a dense last row (the tangent), which ruins a sparse
LU's fill-in.  So it is solved by bordering: a sparse LU of J without the column c where the
tangent is largest (regular at regular points and at simple folds, where the null vector t of
J has t_c != 0), and one elimination of the tangent row (Keller's bordering algorithm).
`benchmarks/bench_sparse_lu.py` measures both against the dense LU.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from .hbm import Operators, jacobian_destinations, jacobian_parts

#: Where `solver: auto` takes the sparse LU (see :func:`sparse_pays`).  Measured whole steps
#: (benchmarks/bench_scaling.py, RESULTS.md "Scaling"): the host's order loop costs a few
#: milliseconds a step, so the compiled dense kernel wins below about 500 unknowns, and up to
#: about 1000 unless the Jacobian is very sparse (chains of gears: 3 % at 715 unknowns, 2x
#: faster sparse; the gear pair: 10 % at 708, equal); from 1000 unknowns the sparse LU won at
#: every density measured (up to 10 %: 1.3 to 5 times faster steps).
SPARSE_MIN_SIZE = 500
SPARSE_SMALL_DENSITY = 0.05
SPARSE_LARGE_SIZE = 1000
SPARSE_MAX_DENSITY = 0.2

#: An entry of a multiplication operator below this fraction of its block's largest, at random
#: points, is the projection's round-off, not a nonzero (anm.sparse.Pattern).
STRUCTURAL_ZERO = 1e-12


def sparse_pays(size: int, density: float) -> bool:
    """Whether `solver: auto` takes the sparse LU for `size` unknowns and that fraction of
    structurally nonzero Jacobian entries (the constants above)."""
    if size < SPARSE_MIN_SIZE:
        return False
    return density <= (SPARSE_SMALL_DENSITY if size < SPARSE_LARGE_SIZE else SPARSE_MAX_DENSITY)


class Pattern:
    """Structural nonzeros of the Jacobian J (n(2H+1) x n(2H+1)+1) of a harmonic balance, in
    compressed-column order, and how to gather them: :meth:`matrix` computes the entries that
    the dense assembly would sum (:func:`anm.hbm.jacobian_parts`: the blocks, cyclic sums and
    replaced rows) and sums each nonzero's few contributions by one gather, so neither the
    device nor the host ever holds the dense J."""

    def __init__(self, hb):
        rows, cols, block = jacobian_destinations(hb.ops)
        # every term's weight scaled to 1: at random points of size 1 each term then adds O(1)
        # where it has harmonics, whatever its coefficient (a term of 1e-14 x^3 beside x is
        # small there, not at a solution where x is 1e5)
        W = np.asarray(hb.ops.W)
        peak = np.abs(W).max(axis=1, keepdims=True)
        ops = hb.ops._replace(W=jnp.asarray(W / np.where(peak > 0, peak, 1.0)))
        rng = np.random.default_rng(0)
        nonzero = np.zeros(rows.size, dtype=bool)
        for _ in range(2):       # two random points: no entry vanishes at both by accident
            parts = np.abs(np.asarray(_parts(ops, jnp.asarray(rng.normal(size=hb.size)))))
            scale = np.zeros(block[-1] + 1 if block.size else 0)
            np.fmax.at(scale, block, parts)
            # a block's entries from harmonics its multiplier lacks are round-off of the
            # projection from samples (1e-17 where the block is 1): not structure.  A NaN
            # (a real power of a negative random B) counts as nonzero.
            nonzero |= ~(parts <= STRUCTURAL_ZERO * scale[block])
        src = np.flatnonzero(nonzero & (rows >= 0))
        self.shape = (hb.size - 1, hb.size)
        key = cols[src] * self.shape[0] + rows[src]     # column-major: CSC order
        order = np.argsort(key, kind="stable")
        key, src = key[order], src[order]
        keys, first, count = np.unique(key, return_index=True, return_counts=True)
        # sources[r, j]: the r-th contribution to nonzero j (the appended zero where it has
        # fewer): value and derivative pairs of one (equation, unknown), a cyclic sum
        self.sources = np.full((max(count.max(initial=0), 1), keys.size), rows.size)
        self.sources[np.arange(key.size) - np.repeat(first, count),
                     np.repeat(np.arange(keys.size), count)] = src
        self.sources = jnp.asarray(self.sources, dtype=jnp.int32 if rows.size < 2**31
                                   else jnp.int64)
        cols_nz = keys // self.shape[0]
        self.indices = (keys % self.shape[0]).astype(np.int32)
        self.indptr = np.searchsorted(cols_nz, np.arange(self.shape[1] + 1)).astype(np.int32)
        self.n, self.width = hb.n, 2 * hb.H + 1
        self.ordering = None        # (name, column order, SuperLU's permc_spec), see factor

    def orderings(self):
        """Candidate column orders of J for SuperLU: (name, order of J's columns, permc_spec).

        Measured on our Jacobians (benchmarks/bench_sparse_lu.py), SuperLU's COLAMD fills far
        more than the unknowns' own order on chains of gears and the pump, whose variables are
        listed along the chain or the line: COLAMD breaks up the (equation, unknown) blocks,
        dense or banded, that the unknowns' own order keeps together.  So the candidates are
        the variables' own order, their reverse Cuthill-McKee order on the graph of coupled
        (equation, unknown) blocks (for systems listed out of order) and COLAMD; the first
        factorisation keeps the one whose factors fill least."""
        w, n = self.width, self.n
        var_col = np.minimum(np.repeat(np.arange(self.shape[1]), np.diff(self.indptr)) // w, n)
        B = scipy.sparse.csr_matrix((np.ones(self.indices.size), (self.indices // w, var_col)),
                                    shape=(n + 1, n + 1))
        perm = scipy.sparse.csgraph.reverse_cuthill_mckee((B + B.T).tocsr(),
                                                          symmetric_mode=True)
        own = np.arange(self.shape[1])
        rcm = np.concatenate([own[v * w:(v + 1) * w] if v < n else own[-1:] for v in perm])
        return [("the variables' own", own, "NATURAL"), ("reverse Cuthill-McKee", rcm, "NATURAL"),
                ("COLAMD", own, "COLAMD")]

    def factor(self, J: scipy.sparse.csc_matrix, t: np.ndarray) -> "BorderedLU":
        """The bordered LU of [J; t^T] in the column order of :attr:`ordering`, which the first
        call chooses: the candidate of :meth:`orderings` whose factors fill least there."""
        if self.ordering is not None:
            return BorderedLU(J, t, *self.ordering[1:])
        lu = ordering = None
        for name, order, spec in self.orderings():      # at most two factorisations held
            candidate = BorderedLU(J, t, order, spec)
            if lu is None or candidate.fill < lu.fill:
                lu, ordering = candidate, (name, order, spec)
        if lu.lu is not None:
            self.ordering = ordering
        return lu

    @property
    def density(self) -> float:
        return self.indices.size / (self.shape[0] * self.shape[1])

    def matrix(self, ops: Operators, U) -> scipy.sparse.csc_matrix:
        """J(U) as a sparse matrix (its nonzeros gathered on the device, only they transferred)."""
        data = np.asarray(_values(ops, jnp.asarray(U), self.sources))
        return scipy.sparse.csc_matrix((data, self.indices, self.indptr), shape=self.shape)


_parts = jax.jit(jacobian_parts)


@jax.jit
def _values(ops: Operators, U, sources):
    parts = jacobian_parts(ops, U)
    return jnp.concatenate([parts, jnp.zeros(1, dtype=parts.dtype)])[sources].sum(axis=0)


class BorderedLU:
    """Solves [J; t^T] x = b with a sparse LU of J without its column c = argmax |t_c|.

    With J_c = J minus column c, j = J[:, c], w = J_c^-1 j and y = J_c^-1 b[:-1]:
    x_c = (b[-1] - t_r . y) / (t_c - t_r . w), x_r = y - x_c w (r: the other columns).
    J_c's columns are taken in `order` (all of J's columns; default their own order) and
    SuperLU orders them further by `permc_spec` ("NATURAL": not at all).
    A singular J_c (or a zero denominator) gives NaN solutions, which the caller reports.
    """

    def __init__(self, J: scipy.sparse.csc_matrix, t: np.ndarray, order=None,
                 permc_spec: str = "NATURAL"):
        t = np.asarray(t, dtype=float)
        self.c = c = int(np.argmax(np.abs(t)))
        order = np.arange(t.size) if order is None else np.asarray(order)
        self.keep = order[order != c]
        self.t_r, self.t_c = t[self.keep], t[c]
        try:
            self.lu = scipy.sparse.linalg.splu(J[:, self.keep].tocsc(), permc_spec=permc_spec)
            self.w = self.lu.solve(J[:, [c]].toarray().ravel())
            self.denom = self.t_c - self.t_r @ self.w
        except RuntimeError:             # SuperLU: "Factor is exactly singular"
            self.lu, self.denom = None, 0.0

    @property
    def fill(self) -> float:
        """Nonzeros of the factors L + U (infinite when J_c is singular)."""
        return np.inf if self.lu is None else float(self.lu.L.nnz + self.lu.U.nnz)

    def solve(self, b) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        x = np.empty(b.size)
        if self.lu is None or self.denom == 0.0:
            x.fill(np.nan)
            return x
        y = self.lu.solve(b[:-1])
        xc = (b[-1] - self.t_r @ y) / self.denom
        x[self.keep] = y - xc * self.w
        x[self.c] = xc
        return x
