"""Harmonic balance of a quadratic system, in JAX (float64).

Layout of the unknown vector ``U`` (size ``n*(2H+1) + 1``)::

    U = [X[0, :], X[1, :], ..., X[n-1, :], lambda]
    X[i, :] = [c0, c1, s1, c2, s2, ..., cH, sH]   (unknown i = c0 + sum ck cos k tau + sk sin k tau)

with ``tau = omega t / period``.  The residual is the Fourier projection (harmonics 0..H) of each
equation's time-domain residual, evaluated on ``M >= 3H + K + 1`` equally spaced samples, where K is
the highest harmonic of the known time functions multiplying unknowns (and ``M > H + m`` for a
pure forcing of harmonic m).  With that many samples the projection of every product of two
truncated series (times a known function) is *exact* up to harmonic H -- the quadratic HBM
system is exactly quadratic, so the ANM recurrences are exact.

All work is done by one bilinear map on signal samples,
``B(Sa, Sb)[e] = P_H( sum_{terms of e} w(tau) Sa[a](tau) Sb[b](tau) )``, where the signal matrix
``S(U, h)`` stacks ``h`` (the constant signal), the unknowns, the derivatives of the differential
unknowns and lambda.  Then::

    R(U)      = B(S(U, 1), S(U, 1))       (residual)
    Q(Ua, Ub) = B(S(Ua, 0), S(Ub, 0))     (bilinear part)
    c         = B(S(0, 1), S(0, 1))       (constant part);  L(U) = R(U) - c - Q(U, U)

The Jacobian is assembled densely from multiplication operators (:func:`jacobian_matrix`), or
its nonzeros alone from the multipliers' coefficients the blocks are made of
(:func:`jacobian_table`, gathered by anm.sparse; :func:`jacobian_parts`: the blocks unsummed);
``jacobian_ad`` (forward-mode ``jax.jacfwd`` of R) is kept as their reference.

The jitted functions take an :class:`Operators` pytree of arrays, so they are compiled once per
array *shape* (system size, H, number of terms) and reused across systems and parameter values.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Mapping, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import jaxconfig  # noqa: F401  (float64, the compilation cache)
from .errors import InputError
from .fourier import scatter, slot_harmonics, synthesis_matrices
from .functions import BY_NAME, KINDS, REGISTRY
from .quadratic import ONE, QuadraticSystem, trig_samples


#: the anchors' functions (anm.functions), an anchor's kind being its index here
ANCHOR_KINDS = KINDS


class Operators(NamedTuple):
    """Arrays that define the HBM system; a pytree passed to the jitted functions."""

    E: jax.Array        # (M, 2H+1) synthesis: samples = E @ coefficients
    Ed: jax.Array       # (M, 2H+1) synthesis of d/dtau
    A: jax.Array        # (2H+1, M) analysis (projection onto harmonics 0..H)
    diff: jax.Array     # (nd,) indices of the differential unknowns
    ia: jax.Array       # (T,) first signal of each term
    ib: jax.Array       # (T,) second signal of each term
    P: jax.Array        # (n, T) equation of each term (0/1)
    W: jax.Array        # (T, M) coefficient * known time function, sampled
    # analytic Jacobian (see `jacobian`): multiplier signals of the structurally nonzero
    # (equation, signal) pairs, split into value pairs (unknowns and lambda) and derivative pairs
    Ag: jax.Array       # (2(4H+1), M) samples -> [alpha_-2H..2H, beta_-2H..2H]
    T_idx: jax.Array    # (4, 2H+1, 2H+1) gather indices into gamma: value i1, i2; deriv i1, i2
    T_sgn: jax.Array    # (4, 2H+1, 2H+1) signs/scales of those gathers
    Cv: jax.Array       # (2, Pv, T) term -> value pair, through factor a (other b) / factor b
    Cd: jax.Array       # (2, Pd, T) the same for derivative pairs
    v_dest: jax.Array   # (2, Pv) equation, unknown (n for lambda) of each value pair
    d_dest: jax.Array   # (2, Pd) equation, unknown of each derivative pair
    # anchors of transcendental auxiliaries z = f(B): row z*(2H+1) (the mean of z's relation)
    # is replaced by z(0) - f(B(0)) = 0 (see anm.recast.Auxiliary)
    anc_row: jax.Array      # (A,) flat residual row
    anc_z: jax.Array        # (A,) unknown z
    anc_B: jax.Array        # (A,) unknown B
    anc_kind: jax.Array     # (A,) index into ANCHOR_KINDS
    anc_p: jax.Array        # (A,) exponent of "pow"
    anc_partner: jax.Array  # (A,) the cos anchor of a sin anchor and vice versa (else itself)
    at_zero: jax.Array      # (2H+1,) value at tau = 0 of each coefficient (1 for c_k, 0 for s_k)
    # conditions on one coefficient each, replacing the mean row of a constant unknown's
    # relation: U[ph_col] = ph_val.  Autonomous systems: row ph_row (the mean of omega's
    # relation) is the phase condition (ph_col: the s1 coefficient of the first unknown, value
    # 0); an augmented system's normalisation (QuadraticSystem.normalisation: the mean of an
    # unknown fixed, value 1)
    ph_row: jax.Array       # (P,)
    ph_col: jax.Array       # (P,)
    ph_val: jax.Array       # (P,)
    # cyclic sums y = cyclic_sum(x, N) (anm.quadratic): the constant linear operator
    # -N [k multiple of N] from coefficient cy_col of x to row cy_row of y's residual
    cy_row: jax.Array       # (C,)
    cy_col: jax.Array       # (C,)
    cy_val: jax.Array       # (C,)
    # the terms with two unknown factors (the only ones in the ANM orders' right-hand sides:
    # a factor "1" is zero in every order above 0)
    quad: jax.Array         # (Tq,) indices into the terms
    # a balance whose unknowns carry different numbers of harmonics (auxiliaries with more
    # than the primary unknowns, see HarmonicBalance.build): the flat coefficients of the
    # uniform layout that are solved, in order; empty when all are.  The kernels take and
    # return vectors of the solved coefficients (and lambda) and work on the uniform layout
    keep: jax.Array     # (Nk,)


def fourier_matrices(H: int, M: int):
    """Synthesis ``E`` (M x 2H+1), derivative synthesis ``Ed`` and analysis ``A`` matrices."""
    tau = 2 * np.pi * np.arange(M) / M
    E, Ed = synthesis_matrices(H, tau)
    A = E.T * (2.0 / M)
    A[0] /= 2.0
    return E, Ed, A, tau


def derivative_matrix(H: int) -> np.ndarray:
    """d/dtau on the coefficient layout [c0, c1, s1, ..., cH, sH]."""
    D = np.zeros((2 * H + 1, 2 * H + 1))
    for k in range(1, H + 1):
        D[2 * k - 1, 2 * k] = k       # c_k of the derivative = k s_k
        D[2 * k, 2 * k - 1] = -k      # s_k of the derivative = -k c_k
    return D


def lattice(qs: QuadraticSystem) -> int:
    """The harmonic lattice of the system: g = G / gcd(G, period), G the largest integer such
    that every known time function is a sum of harmonics (of omega/period) that are multiples
    of G.  When every time function is a harmonic of a base frequency omega_e (a gear mesh),
    the lattice solutions have `period` times the period of omega_e: the subharmonic a system
    asks for is kept (a period-2 system forced at omega has G = 2 and g = 1).  0 when nothing
    depends on time; 1 for an autonomous system, whose limit cycles have every harmonic.

    With g > 1 the harmonics that are multiples of g form an invariant subspace: the residual
    of a solution whose harmonics all lie on the lattice lies on it too, and the Jacobian there
    is block diagonal by residue classes {r, g - r} of the harmonics (mod g).  A branch that
    starts on the lattice stays on it; its ANM steps need only the class-0 block
    (``HarmonicBalance.build(..., stride=g)``).
    """
    if qs.phase is not None:
        return 1
    g = 0
    for t in qs.terms:
        for _, m, _ in t.trig:
            g = math.gcd(g, int(m))
    return g // math.gcd(g, int(qs.period)) if g else 0


@dataclasses.dataclass(frozen=True)
class HarmonicBalance:
    """The HBM system of a quadratic system for H harmonics and given parameter values.

    Parameters
    ----------
    qs: the quadratic system.
    H: number of harmonics.
    parameters: fixed parameter values (default: those the system was built with).
    stride: keep only the harmonics 0, g, 2g, ... <= H (g = `stride`, a divisor of
        :func:`lattice`): the class-0 block of a lattice system.  Then ``hb.H = H // g`` is the
        number of harmonics solved (the layout of ``hb``'s vectors) and ``hb.H_full = H`` the
        layout of the full vectors (:meth:`expand`, :meth:`compress`).
    auxiliary_harmonics: harmonics of the recast's auxiliaries (the unknowns that are not the
        natural system's), when more than H: the primary unknowns keep H, the auxiliaries get
        these, so that their harmonics above H, whose products with the known time functions
        and with each other fall back below H, are not lost (docs/method.md, "Auxiliaries with
        more harmonics").  Then the uniform layout (every unknown with ``H_full =
        auxiliary_harmonics``) is that of the full vectors and of the kernels' work, and
        ``hb``'s own vectors hold only the solved coefficients (:attr:`keep`).

    The strided balance is the balance of the same equations written for the base frequency
    g omega/period with H // g harmonics: its samples cover one g-th of the period
    (``tau = tau'/g``) and every tau-derivative carries the factor g.
    """

    qs: QuadraticSystem
    H: int
    ops: Operators
    M: int
    stride: int = 1
    H_full: int | None = None
    #: harmonics of the primary unknowns (those of the natural system) where the recast's
    #: auxiliaries carry more (``auxiliary_harmonics``): then H_full is the auxiliaries' and
    #: the primaries' coefficients above `harmonics` are not solved (exactly zero); else H_full
    harmonics: int | None = None
    #: the solved coefficients of the uniform layout (None: all), see Operators.keep
    keep: np.ndarray | None = dataclasses.field(default=None, compare=False, repr=False)
    #: what the layers above derive from the balance once and keep with it (the sparse
    #: Jacobian's structure: :func:`anm.sparse.pattern`), by name
    derived: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(cls, qs: QuadraticSystem, H: int,
              parameters: Mapping[str, float] | None = None,
              stride: int = 1, auxiliary_harmonics: int | None = None) -> "HarmonicBalance":
        Ha = int(auxiliary_harmonics or H)
        auxiliaries = set(qs.auxiliary_unknowns)
        if Ha <= H or not auxiliaries:
            return cls._build(qs, H, parameters, stride)
        hb = cls._build(qs, Ha, parameters, stride)
        harm = hb.harmonic
        keep = np.concatenate([i * harm.size + np.flatnonzero(harm <= (Ha if v in auxiliaries
                                                                          else H))
                               for i, v in enumerate(qs.variables)]).astype(np.int32)
        return dataclasses.replace(hb, harmonics=int(H), keep=keep,
                                   ops=hb.ops._replace(keep=jnp.asarray(keep)))

    @classmethod
    def _build(cls, qs: QuadraticSystem, H: int,
               parameters: Mapping[str, float] | None = None,
               stride: int = 1) -> "HarmonicBalance":
        import warnings

        if qs.max_forcing_harmonic > H:
            warnings.warn(f"a known time function reaches harmonic {qs.max_forcing_harmonic} "
                          f"but only H = {H} harmonics are kept: the part above H is dropped "
                          "from the balance; raise `harmonics`", stacklevel=2)
        g = int(stride)
        if g < 1 or (g > 1 and (lattice(qs) % g or H < g)):
            raise InputError(f"stride {stride} is not a divisor of the system's harmonic "
                             f"lattice {lattice(qs)} with at least one harmonic below H = {H}")
        H_full, H = H, H // g
        # products of two unknowns (times a known function of harmonic K) need M > 3H + K; a
        # pure forcing of harmonic m needs M > m + H so that it does not alias below H
        K, F = -(-qs.max_known_harmonic // g), -(-qs.max_forcing_harmonic // g)
        M = max(3 * H + K + 1, H + F + 1)
        M += M % 2
        E, Ed, A, tau = fourier_matrices(H, M)
        Ed = Ed * g
        coef = qs.coefficients(parameters)
        terms = qs.terms
        # merge terms with the same equation and factors: one weight row each
        keys = sorted({(t.equation, *t.factors) for t in terms})
        row = {k: r for r, k in enumerate(keys)}
        W = np.zeros((max(len(keys), 1), M))
        for t, c in zip(terms, coef):
            W[row[(t.equation, *t.factors)]] += c * trig_samples(t.trig, tau / g)
        if not keys:
            keys = [(0, ONE, ONE)]
        eq = np.array([k[0] for k in keys])
        P = np.zeros((qs.n, len(keys)))
        P[eq, np.arange(len(keys))] = 1.0
        diff = np.asarray(qs.derivatives, dtype=np.int64)
        jac = _jacobian_operators(qs, keys, H, tau, g)
        jac.update(_anchor_operators(qs, H))
        jac.update(_cyclic_operators(qs, H, g))
        quad = [r for r, k in enumerate(keys) if k[1] != ONE and k[2] != ONE]
        ops = Operators(E=jnp.asarray(E), Ed=jnp.asarray(Ed), A=jnp.asarray(A),
                        diff=jnp.asarray(diff, dtype=jnp.int32),
                        ia=jnp.asarray([k[1] for k in keys], dtype=jnp.int32),
                        ib=jnp.asarray([k[2] for k in keys], dtype=jnp.int32),
                        P=jnp.asarray(P), W=jnp.asarray(W),
                        quad=jnp.asarray(quad, dtype=jnp.int32),
                        keep=jnp.zeros(0, dtype=jnp.int32), **jac)
        return cls(qs=qs, H=H, ops=ops, M=M, stride=g, H_full=H_full)

    # -- the lattice ---------------------------------------------------------------------

    @property
    def harmonic(self) -> np.ndarray:
        """Harmonic (of the base frequency omega/period) of each coefficient of an unknown."""
        return slot_harmonics(self.H) * self.stride

    @functools.cached_property
    def slots(self) -> np.ndarray:
        """Positions of this balance's unknowns in the full vector of H_full harmonics."""
        w = 2 * self.H_full + 1
        pos = np.r_[0, (2 * self.harmonic[1:] - 1) + (np.arange(2 * self.H) % 2)]
        slots = np.r_[(np.arange(self.n)[:, None] * w + pos[None, :]).reshape(-1),
                      self.n * w]
        return slots if self.keep is None else slots[np.r_[self.keep, slots.size - 1]]

    @property
    def full_size(self) -> int:
        return self.n * (2 * self.H_full + 1) + 1

    @property
    def primary_harmonics(self) -> int:
        """Harmonics of the primary unknowns (H_full unless the auxiliaries carry more)."""
        return self.H_full if self.harmonics is None else self.harmonics

    @property
    def auxiliary_harmonics(self) -> int | None:
        """Harmonics of the auxiliaries where they carry more than the primaries, else None."""
        return None if self.harmonics is None else self.H_full

    def expand(self, U) -> np.ndarray:
        """A vector (or array of vectors, last axis) of this balance as a full vector of
        H_full harmonics (zeros off the lattice and where a coefficient is not solved)."""
        if self.stride == 1 and self.keep is None:
            return np.asarray(U)
        return scatter(U, self.slots, self.full_size)

    def compress(self, U) -> np.ndarray:
        """The solved entries of a full vector (the inverse of :meth:`expand` on them)."""
        U = np.asarray(U)
        return U if self.stride == 1 and self.keep is None else U[..., self.slots]

    @functools.cached_property
    def unmasked(self) -> "HarmonicBalance":
        """This balance with every coefficient of its uniform layout solved (itself when all
        are): what works on that layout (Hill's method, the monodromy matrix, the sparse
        Jacobian's pattern) takes it, with vectors of :meth:`to_uniform`."""
        if self.keep is None:
            return self
        return dataclasses.replace(self, harmonics=None, keep=None, derived={},
                                   ops=self.ops._replace(keep=jnp.zeros(0, dtype=jnp.int32)))

    def to_uniform(self, U) -> np.ndarray:
        """Vector(s) of this balance in its uniform layout (:attr:`unmasked`'s)."""
        if self.keep is None:
            return np.asarray(U)
        return scatter(U, np.r_[self.keep, self.unmasked.size - 1], self.unmasked.size)

    def from_uniform(self, U) -> np.ndarray:
        """The solved entries of uniform-layout vector(s)."""
        U = np.asarray(U)
        return U if self.keep is None else U[..., np.r_[self.keep, U.shape[-1] - 1]]

    def fourier(self):
        """(E, Ed, A, tau) of this balance: synthesis, tau-derivative synthesis, analysis and
        the sample phases tau (of the base frequency omega/period)."""
        E, Ed, A, tau = fourier_matrices(self.H, self.M)
        return E, Ed * self.stride, A, tau / self.stride

    # -- layout --------------------------------------------------------------------------

    @property
    def n(self) -> int:
        return self.qs.n

    @property
    def size(self) -> int:
        """Length of U (the solved Fourier coefficients of all unknowns, then lambda)."""
        return (self.n * (2 * self.H + 1) if self.keep is None else self.keep.size) + 1

    def index(self, var: str, coeff: str = "c0") -> int:
        """Position in U of coefficient `coeff` ("c0", "c1", "s1", ...) of unknown `var`."""
        i = self.qs.variables.index(var)
        k, r = divmod(int(coeff[1:]), self.stride)
        if r:
            raise ValueError(f"harmonic {coeff[1:]} is not on the lattice of {self.stride}")
        pos = i * (2 * self.H + 1) + (0 if k == 0 else 2 * k - 1 + (coeff[0] == "s"))
        if self.keep is None:
            return pos
        j = int(np.searchsorted(self.keep, pos))
        if j == self.keep.size or self.keep[j] != pos:
            raise ValueError(f"harmonic {coeff[1:]} of {var} is above the "
                             f"{self.primary_harmonics} harmonics of the primary unknowns")
        return j

    def pack(self, X, lam) -> np.ndarray:
        """U from the uniform-layout coefficients X (n, 2H+1) and lambda."""
        return self.from_uniform(
            np.concatenate([np.asarray(X, dtype=float).reshape(-1), [float(lam)]]))

    def unpack(self, U):
        """(X (n, 2H+1) in the uniform layout, lambda) of U."""
        U = self.to_uniform(U)
        return U[:-1].reshape(self.n, 2 * self.H + 1), U[-1]

    # -- numerics (thin wrappers over the jitted kernels) --------------------------------

    def residual(self, U) -> jax.Array:
        return residual(self.ops, jnp.asarray(U))

    def jacobian(self, U) -> jax.Array:
        return jacobian(self.ops, jnp.asarray(U))

    def quadratic(self, Ua, Ub) -> jax.Array:
        """Q(Ua, Ub); the rows replaced by anchors (if any) hold their quadratic part."""
        return quadratic(self.ops, jnp.asarray(Ua), jnp.asarray(Ub))

    def constant(self) -> jax.Array:
        """c = R(0)."""
        return self.residual(jnp.zeros(self.size))

    def linear(self, U) -> jax.Array:
        U = jnp.asarray(U)
        return self.residual(U) - self.constant() - self.quadratic(U, U)


def _jacobian_operators(qs: QuadraticSystem, keys, H: int, tau: np.ndarray,
                        stride: int = 1) -> dict:
    """Constant arrays of the analytic Jacobian (multiplication operators of known signals).

    For a signal g(tau) = a0 + sum_m a_m cos m tau + b_m sin m tau (m <= 2H), let
    alpha_p = a_|p|/2 (alpha_0 = a0) and beta_p = sign(p) b_|p|/2.  The harmonics 0..H of
    g * u, in the [c0, c1, s1, ...] layout, are  M(g) @ u  with
        (cos k, cos l): alpha_{k-l} + alpha_{k+l}     (cos k, sin l): beta_{l+k} + beta_{l-k}
        (sin k, cos l): beta_{k+l} + beta_{k-l}       (sin k, sin l): alpha_{k-l} - alpha_{k+l}
    and the k = 0 row halved.  For a derivative signal the operator is M(g) @ D.
    """
    n, nsig = qs.n, len(qs.signals)
    diff_vars = list(qs.derivatives)
    Ag, T_idx, T_sgn = _multiplication_gathers(H, len(tau))
    if stride != 1:   # d/dtau of harmonic k' of the lattice is stride * k'
        T_sgn = T_sgn.at[2:].multiply(float(stride))
    # structurally nonzero (equation, signal) pairs and the terms feeding them
    pairs_v, pairs_d = {}, {}
    for t, (e, a, b) in enumerate(keys):
        for fac, other_slot in ((a, 0), (b, 1)):
            if fac == ONE:
                continue
            if fac <= n:
                dest, group = (e, fac - 1), pairs_v
            elif fac < nsig - 1:
                dest, group = (e, diff_vars[fac - n - 1]), pairs_d
            else:
                dest, group = (e, n), pairs_v
            group.setdefault(dest, []).append((t, other_slot))

    def matrices(group):
        dests = sorted(group)
        C = np.zeros((2, len(dests), len(keys)))
        for r, d in enumerate(dests):
            for t, slot in group[d]:
                C[slot, r, t] += 1.0   # slot 0: factor a is the pair's signal, multiply by s_b
        dest = np.array(dests, dtype=np.int32).reshape(-1, 2).T
        return C, dest

    Cv, v_dest = matrices(pairs_v)
    Cd, d_dest = matrices(pairs_d)
    return dict(Ag=Ag, T_idx=T_idx, T_sgn=T_sgn, Cv=jnp.asarray(Cv), Cd=jnp.asarray(Cd),
                v_dest=jnp.asarray(v_dest, dtype=jnp.int32),
                d_dest=jnp.asarray(d_dest, dtype=jnp.int32))


def _anchor_operators(qs: QuadraticSystem, H: int) -> dict:
    anchors = qs.anchors
    size = 2 * H + 1
    z = np.array([a[0] for a in anchors], dtype=np.int32)
    B = np.array([a[2] for a in anchors], dtype=np.int32)
    kind = np.array([ANCHOR_KINDS.index(a[1]) for a in anchors], dtype=np.int32)
    partner = np.arange(len(anchors), dtype=np.int32)
    for i, a in enumerate(anchors):
        other = BY_NAME[a[1]].partner
        if other is not None:
            partner[i] = next(j for j, b in enumerate(anchors) if b[1] == other and b[2] == a[2])
    at_zero = np.zeros(size)
    at_zero[0] = 1.0
    at_zero[1::2] = 1.0
    conditions = ([(qs.phase[0] * size, qs.phase[1] * size + 2, 0.0)] if qs.phase else []) + \
        [(row * size, col * size, value) for row, col, value in qs.normalisation]
    ph_row, ph_col, ph_val = (np.array([c[k] for c in conditions], dtype=dt)
                              for k, dt in enumerate((np.int32, np.int32, float)))
    return dict(ph_row=jnp.asarray(ph_row), ph_col=jnp.asarray(ph_col),
                ph_val=jnp.asarray(ph_val),
                anc_row=jnp.asarray(z * size, dtype=jnp.int32), anc_z=jnp.asarray(z),
                anc_B=jnp.asarray(B), anc_kind=jnp.asarray(kind),
                anc_p=jnp.asarray([a[3] for a in anchors], dtype=float).reshape(-1),
                anc_partner=jnp.asarray(partner), at_zero=jnp.asarray(at_zero))


def _cyclic_operators(qs: QuadraticSystem, H: int, stride: int = 1) -> dict:
    """Index arrays of the cyclic sums' linear operator (see `Operators`)."""
    size = 2 * H + 1
    harm = slot_harmonics(H) * stride
    rows, cols, vals = [], [], []
    for y, x, N in qs.cyclic:
        j = np.flatnonzero(harm % N == 0)
        rows.append(y * size + j)
        cols.append(x * size + j)
        vals.append(np.full(j.size, -float(N)))
    cat = (lambda a, dt: jnp.asarray(np.concatenate(a) if a else np.zeros(0), dtype=dt))
    return dict(cy_row=cat(rows, jnp.int32), cy_col=cat(cols, jnp.int32),
                cy_val=cat(vals, jnp.float64))


def anchor_function(ops: Operators, B):
    """f(B) and f'(B) for every anchor (vectorised over the anchor kinds; B may have extra
    leading axes, the anchors being the last)."""
    k, p = ops.anc_kind, ops.anc_p
    # each function at its own rows (functions of a positive argument see 1 elsewhere)
    args = [jnp.where(k == i, B, 1.0) if fn.positive else B for i, fn in enumerate(REGISTRY)]
    which = [k == i for i in range(len(REGISTRY))]
    f = jnp.select(which, [fn.value(a, p) for fn, a in zip(REGISTRY, args)], 0.0)
    df = jnp.select(which, [fn.derivative(a, p) for fn, a in zip(REGISTRY, args)], 0.0)
    return f, df


def anchor_values(ops: Operators, U):
    """(z(0), B(0)) of every anchor."""
    X = uniform(ops, U)[:-1].reshape(ops.P.shape[0], -1)
    return X[ops.anc_z] @ ops.at_zero, X[ops.anc_B] @ ops.at_zero


def _with_anchor_rows(ops: Operators, R, U):
    if ops.ph_row.shape[0]:
        R = R.at[ops.ph_row].set(U[ops.ph_col] - ops.ph_val)
    if ops.anc_row.shape[0] == 0:
        return R
    z0, B0 = anchor_values(ops, U)
    f, _ = anchor_function(ops, B0)
    return R.at[ops.anc_row].set(z0 - f)


def _replaced_rows(ops: Operators, U, ncols: int):
    """The Jacobian's rows that are not harmonic balances: the phase condition's (U[ph_col])
    and the anchors' (z(0) - f(B(0))).  Returns (their indices, their values (k, ncols))."""
    idx, vals = [], []
    if ops.ph_row.shape[0]:
        idx.append(ops.ph_row)
        P = ops.ph_row.shape[0]
        vals.append(jnp.zeros((P, ncols), dtype=U.dtype).at[jnp.arange(P), ops.ph_col].set(1.0))
    A = ops.anc_row.shape[0]
    if A:
        size = ops.E.shape[1]
        _, B0 = anchor_values(ops, U)
        _, df = anchor_function(ops, B0)
        rows = jnp.zeros((A, ncols), dtype=U.dtype)
        cols = jnp.arange(size)
        rows = rows.at[jnp.arange(A)[:, None], ops.anc_z[:, None] * size + cols].add(ops.at_zero)
        rows = rows.at[jnp.arange(A)[:, None], ops.anc_B[:, None] * size + cols].add(
            -df[:, None] * ops.at_zero)
        idx.append(ops.anc_row)
        vals.append(rows)
    if not idx:
        return jnp.zeros(0, dtype=jnp.int32), jnp.zeros((0, ncols), dtype=U.dtype)
    return jnp.concatenate(idx), jnp.concatenate(vals)


@functools.lru_cache(maxsize=16)
def _multiplication_gathers(H: int, M: int):
    """Ag (samples -> gamma = [alpha_-2H..2H, beta_-2H..2H]) and the gather indices and signs
    of the multiplication operator, for values and for derivatives (see `_jacobian_operators`)."""
    L = 4 * H + 1
    tau = 2 * np.pi * np.arange(M) / M
    m = np.arange(1, 2 * H + 1)
    A2 = np.zeros((L, M))
    A2[0] = 1.0 / M
    A2[1::2] = np.cos(np.outer(m, tau)) * (2.0 / M)
    A2[2::2] = np.sin(np.outer(m, tau)) * (2.0 / M)
    G = np.zeros((2 * L, L))
    G[2 * H, 0] = 1.0
    G[2 * H + m, 2 * m - 1] = G[2 * H - m, 2 * m - 1] = 0.5          # alpha_{+-m} = a_m / 2
    G[L + 2 * H + m, 2 * m] = 0.5                                    # beta_{+-m} = +-b_m / 2
    G[L + 2 * H - m, 2 * m] = -0.5
    Ag = G @ A2
    size = 2 * H + 1
    k = slot_harmonics(H)
    is_sin = np.r_[False, np.tile([False, True], H)]
    K, Lh = k[:, None], k[None, :]
    rs, cs = is_sin[:, None], is_sin[None, :]
    al, be = 2 * H, L + 2 * H                                        # offsets of alpha, beta
    i1 = np.where(~rs & ~cs, al + K - Lh, np.where(~rs & cs, be + Lh + K,
                  np.where(rs & ~cs, be + K + Lh, al + K - Lh)))
    i2 = np.where(~rs & ~cs, al + K + Lh, np.where(~rs & cs, be + Lh - K,
                  np.where(rs & ~cs, be + K - Lh, al + K + Lh)))
    half = np.where(np.arange(size) == 0, 0.5, 1.0)[:, None]
    s1 = np.ones((size, size)) * half
    s2 = np.where(rs & cs, -1.0, 1.0) * half
    # derivative columns: (M D)[:, c_l] = -l M[:, s_l], (M D)[:, s_l] = l M[:, c_l]
    perm = np.arange(size)
    perm[1::2], perm[2::2] = np.arange(2, size, 2), np.arange(1, size, 2)
    scale = np.zeros(size)
    scale[1::2], scale[2::2] = -np.arange(1, H + 1), np.arange(1, H + 1)
    T_idx = np.stack([i1, i2, i1[:, perm], i2[:, perm]])
    T_sgn = np.stack([s1, s2, s1[:, perm] * scale, s2[:, perm] * scale])
    return jnp.asarray(Ag), jnp.asarray(T_idx, dtype=jnp.int32), jnp.asarray(T_sgn)


# -- jitted kernels ------------------------------------------------------------------------


#: From this many harmonics on, samples and coefficients are transformed by FFTs instead of
#: products with the matrices E, Ed and A (benchmarks/bench_fft.py: the FFT is 0.6-1x as fast
#: at 64 harmonics, 1.2-2x at 128, 2-11x at 400).
FFT_MIN_HARMONICS = 100


def _fft(ops: Operators) -> bool:
    return (ops.E.shape[1] - 1) // 2 >= FFT_MIN_HARMONICS       # static: a shape


def to_samples(ops: Operators, X, derivative: bool = False):
    """Samples (r, M) of the series X (r, 2H+1): X @ E.T (X @ Ed.T for d/dtau)."""
    if not _fft(ops):
        return X @ (ops.Ed if derivative else ops.E).T
    M, H = ops.E.shape[0], (ops.E.shape[1] - 1) // 2
    Z = (X[:, 1::2] - 1j * X[:, 2::2]) * (M / 2)
    if derivative:             # d/dtau: i k per harmonic, times the lattice's stride g
        Z = Z * (1j * jnp.arange(1, H + 1) * ops.Ed[0, 2])     # Ed[0, 2] = g
        Z0 = jnp.zeros_like(X[:, :1], dtype=Z.dtype)
    else:
        Z0 = X[:, :1] * M + 0j
    pad = jnp.zeros((X.shape[0], M // 2 + 1 - (H + 1)), dtype=Z.dtype)
    return jnp.fft.irfft(jnp.concatenate([Z0, Z, pad], axis=1), n=M, axis=1)


def to_coefficients(ops: Operators, r):
    """Harmonics 0..H (r, 2H+1) of samples r (r, M): r @ A.T."""
    if not _fft(ops):
        return r @ ops.A.T
    M, H = ops.E.shape[0], (ops.E.shape[1] - 1) // 2
    R = jnp.fft.rfft(r, axis=1)[:, :H + 1] * (2.0 / M)
    cs = jnp.stack([R[:, 1:].real, -R[:, 1:].imag], axis=2).reshape(r.shape[0], 2 * H)
    return jnp.concatenate([R[:, :1].real / 2, cs], axis=1)


def uniform(ops: Operators, U):
    """A vector of the solved coefficients (and lambda) in the uniform layout (zeros where a
    coefficient is not solved); the identity when all are, or when U is uniform already
    (static: shapes)."""
    full = ops.P.shape[0] * ops.E.shape[1]
    if ops.keep.shape[0] == 0 or U.shape[0] == full + 1:
        return U
    return jnp.zeros(full + 1, dtype=U.dtype).at[ops.keep].set(U[:-1]).at[-1].set(U[-1])


def solved(ops: Operators, R):
    """The solved rows (or entries) of a uniform-layout residual (the first axis)."""
    return R if ops.keep.shape[0] == 0 else R[ops.keep]


def signals(ops: Operators, U, h):
    """Signal samples (nsig, M): [h, unknowns, derivatives of differential unknowns, lambda]."""
    n = ops.P.shape[0]
    M = ops.E.shape[0]
    U = uniform(ops, U)
    X = U[:-1].reshape(n, -1)
    x = to_samples(ops, X)
    xd = to_samples(ops, X[ops.diff], derivative=True)
    one = jnp.ones((1, M))
    return jnp.concatenate([h * one, x, xd, U[-1] * one], axis=0)


def bilinear(ops: Operators, Sa, Sb):
    """B(Sa, Sb): harmonics 0..H of every equation, flattened like U[:-1]."""
    r = ops.W * Sa[ops.ia] * Sb[ops.ib]          # (T, M)
    return to_coefficients(ops, ops.P @ r).reshape(-1)      # (n, 2H+1) -> flat


@jax.jit
def residual(ops: Operators, U):
    U = uniform(ops, U)
    S = signals(ops, U, 1.0)
    R = bilinear(ops, S, S).at[ops.cy_row].add(ops.cy_val * U[ops.cy_col])
    return solved(ops, _with_anchor_rows(ops, R, U))


def term_scale(ops: Operators, U):
    """Size of the equations at U: the largest sum of |term| over an equation and an instant
    (and the anchors' |f(B(0))|).  Residual tolerances are relative to it."""
    S = signals(ops, U, 1.0)
    size = jnp.max(ops.P @ jnp.abs(ops.W * S[ops.ia] * S[ops.ib]))
    if ops.anc_row.shape[0]:
        _, B0 = anchor_values(ops, U)
        size = jnp.maximum(size, jnp.max(jnp.abs(anchor_function(ops, B0)[0])))
    return size


def relative_residual(ops: Operators, U):
    """||R(U)|| / term_scale(U) (0 where both vanish)."""
    r = jnp.linalg.norm(residual.__wrapped__(ops, U))
    return jnp.where(r == 0, 0.0, r / jnp.maximum(term_scale(ops, U), 1e-300))


@jax.jit
def quadratic(ops: Operators, Ua, Ub):
    return solved(ops, bilinear(ops, signals(ops, Ua, 0.0), signals(ops, Ub, 0.0)))


def jacobian_matrix(ops: Operators, U):
    """dR/dU (n(2H+1) x n(2H+1)+1), assembled from multiplication operators.

    For each structurally nonzero (equation e, signal s) pair, the multiplier
    g(tau) = sum over the terms of e containing s of W * (the other factor) is projected on
    harmonics 0..2H, and its (2H+1)^2 operator is gathered from those coefficients (see
    `_jacobian_operators`): O(H^2) per block instead of the O(M H^2) of differentiating
    through the samples.
    """
    U = uniform(ops, U)
    J = _assemble(ops, U, _JACOBIAN_GROUPS)
    J = J.at[ops.cy_row, ops.cy_col].add(ops.cy_val)
    rows, values = _replaced_rows(ops, U, J.shape[1])
    J = J.at[rows].set(values) if rows.shape[0] else J
    if ops.keep.shape[0] == 0:
        return J
    cols = jnp.concatenate([ops.keep, jnp.full(1, J.shape[1] - 1, ops.keep.dtype)])
    return J[ops.keep[:, None], cols[None, :]]


# (pairs, destinations, gather) of the Jacobian: the value pairs' operators, the derivative
# pairs' operators times D (see _blocks)
_JACOBIAN_GROUPS = (("Cv", "v_dest", 0), ("Cd", "d_dest", 2))


def _multipliers(ops: Operators, U, groups):
    """The coefficients gamma (P, 2(4H+1)) = [alpha_-2H..2H, beta_-2H..2H] of the multipliers
    of each pair group at U: what its multiplication-operator blocks are gathered from (see
    `_blocks`)."""
    S = signals(ops, U, 1.0)
    # contributions of each term through factor a (times s_b) and through factor b (times s_a)
    Wa, Wb = ops.W * S[ops.ib], ops.W * S[ops.ia]
    out = []
    for C, _, _ in groups:
        C = getattr(ops, C)
        if C.shape[1] == 0:
            out.append(jnp.zeros((0, ops.Ag.shape[0]), dtype=U.dtype))
            continue
        out.append(_gamma(ops, C[0] @ Wa + C[1] @ Wb))       # (P, M) multipliers
    return out


def _gamma(ops: Operators, g):
    """gamma (P, 2(4H+1)) of samples g (P, M): g @ Ag.T (by FFT from FFT_MIN_HARMONICS)."""
    if not _fft(ops):
        return g @ ops.Ag.T
    M, L = g.shape[1], ops.Ag.shape[0] // 2
    H2 = (L - 1) // 2               # 2H < M: the full FFT has them all (those above M / 2 are
    F = jnp.fft.fft(g, axis=1)[:, :H2 + 1] * (1.0 / M)     # the conjugates an rfft drops)
    a, b = F[:, 1:].real, -F[:, 1:].imag                              # a_m / 2, b_m / 2
    zero = jnp.zeros_like(a[:, :1])
    return jnp.concatenate([a[:, ::-1], F[:, :1].real, a, -b[:, ::-1], zero, b], axis=1)


def _blocks(ops: Operators, U, groups):
    """The multiplication-operator blocks (P, 2H+1, 2H+1) of each pair group at U.  A group is
    (pairs, destinations, k), named by their Operators fields: k = 0 gathers the operator of a
    value, k = 2 that of a derivative (operator times D)."""
    return [gam[:, ops.T_idx[k]] * ops.T_sgn[k] + gam[:, ops.T_idx[k + 1]] * ops.T_sgn[k + 1]
            for gam, (_, _, k) in zip(_multipliers(ops, U, groups), groups)]


def _assemble(ops: Operators, U, groups):
    """Sum of the blocks of the given pair groups (see `_blocks`) as a matrix
    (n(2H+1) x n(2H+1)+1)."""
    n = ops.P.shape[0]
    size = ops.E.shape[1]
    J4 = jnp.zeros((n, size, n + 1, size), dtype=U.dtype)
    for (_, dest, _), blocks in zip(groups, _blocks(ops, U, groups)):
        dest = getattr(ops, dest)
        if blocks.shape[0]:
            J4 = J4.at[dest[0], :, dest[1], :].add(blocks)
    return J4.reshape(n * size, (n + 1) * size)[:, : n * size + 1]


def jacobian_parts(ops: Operators, U):
    """The entries that :func:`jacobian_matrix` sums into dR/dU, before it sums them, as one
    vector: the pairs' blocks, the cyclic sums' entries and the replaced rows (phase condition,
    anchors), in that order.  :func:`jacobian_destinations` says where each goes; a sparse
    Jacobian is gathered from them (:class:`anm.sparse.Pattern`) without the dense matrix."""
    ncols = ops.P.shape[0] * ops.E.shape[1] + 1
    _, replaced = _replaced_rows(ops, U, ncols)
    return jnp.concatenate([b.reshape(-1) for b in _blocks(ops, U, _JACOBIAN_GROUPS)]
                           + [ops.cy_val.astype(U.dtype), replaced.reshape(-1)])


def jacobian_blocks(ops: Operators) -> int:
    """How many multiplication-operator blocks ((2H+1) x (2H+1) entries each) lead
    :func:`jacobian_parts`; every entry after them is on its own."""
    return sum(getattr(ops, C).shape[1] for C, _, _ in _JACOBIAN_GROUPS)


def _block_entries(ops: Operators, idx):
    """Where the entries `idx` of :func:`jacobian_parts` lie in its pair groups' blocks: per
    group, (its destinations, k, number of blocks P, mask of the entries in it, their block p,
    row r and column c); and the index where the entries after the blocks start."""
    size = ops.E.shape[1]
    out, part = [], 0
    for C, dest, k in _JACOBIAN_GROUPS:
        P = getattr(ops, C).shape[1]
        sel = (idx >= part) & (idx < part + P * size * size)
        out.append((dest, k, P, sel, *np.unravel_index(idx[sel] - part, (P, size, size))))
        part += P * size * size
    return out, part


def jacobian_destinations(ops: Operators, idx):
    """(row, column), host arrays shaped like `idx` (indices of entries of
    :func:`jacobian_parts`): where each entry goes in dR/dU (row -1 for an entry that does not
    reach the matrix: the parameter's block beyond its first column, the balances of the
    replaced rows)."""
    idx = np.asarray(idx, dtype=np.int64)
    n, size = ops.P.shape[0], ops.E.shape[1]
    ncols = n * size + 1
    rows, cols = np.full(idx.shape, -1, dtype=np.int64), np.empty(idx.shape, dtype=np.int64)
    groups, part = _block_entries(ops, idx)
    for dest, _, _, sel, p, r, c in groups:
        e, u = np.asarray(getattr(ops, dest)).reshape(2, -1)
        rows[sel], cols[sel] = e[p] * size + r, u[p] * size + c
    cy = (idx >= part) & (idx < part + ops.cy_row.shape[0])
    rows[cy] = np.asarray(ops.cy_row)[idx[cy] - part]
    cols[cy] = np.asarray(ops.cy_col)[idx[cy] - part]
    replaced = np.r_[np.asarray(ops.ph_row).ravel(), np.asarray(ops.anc_row).ravel()]
    lost = (rows >= 0) & ((cols >= ncols) | np.isin(rows, replaced))
    rest = idx >= part + ops.cy_row.shape[0]
    k, cols[rest] = np.divmod(idx[rest] - part - ops.cy_row.shape[0], ncols)
    rows[rest] = replaced[k]
    rows[lost] = -1
    return rows, cols


def jacobian_table(ops: Operators, U):
    """The numbers every entry of :func:`jacobian_parts` is made of, as one vector: the pair
    groups' multiplier coefficients (`_multipliers`, a few per harmonic), the cyclic sums'
    entries, the replaced rows and a zero.  Entry i of the parts is
    ``table[i1] * s1 + table[i2] * s2`` with (i1, s1, i2, s2) from :func:`jacobian_gathers`,
    so a sparse Jacobian is gathered from this short table, not from the (P, 2H+1, 2H+1)
    blocks."""
    ncols = ops.P.shape[0] * ops.E.shape[1] + 1
    _, replaced = _replaced_rows(ops, U, ncols)
    return jnp.concatenate([g.reshape(-1) for g in _multipliers(ops, U, _JACOBIAN_GROUPS)]
                           + [ops.cy_val.astype(U.dtype), replaced.reshape(-1),
                              jnp.zeros(1, dtype=U.dtype)])


def jacobian_gathers(ops: Operators, idx):
    """(i1, s1, i2, s2), host arrays shaped like `idx` (indices of entries of
    :func:`jacobian_parts`; its length: a zero): where in :func:`jacobian_table` each entry is
    gathered from, and with which signs (a block's entries are two of its multiplier's
    coefficients, `_blocks`; the other entries are copied)."""
    idx = np.asarray(idx, dtype=np.int64)
    size, L2 = ops.E.shape[1], ops.Ag.shape[0]
    T_idx, T_sgn = np.asarray(ops.T_idx), np.asarray(ops.T_sgn)
    i1, i2 = np.empty(idx.shape, dtype=np.int64), np.empty(idx.shape, dtype=np.int64)
    s1, s2 = np.ones(idx.shape), np.zeros(idx.shape)
    groups, part = _block_entries(ops, idx)
    table = 0                           # where the current group starts in the table
    for _, k, P, sel, p, r, c in groups:
        i1[sel], s1[sel] = table + p * L2 + T_idx[k][r, c], T_sgn[k][r, c]
        i2[sel], s2[sel] = table + p * L2 + T_idx[k + 1][r, c], T_sgn[k + 1][r, c]
        table += P * L2
    rest = idx >= part                  # the cyclic sums, replaced rows and the zero: copied
    i1[rest] = table + idx[rest] - part
    ncols = ops.P.shape[0] * size + 1
    replaced = np.asarray(ops.ph_row).size + np.asarray(ops.anc_row).size
    i2[rest] = table + ops.cy_val.shape[0] + replaced * ncols     # the table's zero (last)
    return i1, s1, i2, s2


@jax.jit
def hill_matrices(ops: Operators, U):
    """(J, B) of Hill's method at the periodic solution U.

    A perturbation exp(mu t) p(tau) of the solution turns every tau-derivative signal x_tau
    into x_tau + (period/omega) mu x, so the linearised harmonic-balance operator is
    J + mu (period/omega) B, with J = dR/dX (the relations' own mean rows, not the anchors)
    and B the derivative pairs' multiplication operators applied to values.  Algebraic
    unknowns have zero rows in B: the eigenproblem J p = -mu (period/omega) B p is generalised.
    """
    n = ops.P.shape[0]
    size = ops.E.shape[1]
    J = _assemble(ops, U, _JACOBIAN_GROUPS)[:, : n * size]
    B = _assemble(ops, U, (("Cd", "d_dest", 0),))[:, : n * size]
    A = ops.anc_row.shape[0]
    if A:
        # a transcendental auxiliary z = f(B) is, for perturbations, the algebraic relation
        # dz = f'(B(tau)) dB: its relation between rates (whose constant would be a spurious
        # neutral exponent) is replaced by that linearised definition
        X = U[:-1].reshape(n, -1)
        Bt = X[ops.anc_B] @ ops.E.T                              # (A, M) samples of B
        _, g = anchor_function(ops, Bt.T)                       # f'(B(tau)), (M, A)
        blocks = jnp.einsum("km,ma,ml->akl", ops.A, g, ops.E)   # (A, 2H+1, 2H+1)
        rows = ops.anc_z[:, None] * size + jnp.arange(size)[None, :]
        J = J.at[rows.reshape(-1)].set(0.0)
        B = B.at[rows.reshape(-1)].set(0.0)
        eye = jnp.broadcast_to(jnp.eye(size), (A, size, size))
        r3 = rows[:, :, None]
        J = J.at[r3, ops.anc_z[:, None, None] * size + jnp.arange(size)[None, None, :]].add(eye)
        J = J.at[r3, ops.anc_B[:, None, None] * size + jnp.arange(size)[None, None, :]].add(-blocks)
    return J, B


@jax.jit
def jacobian(ops: Operators, U):
    return jacobian_matrix(ops, U)


@jax.jit
def jacobian_ad(ops: Operators, U):
    """dR/dU by forward-mode differentiation (the reference for `jacobian`)."""
    return jax.jacfwd(residual.__wrapped__, argnums=1)(ops, U)
