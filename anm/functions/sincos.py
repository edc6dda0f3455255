"""sin(B) and cos(B), created together: s' = c B', c' = -s B'."""

from __future__ import annotations

import jax.numpy as jnp
import sympy as sp

from .base import ElementaryFunction


def _pair(rc, B, dB, natural, kind):
    """Both auxiliaries of the pair (one recast creates both); the symbol of `kind`."""
    d = rc.derivative_symbol
    stem = rc.stem(natural)
    names = {k: rc.fresh(f"{k}_{stem}") for k in ("sin", "cos")}
    sym = {k: sp.Symbol(v) for k, v in names.items()}
    rel = {"sin": lambda s: d(s) - sym["cos"] * dB, "cos": lambda s: d(s) + sym["sin"] * dB}
    for k in ("sin", "cos"):
        rc.new_auxiliary(names[k], getattr(sp, k)(natural), rel[k], "transcendental",
                         anchor=(k, str(B), None), exact_name=True)
        rc.remember(("fn", k, None, sp.expand(natural)), sym[k])
    return sym[kind]


class Sin(ElementaryFunction):
    name = "sin"
    sympy = sp.sin
    partner = "cos"

    def recast(self, rc, B, dB, natural, exponent=None):
        return _pair(rc, B, dB, natural, "sin")

    def value(self, B, q):
        return jnp.sin(B)

    def derivative(self, B, q):
        return jnp.cos(B)

    def remainder(self, c):
        # S' = C B'
        return c.sum(c.jB * c.shift(c.partner_series)) / c.p


class Cos(ElementaryFunction):
    name = "cos"
    sympy = sp.cos
    partner = "sin"

    def recast(self, rc, B, dB, natural, exponent=None):
        return _pair(rc, B, dB, natural, "cos")

    def value(self, B, q):
        return jnp.cos(B)

    def derivative(self, B, q):
        return -jnp.sin(B)

    def remainder(self, c):
        # C' = -S B'
        return -c.sum(c.jB * c.shift(c.partner_series)) / c.p
