"""log(B): z' = w B' with w = 1/B."""

from __future__ import annotations

import jax.numpy as jnp
import sympy as sp

from .base import ElementaryFunction


class Log(ElementaryFunction):
    name = "log"
    sympy = sp.log
    positive = True

    def recast(self, rc, B, dB, natural, exponent=None):
        d = rc.derivative_symbol
        w = rc.inverse(B, rc.definition(B))
        return rc.new_auxiliary(f"log_{rc.stem(natural)}", sp.log(natural),
                                lambda s: d(s) - w * dB, "transcendental",
                                anchor=(self.name, str(B), None))

    def value(self, B, q):
        return jnp.log(B)

    def derivative(self, B, q):
        return 1.0 / B

    def remainder(self, c):
        # B F' = B':  p B_0 F_p = p B_p - sum_{j<p} (p - j) B_j F_{p-j}
        return -c.sum((c.p - c.ks) * c.Bs * c.mask * c.shift(c.Fs)) / (c.p * c.B0)
