"""Harmonic balance of a quadratic system, in JAX (float64).

Layout of the unknown vector ``U`` (size ``n*(2H+1) + 1``)::

    U = [X[0, :], X[1, :], ..., X[n-1, :], lambda]
    X[i, :] = [c0, c1, s1, c2, s2, ..., cH, sH]   (unknown i = c0 + sum ck cos k tau + sk sin k tau)

with ``tau = omega t / period``.  The residual is the Fourier projection (harmonics 0..H) of each
equation's time-domain residual, evaluated on ``M >= 3H + K + 1`` equally spaced samples, where K is
the highest harmonic of the known time functions multiplying unknowns.  With that many samples the
projection of every product of two truncated series (times a known function) is *exact* up to
harmonic H -- the quadratic HBM system is exactly quadratic, so the ANM recurrences are exact.

All work is done by one bilinear map on signal samples,
``B(Sa, Sb)[e] = P_H( sum_{terms of e} w(tau) Sa[a](tau) Sb[b](tau) )``, where the signal matrix
``S(U, h)`` stacks ``h`` (the constant signal), the unknowns, the derivatives of the differential
unknowns and lambda.  Then::

    R(U)      = B(S(U, 1), S(U, 1))       (residual)
    Q(Ua, Ub) = B(S(Ua, 0), S(Ub, 0))     (bilinear part)
    c         = B(S(0, 1), S(0, 1))       (constant part);  L(U) = R(U) - c - Q(U, U)

The Jacobian is assembled densely by forward-mode differentiation of R (``jax.jacfwd``).

The jitted functions take an :class:`Operators` pytree of arrays, so they are compiled once per
array *shape* (system size, H, number of terms) and reused across systems and parameter values.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InputError
from .quadratic import ONE, QuadraticSystem, trig_samples

jax.config.update("jax_enable_x64", True)

#: Largest HBM system (number of unknowns) assembled densely.
MAX_DENSE_SIZE = 12000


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


def fourier_matrices(H: int, M: int):
    """Synthesis ``E`` (M x 2H+1), derivative synthesis ``Ed`` and analysis ``A`` matrices."""
    tau = 2 * np.pi * np.arange(M) / M
    k = np.arange(1, H + 1)
    E = np.zeros((M, 2 * H + 1))
    E[:, 0] = 1.0
    E[:, 1::2] = np.cos(np.outer(tau, k))
    E[:, 2::2] = np.sin(np.outer(tau, k))
    Ed = np.zeros_like(E)
    Ed[:, 1::2] = np.sin(np.outer(tau, k)) * (-k)
    Ed[:, 2::2] = np.cos(np.outer(tau, k)) * k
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


@dataclasses.dataclass(frozen=True)
class HarmonicBalance:
    """The HBM system of a quadratic system for H harmonics and given parameter values.

    Parameters
    ----------
    qs: the quadratic system.
    H: number of harmonics.
    parameters: fixed parameter values (default: those the system was built with).
    """

    qs: QuadraticSystem
    H: int
    ops: Operators
    M: int

    @classmethod
    def build(cls, qs: QuadraticSystem, H: int,
              parameters: Mapping[str, float] | None = None) -> "HarmonicBalance":
        import warnings

        if qs.max_forcing_harmonic > H:
            warnings.warn(f"a known time function reaches harmonic {qs.max_forcing_harmonic} "
                          f"but only H = {H} harmonics are kept: its higher harmonics are "
                          "truncated; raise `harmonics`", stacklevel=2)
        size = qs.n * (2 * H + 1) + 1
        if size > MAX_DENSE_SIZE:
            raise InputError(f"{qs.n} unknowns with H = {H} harmonics make {size} HBM unknowns, "
                             f"more than the dense solver's limit of {MAX_DENSE_SIZE}: lower "
                             "`harmonics`")
        M = 3 * H + qs.max_known_harmonic + 1
        M += M % 2
        E, Ed, A, tau = fourier_matrices(H, M)
        coef = qs.coefficients(parameters)
        terms = qs.terms
        # merge terms with the same equation and factors: one weight row each
        keys = sorted({(t.equation, *t.factors) for t in terms})
        row = {k: r for r, k in enumerate(keys)}
        W = np.zeros((max(len(keys), 1), M))
        for t, c in zip(terms, coef):
            W[row[(t.equation, *t.factors)]] += c * trig_samples(t.trig, tau)
        if not keys:
            keys = [(0, ONE, ONE)]
        eq = np.array([k[0] for k in keys])
        P = np.zeros((qs.n, len(keys)))
        P[eq, np.arange(len(keys))] = 1.0
        diff = np.flatnonzero(qs.differential)
        ops = Operators(E=jnp.asarray(E), Ed=jnp.asarray(Ed), A=jnp.asarray(A),
                        diff=jnp.asarray(diff, dtype=jnp.int32),
                        ia=jnp.asarray([k[1] for k in keys], dtype=jnp.int32),
                        ib=jnp.asarray([k[2] for k in keys], dtype=jnp.int32),
                        P=jnp.asarray(P), W=jnp.asarray(W))
        return cls(qs=qs, H=H, ops=ops, M=M)

    # -- layout --------------------------------------------------------------------------

    @property
    def n(self) -> int:
        return self.qs.n

    @property
    def size(self) -> int:
        """Length of U (Fourier coefficients of all unknowns, then lambda)."""
        return self.n * (2 * self.H + 1) + 1

    def index(self, var: str, coeff: str = "c0") -> int:
        """Position in U of coefficient `coeff` ("c0", "c1", "s1", ...) of unknown `var`."""
        i = self.qs.variables.index(var)
        k = int(coeff[1:])
        pos = 0 if k == 0 else 2 * k - 1 + (coeff[0] == "s")
        return i * (2 * self.H + 1) + pos

    def pack(self, X, lam) -> np.ndarray:
        return np.concatenate([np.asarray(X, dtype=float).reshape(-1), [float(lam)]])

    def unpack(self, U):
        U = np.asarray(U)
        return U[:-1].reshape(self.n, 2 * self.H + 1), U[-1]

    # -- numerics (thin wrappers over the jitted kernels) --------------------------------

    def residual(self, U) -> jax.Array:
        return residual(self.ops, jnp.asarray(U))

    def jacobian(self, U) -> jax.Array:
        return jacobian(self.ops, jnp.asarray(U))

    def quadratic(self, Ua, Ub) -> jax.Array:
        return quadratic(self.ops, jnp.asarray(Ua), jnp.asarray(Ub))

    def constant(self) -> jax.Array:
        """c = R(0)."""
        return self.residual(jnp.zeros(self.size))

    def linear(self, U) -> jax.Array:
        U = jnp.asarray(U)
        return self.residual(U) - self.constant() - self.quadratic(U, U)


# -- jitted kernels ------------------------------------------------------------------------


def signals(ops: Operators, U, h):
    """Signal samples (nsig, M): [h, unknowns, derivatives of differential unknowns, lambda]."""
    n = ops.P.shape[0]
    M = ops.E.shape[0]
    X = U[:-1].reshape(n, -1)
    x = X @ ops.E.T
    xd = X[ops.diff] @ ops.Ed.T
    one = jnp.ones((1, M))
    return jnp.concatenate([h * one, x, xd, U[-1] * one], axis=0)


def bilinear(ops: Operators, Sa, Sb):
    """B(Sa, Sb): harmonics 0..H of every equation, flattened like U[:-1]."""
    r = ops.W * Sa[ops.ia] * Sb[ops.ib]          # (T, M)
    return (ops.P @ r @ ops.A.T).reshape(-1)      # (n, 2H+1) -> flat


@jax.jit
def residual(ops: Operators, U):
    S = signals(ops, U, 1.0)
    return bilinear(ops, S, S)


@jax.jit
def quadratic(ops: Operators, Ua, Ub):
    return bilinear(ops, signals(ops, Ua, 0.0), signals(ops, Ub, 0.0))


@jax.jit
def jacobian(ops: Operators, U):
    return jax.jacfwd(residual.__wrapped__, argnums=1)(ops, U)
