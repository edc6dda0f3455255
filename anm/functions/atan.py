"""atan(B): z' = w B' with w = 1/(1 + B^2) (an inverse of the linear auxiliary 1 + B*B)."""

from __future__ import annotations

import jax.numpy as jnp
import sympy as sp

from .base import ElementaryFunction


class Atan(ElementaryFunction):
    name = "atan"
    sympy = sp.atan

    def recast(self, rc, B, dB, natural, exponent=None):
        d = rc.derivative_symbol
        w = rc.inverse(1 + B * B, 1 + rc.definition(B) ** 2)
        return rc.new_auxiliary(f"atan_{rc.stem(natural)}", sp.atan(natural),
                                lambda s: d(s) - w * dB, "transcendental",
                                anchor=(self.name, str(B), None))

    def value(self, B, q):
        return jnp.arctan(B)

    def derivative(self, B, q):
        return 1.0 / (1.0 + B * B)

    def remainder(self, c):
        # (1 + B^2) F' = B':  p G_0 F_p = p B_p - sum_{j<p} j F_j G_{p-j}, G = 1 + B^2
        G = (c.ks == 0) + c.conv(c.Bs, c.Bs)
        jF = c.ks * c.Fs * c.mask
        return -c.sum(jF * c.shift(G)) / (c.p * G[:, :1])
