"""Sparse LU of the step matrix [J; t^T], for large systems whose Jacobian is block-sparse.

A harmonic-balance Jacobian is dense inside each block (equation, unknown) that a term couples
(a time-varying coefficient couples all harmonics) and zero elsewhere: a chain of gears or the
pump's hose segments couple few pairs.  The step matrix [J; t^T] of the ANM has a dense last row
(the tangent), which ruins a sparse LU's fill-in.  So it is solved by bordering: a sparse LU of
J without the column c where the tangent is largest (regular at regular points and at simple
folds, where the null vector t of J has t_c != 0), and one elimination of the tangent row
(Keller's bordering algorithm).  `benchmarks/bench_sparse_lu.py` measures both against the
dense LU.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .hbm import Operators, jacobian_matrix

#: Below this many unknowns, or above this fraction of nonzero Jacobian entries, `solver: auto`
#: keeps the dense LU (bench_sparse_lu: SuperLU wins on chains of gears and the pump, loses on
#: a gear pair, whose blocks cover 45 % of the Jacobian).
SPARSE_MIN_SIZE = 500
SPARSE_MAX_DENSITY = 0.2


def block_density(ops: Operators) -> float:
    """Fraction of the Jacobian covered by its coupled (equation, unknown) blocks: an upper
    bound of its density, from the operators' structure alone (no evaluation)."""
    n, w = ops.P.shape[0], ops.E.shape[1]
    pairs = {(int(e), int(u)) for dest in (ops.v_dest, ops.d_dest)
             for e, u in np.asarray(dest).T if u < n}
    return (len(pairs) * w * w + n * w) / ((n * w) * (n * w + 1))


class Pattern:
    """Structural nonzeros of the Jacobian J (n(2H+1) x n(2H+1)+1) of a harmonic balance, in
    compressed-column order: J's values at ``(rows, cols)`` are the CSC data."""

    def __init__(self, hb):
        rng = np.random.default_rng(0)
        mask = np.zeros((hb.size - 1, hb.size), dtype=bool)
        for _ in range(2):       # two random points: no entry vanishes at both by accident
            U = jnp.asarray(rng.normal(size=hb.size))
            mask |= np.asarray(hb.jacobian(U)) != 0
        cols, rows = np.nonzero(mask.T)               # column-major: CSC order
        self.shape = mask.shape
        self.rows = jnp.asarray(rows, dtype=jnp.int32)
        self.cols = jnp.asarray(cols, dtype=jnp.int32)
        self.indices = rows.astype(np.int32)
        self.indptr = np.searchsorted(cols, np.arange(self.shape[1] + 1)).astype(np.int32)

    @property
    def density(self) -> float:
        return self.indices.size / (self.shape[0] * self.shape[1])

    def matrix(self, ops: Operators, U) -> scipy.sparse.csc_matrix:
        """J(U) as a sparse matrix (assembled on the device, only its nonzeros transferred)."""
        data = np.asarray(_values(ops, jnp.asarray(U), self.rows, self.cols))
        return scipy.sparse.csc_matrix((data, self.indices, self.indptr), shape=self.shape)


@jax.jit
def _values(ops: Operators, U, rows, cols):
    return jacobian_matrix(ops, U)[rows, cols]


class BorderedLU:
    """Solves [J; t^T] x = b with a sparse LU of J without its column c = argmax |t_c|.

    With J_c = J minus column c, j = J[:, c], w = J_c^-1 j and y = J_c^-1 b[:-1]:
    x_c = (b[-1] - t_r . y) / (t_c - t_r . w), x_r = y - x_c w (r: the other columns).
    A singular J_c (or a zero denominator) gives NaN solutions, which the caller reports.
    """

    def __init__(self, J: scipy.sparse.csc_matrix, t: np.ndarray):
        t = np.asarray(t, dtype=float)
        self.c = c = int(np.argmax(np.abs(t)))
        self.keep = np.r_[0:c, c + 1:t.size]
        self.t_r, self.t_c = t[self.keep], t[c]
        try:
            self.lu = scipy.sparse.linalg.splu(J[:, self.keep].tocsc(), permc_spec="COLAMD")
            self.w = self.lu.solve(J[:, [c]].toarray().ravel())
            self.denom = self.t_c - self.t_r @ self.w
        except RuntimeError:             # SuperLU: "Factor is exactly singular"
            self.lu, self.denom = None, 0.0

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
