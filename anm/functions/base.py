"""The protocol of an elementary function of the recast (see :mod:`anm.functions`)."""

from __future__ import annotations


class ElementaryFunction:
    """z = f(B) for one unknown B, by a differential relation anchored at tau = 0.

    Rules for implementers:

    - ``name``: the anchor kind (also the prefix of the auxiliary's name).
    - ``sympy``: the sympy class matched in a natural expression (None: matched elsewhere, as
      the real power).
    - ``positive``: the argument must stay positive (its anchor evaluates f at B > 0 only).
    - ``partner``: the name of a function created together with it whose series its remainder
      reads (cos for sin and back), else None.
    - ``recast(rc, B, dB, natural, exponent) -> z``: create z (and what its relation needs)
      with the recaster's public helpers (``rc.new_auxiliary``, ``rc.inverse``,
      ``rc.product``, ``rc.set_relation``, ``rc.fresh``, ``rc.derivative_symbol``) and return
      z's symbol; the relation must be quadratic in the unknowns, the auxiliaries and dB.
    - ``value(B, q)`` and ``derivative(B, q)``: f and f' (JAX, elementwise; q the exponent of
      a real power, else unused).
    - ``remainder(c)``: the order-p coefficient of f(B(a)) less f'(B_0) B_p, from the orders
      below p, for every anchor row (JAX); `c` is a :class:`RemainderContext`.
    """

    name: str = ""
    sympy = None
    positive: bool = False
    partner: str | None = None

    def recast(self, rc, B, dB, natural, exponent=None):
        raise NotImplementedError

    def value(self, B, q):
        raise NotImplementedError

    def derivative(self, B, q):
        raise NotImplementedError

    def remainder(self, c):
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class RemainderContext:
    """What the remainders of order p are made of (arrays over the anchor rows, orders last).

    p: the order; ks: 0..N; mask: 1 for orders 1..p-1; Bs, Fs: the series of B and F = f(B)
    so far; q: the exponents (A, 1); B0: B's order 0 (1 where it is 0); and helpers:
    ``shift(X)``: X_{p-j} over j (zero outside 0..N), ``conv(X, Y)``: the Cauchy product
    (X Y)_m for every m, ``jB``: j B_j over j = 1..p-1, ``partner_series``: the partner row's F.
    """

    def __init__(self, p, ks, mask, Bs, Fs, q, B0, partner_series, order, jnp):
        self.p, self.ks, self.mask, self.Bs, self.Fs = p, ks, mask, Bs, Fs
        self.q, self.B0, self.order, self.jnp = q, B0, order, jnp
        self.partner_series = partner_series
        self.jB = ks * Bs * mask
        self._cache = {}

    def shift(self, X):
        """X_{p-j} for j = 0..N (X's orders last)."""
        jnp = self.jnp
        return X[:, jnp.clip(self.p - self.ks, 0, self.order)]

    def conv(self, X, Y):
        """(X Y)_m = sum_{i<=m} X_i Y_{m-i} for m = 0..N."""
        jnp, ks, order = self.jnp, self.ks, self.order
        return jnp.einsum("ai,aim->am", X, Y[:, jnp.clip(ks[None, :] - ks[:, None], 0, order)]
                          * (ks[None, :] >= ks[:, None]))

    def sum(self, X):
        """sum over the orders (keeping the axis)."""
        return self.jnp.sum(X, 1, keepdims=True)
