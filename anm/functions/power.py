"""B**q for a real q (no exact root): z' = q z w B' with w = 1/B and the product z w."""

from __future__ import annotations

import sympy as sp

from .base import ElementaryFunction


class Power(ElementaryFunction):
    name = "pow"
    sympy = None            # a Pow with a real exponent: matched by the recast itself
    positive = True

    def recast(self, rc, B, dB, natural, exponent=None):
        d = rc.derivative_symbol
        w = rc.inverse(B, rc.definition(B))
        z = rc.new_auxiliary(f"pow_{rc.stem(natural)}", natural ** exponent,
                             lambda s: sp.Integer(0), "transcendental",
                             anchor=(self.name, str(B), exponent))
        q = rc.product(z, w)
        rc.set_relation(z, d(z) - exponent * q * dB)
        return z

    def value(self, B, q):
        return B ** q

    def derivative(self, B, q):
        return q * B ** (q - 1.0)

    def remainder(self, c):
        # B F' = q F B':  p B_0 F_p = sum_j (q j - (p - j)) B_j F_{p-j} (j < p) + q p B_p F_0
        return c.sum((c.q * c.ks - (c.p - c.ks)) * c.Bs * c.mask * c.shift(c.Fs)) / (c.p * c.B0)
