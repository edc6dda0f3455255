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

Where dense blocks hold most of the nonzeros (a gear pair's backlash auxiliaries at a large H),
SuperLU eliminates them at a fraction of LAPACK's speed.  There :class:`CondensedLU` condenses
the other unknowns onto the dense blocks' (a Schur complement, factored by LAPACK); the rest
falls apart into small independent blocks (harmonics of linear unknowns), inverted one by one.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

from .hbm import (Operators, jacobian_blocks, jacobian_destinations, jacobian_gathers,
                  jacobian_parts, jacobian_table)

#: Where `solver: auto` takes the sparse LU (see :func:`sparse_pays`).  Measured whole steps
#: (benchmarks/bench_scaling.py, RESULTS.md "Scaling"): the host's order loop costs a few
#: milliseconds a step, so the compiled dense kernel wins below about 500 unknowns, and up to
#: about 1000 unless the Jacobian is very sparse (chains of gears: 3 % at 715 unknowns, 2x
#: faster sparse), or where the condensed LU keeps at most SPARSE_CONDENSED_SHARE of the
#: unknowns (the gear pair: 10 % nonzero at 708 unknowns, condensed onto 305: 1.2-2x faster
#: steps and 1.5x faster branches in two runs; at 358 unknowns the dense path's branch was 1.5x
#: faster, at 498 the sparse one's 1.2x); from 1000 unknowns the sparse LU won at every density
#: measured (up to 10 %: 1.3 to 5 times faster steps).
SPARSE_MIN_SIZE = 500
SPARSE_SMALL_DENSITY = 0.05
SPARSE_CONDENSED_SHARE = 0.5
SPARSE_LARGE_SIZE = 1000
SPARSE_MAX_DENSITY = 0.2

#: An entry of a multiplication operator below this fraction of its block's largest, at random
#: points, is the projection's round-off, not a nonzero (anm.sparse.Pattern).
STRUCTURAL_ZERO = 1e-12

#: A block (equation, unknown) with more than this fraction of its entries nonzero is dense;
#: where dense blocks hold more than CONDENSE_SHARE of the nonzeros, the steps condense onto
#: their unknowns (:class:`CondensedLU`; measured in benchmarks/bench_sparse_lu.py).
DENSE_BLOCK = 0.5
CONDENSE_SHARE = 0.5

#: ... provided the rest falls apart into independent blocks of at most this many unknowns
#: (a harmonic of the linear, constant-coefficient unknowns is one), inverted one by one.
COMPONENT_MAX = 256

#: The solves a step makes with one factorisation (its tangent and orders 2-20 at order 20),
#: by which Pattern.factor weighs a solve against a factorisation.
STEP_SOLVES = 20

#: A condensed factorisation whose backward error (one solve of a random right side) exceeds
#: this is not used: the part it eliminates block by block is near singular there (see
#: CondensedLU; a sound one's is below 1e-16 on our Jacobians).
CONDENSED_BACKWARD_ERROR = 1e-13


def jacobian_pattern(hb) -> "Pattern":
    """The structural nonzeros of `hb`'s Jacobian (:class:`Pattern`), found once per balance
    (kept in ``hb.derived``)."""
    if "pattern" not in hb.derived:
        hb.derived["pattern"] = Pattern(hb)
    return hb.derived["pattern"]


def sparse_pays(size: int, density: float, condensed: float | None = None) -> bool:
    """Whether `solver: auto` takes the sparse LU for `size` unknowns, that fraction of
    structurally nonzero Jacobian entries and, where the condensed LU applies, that fraction of
    the unknowns kept in its Schur complement (`condensed`; the constants above)."""
    if size < SPARSE_MIN_SIZE:
        return False
    if condensed is not None and condensed <= SPARSE_CONDENSED_SHARE:
        return True
    return density <= (SPARSE_SMALL_DENSITY if size < SPARSE_LARGE_SIZE else SPARSE_MAX_DENSITY)


class Pattern:
    """Structural nonzeros of the Jacobian J (n(2H+1) x n(2H+1)+1) of a harmonic balance, in
    compressed-column order, and how to gather them: :meth:`matrix` computes the entries that
    the dense assembly would sum (:func:`anm.hbm.jacobian_parts`: the blocks, cyclic sums and
    replaced rows) and sums each nonzero's few contributions, each gathered from the short
    :func:`anm.hbm.jacobian_table` (a block's entries are two of its multiplier's Fourier
    coefficients), so the steps never form the dense J or its blocks (the probe of the
    structure does, once, at two random points)."""

    def __init__(self, hb):
        # a balance whose auxiliaries carry more harmonics than its primaries (hb.keep): the
        # structure is found on its uniform layout and the solved rows and columns kept
        self.hb = hb
        uni = hb.unmasked
        # every term's weight scaled to 1: at random points of size 1 each term then adds O(1)
        # where it has harmonics, whatever its coefficient (a term of 1e-14 x^3 beside x is
        # small there, not at a solution where x is 1e5)
        W = np.asarray(uni.ops.W)
        peak = np.abs(W).max(axis=1, keepdims=True)
        ops = uni.ops._replace(W=jnp.asarray(W / np.where(peak > 0, peak, 1.0)))
        rng = np.random.default_rng(0)
        nonzero = False
        for _ in range(2):       # two random points: no entry vanishes at both by accident
            nonzero = nonzero | np.asarray(_nonzero(ops, jnp.asarray(rng.normal(size=uni.size))))
        src = np.flatnonzero(nonzero)
        rows, cols = jacobian_destinations(uni.ops, src)
        src, rows, cols = src[rows >= 0], rows[rows >= 0], cols[rows >= 0]
        w = 2 * hb.H + 1
        #: the variable of each row and column of J (hb.n: the parameter's column)
        self.var = np.minimum(np.arange(uni.size) // w, hb.n)
        if hb.keep is not None:
            solved = np.r_[hb.keep, uni.size - 1]
            where = np.full(uni.size, -1)
            where[solved] = np.arange(solved.size)
            rows, cols = where[rows], where[cols]
            ok = (rows >= 0) & (cols >= 0)
            src, rows, cols = src[ok], rows[ok], cols[ok]
            self.var = self.var[solved]
        self.shape = (hb.size - 1, hb.size)
        key = cols * self.shape[0] + rows               # column-major: CSC order
        order = np.argsort(key, kind="stable")
        key, src = key[order], src[order]
        keys, first, count = np.unique(key, return_index=True, return_counts=True)
        # sources[r, j]: the r-th contribution to nonzero j (the appended zero where it has
        # fewer): value and derivative pairs of one (equation, unknown), a cyclic sum; each
        # gathered from two entries of the short jacobian_table (signs exact in float32: halves
        # of harmonic numbers)
        sources = np.full((max(count.max(initial=0), 1), keys.size), nonzero.size)
        sources[np.arange(key.size) - np.repeat(first, count),
                np.repeat(np.arange(keys.size), count)] = src
        i1, s1, i2, s2 = jacobian_gathers(uni.ops, sources)
        sign = np.float32 if np.array_equal(np.float32(np.r_[s1, s2]), np.r_[s1, s2]) else float
        self.gathers = (jnp.asarray(i1, dtype=jnp.int32), jnp.asarray(s1, dtype=sign),
                        jnp.asarray(i2, dtype=jnp.int32), jnp.asarray(s2, dtype=sign))
        cols_nz = keys // self.shape[0]
        self.indices = (keys % self.shape[0]).astype(np.int32)
        self.indptr = np.searchsorted(cols_nz, np.arange(self.shape[1] + 1)).astype(np.int32)
        self.n = hb.n
        self.ordering = None        # (name, column order, SuperLU's permc_spec), see factor
        self.factorisations = {"condensed": 0, "bordered": 0}     # done so far, by kind
        self.condense = None        # whether the steps condense (measured by factor)
        self._partition = None      # the CondensedLU's partition, see partition()

    def orderings(self):
        """Candidate column orders of J for SuperLU: (name, order of J's columns, permc_spec).

        Measured on our Jacobians (benchmarks/bench_sparse_lu.py), SuperLU's COLAMD fills far
        more than the unknowns' own order on chains of gears and the pump, whose variables are
        listed along the chain or the line: COLAMD breaks up the (equation, unknown) blocks,
        dense or banded, that the unknowns' own order keeps together.  So the candidates are
        the variables' own order, their reverse Cuthill-McKee order on the graph of coupled
        (equation, unknown) blocks (for systems listed out of order) and COLAMD; the first
        factorisation keeps the one whose factors fill least."""
        n = self.n
        var_row, var_col = self._variables()
        B = scipy.sparse.csr_matrix((np.ones(self.indices.size), (var_row, var_col)),
                                    shape=(n + 1, n + 1))
        perm = scipy.sparse.csgraph.reverse_cuthill_mckee((B + B.T).tocsr(),
                                                          symmetric_mode=True)
        own = np.arange(self.shape[1])
        rcm = np.concatenate([own[self.var == v] for v in perm])
        return [("the variables' own", own, "NATURAL"), ("reverse Cuthill-McKee", rcm, "NATURAL"),
                ("COLAMD", own, "COLAMD")]

    def _variables(self):
        """(row variable, column variable) of each nonzero (n: the parameter's column)."""
        cols = np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))
        return self.var[self.indices], self.var[cols]

    def partition(self):
        """The partition of [J; t^T] that :class:`CondensedLU` condenses by, or None where
        dense blocks (more than DENSE_BLOCK of their entries nonzero) hold no more than
        CONDENSE_SHARE of the nonzeros.  Computed once per balance.

        D: the equations and unknowns of every variable with a dense block, the tangent's row
        and the parameter's column; S: the others, less a maximum structural matching's
        unmatched rows and columns (a rigid-body rotation has no stiffness of its own: its
        mean is held only through a dense block's equations), which go to D.  None too where
        S does not fall apart into independent blocks of at most COMPONENT_MAX unknowns."""
        if self._partition is None:
            self._partition = self._find_partition() or False
        return self._partition or None

    def _find_partition(self):
        n = self.n
        vr, vc = self._variables()
        count = np.zeros((n, n + 1))
        np.add.at(count, (vr, vc), 1)
        width = np.bincount(self.var, minlength=n + 1)[:n]       # coefficients per variable
        dense = count > DENSE_BLOCK * width[:, None] * np.r_[width, width.max(initial=1)]
        if count[dense].sum() <= CONDENSE_SHARE * self.indices.size:
            return None
        dvars = np.zeros(n + 1, dtype=bool)
        dvars[np.flatnonzero(dense.any(axis=1))] = True
        dvars[np.flatnonzero(dense.any(axis=0))] = True
        dvars[n] = True
        N = self.shape[1]
        var = self.var                                # of K's rows and columns alike
        S = np.flatnonzero(~dvars[var])
        if S.size == 0:
            return None
        J = self._probe()
        A = J[S][:, S]
        match = scipy.sparse.csgraph.maximum_bipartite_matching(A.tocsr(), perm_type="column")
        matched = np.zeros(S.size, dtype=bool)
        matched[match[match >= 0]] = True
        Sr, Sc = S[match >= 0], S[matched]
        if Sr.size == 0:
            return None
        A = J[Sr][:, Sc]
        # A's independent blocks: the connected components of its bipartite graph
        graph = scipy.sparse.bmat([[None, A], [A.T, None]])
        _, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
        _, label = np.unique(label, return_inverse=True)
        if np.bincount(label[:Sr.size]).max(initial=0) > COMPONENT_MAX:
            return None
        Dr = np.setdiff1d(np.arange(N), Sr)           # the tangent's row N - 1 last
        Dc = np.setdiff1d(np.arange(N), Sc)
        return Partition(J, A, Sr, Sc, Dr[:-1], Dc, label[:Sr.size], label[Sr.size:])

    def _probe(self) -> scipy.sparse.csr_matrix:
        """J's pattern with each nonzero's index + 1 as its value: slices of it say where
        their entries lie in J.data."""
        return scipy.sparse.csc_matrix((np.arange(1.0, self.indices.size + 1), self.indices,
                                        self.indptr), shape=self.shape).tocsr()

    def describe(self) -> str:
        """How the factorisations so far were done (for the solver summary)."""
        done = self.factorisations
        bordered = "SuperLU, bordered" + (f", columns in {self.ordering[0]} order"
                                          if self.ordering is not None else "")
        if not done["condensed"]:
            return bordered
        p = self._partition
        text = (f"condensed onto the {p.Dc.size} unknowns of its dense blocks (LAPACK), the "
                f"other {p.Sc.size} eliminated in independent blocks of at most {p.largest}")
        if done["bordered"]:
            text += (f"; {bordered} at {done['bordered']} of "
                     f"{done['bordered'] + done['condensed']} factorisations (the condensed "
                     "one's backward error too large there)")
        return text

    def factor(self, J: scipy.sparse.csc_matrix, t: np.ndarray):
        """A factorisation of [J; t^T] (with a ``solve(b)``): the bordered LU
        (:meth:`bordered`) or, where :meth:`partition` applies, the condensed one
        (:class:`CondensedLU`), whichever the first call measured faster for a step (its
        factorisation, the condensed one's timed twice, and STEP_SOLVES solves).  The two
        differ in kind (level-3 dense against sparse elimination), which fill does not
        compare.  A condensed factorisation whose backward error is too large is replaced by
        the bordered one (for the balance if that happens at the first call, else for that
        step).  :meth:`describe` says which were used."""
        partition = self.partition() if J.data.size == self.indices.size else None
        if partition is not None and self.condense is not False:
            t0 = time.perf_counter()
            lu = CondensedLU(J, t, partition)
            if lu.backward_error <= CONDENSED_BACKWARD_ERROR:
                if self.condense is None:       # the first call: measure the bordered one
                    first = time.perf_counter() - t0
                    t0 = time.perf_counter()    # and the condensed once more (the first one
                    lu = CondensedLU(J, t, partition)     # pays one-time costs), the faster
                    condensed = _step_time(lu, min(first, time.perf_counter() - t0))
                    other = self.bordered(J, t)
                    self.condense = condensed < _step_time(other, other.time)
                    if not self.condense:
                        self.factorisations["bordered"] += 1
                        return other
                self.factorisations["condensed"] += 1
                return lu
            if self.condense is None:           # unsound at the first call: not for this
                self.condense = False           # balance (later, only for that step)
        self.factorisations["bordered"] += 1
        return self.bordered(J, t)

    def bordered(self, J: scipy.sparse.csc_matrix, t: np.ndarray) -> "BorderedLU":
        """The bordered LU of [J; t^T] in the column order of :attr:`ordering`, which the first
        call chooses: the candidate of :meth:`orderings` whose factors fill least there (its
        ``time``: how long it took)."""
        if self.ordering is not None:
            t0 = time.perf_counter()
            lu = BorderedLU(J, t, *self.ordering[1:])
            lu.time = time.perf_counter() - t0
            return lu
        lu = ordering = None
        for name, order, spec in self.orderings():      # at most two factorisations held
            t0 = time.perf_counter()
            candidate = BorderedLU(J, t, order, spec)
            candidate.time = time.perf_counter() - t0
            if lu is None or candidate.fill < lu.fill:
                lu, ordering = candidate, (name, order, spec)
        if lu.lu is not None:
            self.ordering = ordering
        return lu

    def condensed_share(self) -> float | None:
        """The fraction of the unknowns the condensed LU keeps in its Schur complement (None
        where :meth:`partition` does not apply)."""
        p = self.partition()
        return None if p is None else p.Dc.size / self.shape[1]

    @property
    def density(self) -> float:
        return self.indices.size / (self.shape[0] * self.shape[1])

    def matrix(self, ops: Operators, U) -> scipy.sparse.csc_matrix:
        """J(U) as a sparse matrix (its nonzeros gathered on the device, only they transferred)."""
        if self.hb.keep is not None:                   # gathered from the uniform layout's table
            ops, U = self.hb.unmasked.ops, self.hb.to_uniform(np.asarray(U))
        data = np.asarray(_values(ops, jnp.asarray(U), self.gathers))
        return scipy.sparse.csc_matrix((data, self.indices, self.indptr), shape=self.shape)


def _step_time(lu, factor_time: float) -> float:
    """A factorisation's time and STEP_SOLVES of its solves (the fastest of three timed: one
    hiccup of the machine, times STEP_SOLVES, would decide the choice)."""
    b = np.ones(lu.size)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        lu.solve(b)
        times.append(time.perf_counter() - t0)
    return factor_time + STEP_SOLVES * min(times)


@jax.jit
def _nonzero(ops: Operators, U):
    """Which entries of :func:`anm.hbm.jacobian_parts` are structurally nonzero at U: in a
    block, those above STRUCTURAL_ZERO of its largest (the others are round-off of the
    projection from samples, 1e-17 where the block is 1: harmonics its multiplier lacks); any
    other entry not zero.  A NaN (a real power of a negative random B) counts as nonzero."""
    parts = jnp.abs(jacobian_parts(ops, U))
    size = ops.E.shape[1]
    nb = jacobian_blocks(ops) * size * size
    blocks = parts[:nb].reshape(-1, size * size)
    scale = jnp.nanmax(blocks, axis=1, keepdims=True, initial=0.0)
    return jnp.concatenate([~(blocks <= STRUCTURAL_ZERO * scale).reshape(-1),
                            ~(parts[nb:] <= STRUCTURAL_ZERO * parts[nb:])])


@jax.jit
def _values(ops: Operators, U, gathers):
    i1, s1, i2, s2 = gathers
    table = jacobian_table(ops, U)
    return (table[i1] * s1.astype(U.dtype) + table[i2] * s2.astype(U.dtype)).sum(axis=0)


def _parity(perm) -> float:
    """+1 or -1: the sign of a permutation (an index array), (-1)^(n - its cycles).  Each
    cycle is found by its smallest index, spread along it by pointer doubling (log2 n numpy
    passes: SuperLU's permutations of every sparse step are thousands long)."""
    perm = np.asarray(perm)
    low, step = np.arange(perm.size), perm.copy()
    for _ in range(max(int(perm.size).bit_length(), 1)):
        low = np.minimum(low, low[step])
        step = step[step]
    cycles = int(np.count_nonzero(low == np.arange(perm.size)))
    return -1.0 if (perm.size - cycles) % 2 else 1.0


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
        self.size = t.size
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

    def sign(self) -> float:
        """sign det [J; t^T]: det [J_c, j; t_r, t_c] = det J_c * denom, times the parity of
        moving column c last; det J_c from SuperLU's U (L has a unit diagonal) and its row and
        column permutations."""
        if self.lu is None or self.denom == 0.0:
            return np.nan
        d = np.sign(self.lu.U.diagonal()).prod()
        cols = np.r_[self.keep, self.c]
        return float(d * _parity(self.lu.perm_r) * _parity(self.lu.perm_c) * _parity(cols)
                     * np.sign(self.denom))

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


class Partition:
    """Rows and columns of K = [J; t^T] (N x N) for :class:`CondensedLU`: Sr, Sc (the part
    eliminated, square), Dr (J's other rows; the tangent's row N - 1 follows them), Dc (the
    other columns); the blocks A, B, C, D of J in them; and A's independent diagonal blocks
    (the connected components of its graph, grouped by size), by which it is inverted.

    `probe`: J's pattern holding each nonzero's index + 1 (entries of a slice of it say where
    they lie in J.data); `A`: its block (Sr, Sc)."""

    def __init__(self, probe: scipy.sparse.csr_matrix, A: scipy.sparse.csr_matrix, Sr, Sc, Dr,
                 Dc, row_label, col_label):
        self.Sr, self.Sc, self.Dr, self.Dc = Sr, Sc, Dr, Dc
        self.B = _Block(probe[Sr][:, Dc])
        self.C = _Block(probe[Dr][:, Sc])
        D = _Block(probe[Dr][:, Dc])
        # D's entries: where in J.data, and where in the dense complement (flat; its last row
        # is the tangent's)
        self.D_src = D.src
        self.D_flat = (np.repeat(np.arange(Dr.size), np.diff(D.indptr)) * Dc.size
                       + D.indices).astype(np.int64)
        # A's components (row_label, col_label: the component of each row and column; as many
        # rows as columns in each, A being structurally regular), grouped by their size m:
        # per group, the rows R and columns Cc of each (k x m, positions in Sr and Sc) and
        # where the entries of its m x m block lie in J.data (-1: zero)
        size = np.bincount(row_label)
        pos_r, pos_c = _rank_within(row_label), _rank_within(col_label)
        A = A.tocoo()
        self.groups = []
        rows, cols = [], []
        for m in np.unique(size):
            comps = np.flatnonzero(size == m)
            k = np.full(size.size, -1)
            k[comps] = np.arange(comps.size)
            R = np.empty((comps.size, m), dtype=np.int64)
            Cc = np.empty((comps.size, m), dtype=np.int64)
            r, c = np.flatnonzero(k[row_label] >= 0), np.flatnonzero(k[col_label] >= 0)
            R[k[row_label[r]], pos_r[r]] = r
            Cc[k[col_label[c]], pos_c[c]] = c
            src = np.full((comps.size, m, m), -1, dtype=np.int64)
            e = np.flatnonzero(k[row_label[A.row]] >= 0)
            src[k[row_label[A.row[e]]], pos_r[A.row[e]], pos_c[A.col[e]]] = (
                A.data[e].astype(np.int64) - 1)
            self.groups.append(src)
            # A^-1 (Sc x Sr): entry (i, j) of a block's inverse at row Cc[i], column R[j]
            rows.append(np.repeat(Cc, m, axis=1).ravel())
            cols.append(np.tile(R, (1, m)).ravel())
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.inv_order = np.lexsort((cols, rows))
        self.inv_indices = cols[self.inv_order].astype(np.int32)
        self.inv_indptr = np.searchsorted(rows[self.inv_order],
                                          np.arange(Sc.size + 1)).astype(np.int32)
        self.largest = int(size.max())

    def inverse(self, data) -> scipy.sparse.csr_matrix:
        """A^-1 from J.data, block by block (LinAlgError where a block is singular)."""
        vals = np.concatenate([np.linalg.inv(np.where(src >= 0, data[src], 0.0)).ravel()
                               for src in self.groups])
        return scipy.sparse.csr_matrix((vals[self.inv_order], self.inv_indices,
                                        self.inv_indptr), shape=(self.Sc.size, self.Sr.size))


def _rank_within(label: np.ndarray) -> np.ndarray:
    """Position of each element among those with its label (in index order)."""
    order = np.argsort(label, kind="stable")
    first = np.searchsorted(label[order], label[order])
    rank = np.empty(label.size, dtype=np.int64)
    rank[order] = np.arange(label.size) - first
    return rank


class _Block:
    """A block of J as a CSR pattern and the positions of its entries in J.data."""

    def __init__(self, probe_block: scipy.sparse.csr_matrix):
        probe_block.sort_indices()
        self.src = probe_block.data.astype(np.int64) - 1
        self.indices, self.indptr = probe_block.indices, probe_block.indptr
        self.shape = probe_block.shape

    def matrix(self, data) -> scipy.sparse.csr_matrix:
        return scipy.sparse.csr_matrix((data[self.src], self.indices, self.indptr),
                                       shape=self.shape)


class CondensedLU:
    """Solves K x = b, K = [J; t^T] = [[A, B], [C, D]] in a :class:`Partition` (S: the part
    without dense blocks, D: the dense blocks' equations and unknowns, the tangent's row and
    the parameter's column), by condensation onto D:

        (D - C A^-1 B) x_D = b_D - C A^-1 b_S,   x_S = A^-1 (b_S - B x_D).

    A has no dense block and falls apart into small independent blocks (each harmonic of
    linear, constant-coefficient unknowns is one), so A^-1 is formed block by block, sparse;
    the Schur complement is dense and factored by LAPACK, at level-3 speed where SuperLU would
    eliminate the dense blocks at level 2.  The partition keeps A structurally regular;
    numerically A can still be near singular where K is not (a resonance of the part S alone,
    undamped), which the backward error of one solve of a random right side detects
    (:attr:`backward_error`: inf where A or the complement is singular); the caller then
    factors K otherwise.
    """

    def __init__(self, J: scipy.sparse.csc_matrix, t: np.ndarray, p: Partition):
        self.p = p
        data = J.data
        t = np.asarray(t, dtype=float)
        self.t_S, self.size = t[p.Sc], t.size
        self.B, self.C = p.B.matrix(data), p.C.matrix(data)
        self.backward_error = np.inf
        try:
            self.Ainv = p.inverse(data)
        except np.linalg.LinAlgError:       # a block of A exactly singular
            self.Ainv = None
            return
        W = (self.Ainv @ self.B).tocsr()              # A^-1 B, sparse: few harmonics each
        schur = np.zeros((p.Dr.size + 1, p.Dc.size))
        schur.ravel()[p.D_flat] = data[p.D_src]
        schur[-1] = t[p.Dc]
        CW = (self.C @ W).tocoo()
        schur[CW.row, CW.col] -= CW.data
        schur[-1] -= W.T @ self.t_S
        with np.errstate(all="ignore"):
            self.schur = scipy.linalg.lu_factor(schur, overwrite_a=True, check_finite=False)
        if not np.all(np.isfinite(self.schur[0])) or np.any(np.diag(self.schur[0]) == 0):
            return
        b = np.random.default_rng(0).normal(size=self.size)
        x = self.solve(b)
        r = np.r_[J @ x, t @ x] - b
        rows = scipy.sparse.csc_matrix((np.abs(data), J.indices, J.indptr), shape=J.shape) @ (
            np.ones(J.shape[1]))
        norm_K = max(float(rows.max()), float(np.abs(t).sum()))      # infinity norm
        self.backward_error = float(np.max(np.abs(r))
                                    / (norm_K * np.max(np.abs(x)) + np.max(np.abs(b))))

    @property
    def fill(self) -> float:
        """Nonzeros of the factors: A^-1's and the dense complement's."""
        if self.Ainv is None:
            return np.inf
        return float(self.Ainv.nnz + self.schur[0].size)

    def solve(self, b) -> np.ndarray:
        p = self.p
        b = np.asarray(b, dtype=float)
        x = np.empty(self.size)
        if self.Ainv is None:
            x.fill(np.nan)
            return x
        b_S = b[p.Sr]
        y = self.Ainv @ b_S
        rhs = np.r_[b[p.Dr] - self.C @ y, b[-1] - self.t_S @ y]
        with np.errstate(all="ignore"):
            z = scipy.linalg.lu_solve(self.schur, rhs, check_finite=False)
        x[p.Dc] = z
        x[p.Sc] = self.Ainv @ (b_S - self.B @ z)
        return x
