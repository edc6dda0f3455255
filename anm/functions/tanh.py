"""tanh(B): z' = (1 - z^2) B', with the product auxiliary z^2."""

from __future__ import annotations

import jax.numpy as jnp
import sympy as sp

from .base import ElementaryFunction


class Tanh(ElementaryFunction):
    name = "tanh"
    sympy = sp.tanh

    def recast(self, rc, B, dB, natural, exponent=None):
        d = rc.derivative_symbol
        z = rc.new_auxiliary(f"tanh_{rc.stem(natural)}", sp.tanh(natural),
                             lambda s: sp.Integer(0), "transcendental",
                             anchor=(self.name, str(B), None))
        sq = rc.product(z, z)
        rc.set_relation(z, d(z) - dB + sq * dB)
        return z

    def value(self, B, q):
        return jnp.tanh(B)

    def derivative(self, B, q):
        t = jnp.tanh(B)
        return 1.0 - t * t

    def remainder(self, c):
        # F' = G B' with G = 1 - F^2, G_m = delta_m0 - sum_i F_i F_{m-i}
        G = (c.ks == 0) - c.conv(c.Fs, c.Fs)
        return c.sum(c.jB * c.shift(G)) / c.p
