"""exp(B): z' = z B'."""

from __future__ import annotations

import jax.numpy as jnp
import sympy as sp

from .base import ElementaryFunction


class Exp(ElementaryFunction):
    name = "exp"
    sympy = sp.exp

    def recast(self, rc, B, dB, natural, exponent=None):
        d = rc.derivative_symbol
        return rc.new_auxiliary(f"exp_{rc.stem(natural)}", sp.exp(natural),
                                lambda s: d(s) - s * dB, "transcendental",
                                anchor=(self.name, str(B), None))

    def value(self, B, q):
        return jnp.exp(B)

    def derivative(self, B, q):
        return jnp.exp(B)

    def remainder(self, c):
        # F' = F B':  p F_p = sum_j j B_j F_{p-j}
        return c.sum(c.jB * c.shift(c.Fs)) / c.p
