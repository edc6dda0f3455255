"""The elementary functions of the recast (anm.functions): each registered function's
quadratic relations hold on its explicit definitions, its ANM Taylor remainder gives the Taylor
coefficients of f(B(a)) that sympy computes, and a system with atan (the function added as one
file) matches periodic shooting of its natural equations."""

import jax.numpy as jnp
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

import anm
from anm.functions import BY_NAME, KINDS, REGISTRY
from anm.functions.base import RemainderContext
from anm.recast import Recaster
from anm.stability import check_stability

from reference import shooting as S

ARGS = {"exp": "x", "log": "2 + x", "sin": "x", "cos": "x", "tanh": "x", "pow": "(2 + x)**1.3",
        "atan": "x"}


def _recast(kind):
    """The auxiliaries of f(x) for the registered function `kind`."""
    x = sp.Symbol("x")
    expr = {"pow": (2 + x) ** sp.Float(1.3)}.get(kind) or getattr(sp, kind)(sp.sympify(
        ARGS[kind], locals={"x": x}))
    rc = Recaster(unknowns={x, sp.Symbol("x'")}, known=set(), taken={"x"},
                  error=lambda m: ValueError(m))
    z = rc.recast(expr)
    return x, rc, z, expr


def test_every_function_is_registered_once_with_its_own_kind():
    assert len(set(KINDS)) == len(KINDS) == len(REGISTRY)
    assert {"exp", "log", "sin", "cos", "tanh", "pow", "atan"} <= set(KINDS)
    for f in REGISTRY:
        assert f.partner is None or BY_NAME[f.partner].partner == f.name


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=15, deadline=None)
@given(c=st.lists(st.floats(-0.4, 0.4), min_size=5, max_size=5), tau=st.floats(0, 6.3))
def test_relations_hold_on_the_definitions(kind, c, tau):
    # x(tau) a random trigonometric polynomial; every auxiliary replaced by its explicit
    # definition and every rate z' by d/dtau of it: each relation vanishes
    x, rc, z, expr = _recast(kind)
    t = sp.Symbol("tau")
    xt = c[0] + c[1] * sp.cos(t) + c[2] * sp.sin(t) + c[3] * sp.cos(2 * t) + c[4] * sp.sin(2 * t)
    defs = {sp.Symbol(a.name): a.definition.subs(x, xt) for a in rc.aux}
    subs = {x: xt, **defs}
    for s_, d in list(subs.items()):
        subs[sp.Symbol(str(s_) + "'")] = sp.diff(d, t)
    assert any(sp.Symbol(a.name) == z for a in rc.aux)
    assert any(a.anchor is not None and a.anchor[0] == kind for a in rc.aux)
    for a in rc.aux:
        rel = a.relation.xreplace(subs)
        val = complex(rel.subs(t, tau).evalf())
        scale = 1.0 + max(abs(complex(v.subs(t, tau).evalf())) for v in subs.values())
        assert abs(val) < 1e-10 * scale, (a.name, a.relation)
        assert sp.Poly(sp.expand(a.relation), *a.relation.free_symbols).total_degree() <= 2


@pytest.mark.parametrize("kind", KINDS)
def test_the_remainder_gives_the_taylor_coefficients(kind):
    # F(a) = f(B(a)) for a random polynomial B(a): the recursion F_p = f'(B0) B_p + remainder
    # against sympy's Taylor series
    order = 7
    rng = np.random.default_rng(KINDS.index(kind))
    B = rng.normal(size=order + 1) * 0.3
    B[0] = 1.3 if BY_NAME[kind].positive else 0.4
    a = sp.Symbol("a")
    Ba = sum(sp.Float(b) * a ** k for k, b in enumerate(B))
    q = 1.3
    f = (lambda u: u ** sp.Float(q)) if kind == "pow" else getattr(sp, kind)
    ref = sp.series(f(Ba), a, 0, order + 1).removeO()
    ref = np.array([float(ref.coeff(a, k)) for k in range(order + 1)])
    fn = BY_NAME[kind]
    partner = BY_NAME[fn.partner] if fn.partner else None
    ks = jnp.arange(order + 1)
    Bs = jnp.zeros((1, order + 1)).at[0, 0].set(B[0]).at[0, 1].set(B[1])
    F0 = fn.value(jnp.asarray(B[:1]), q)
    dF0 = fn.derivative(jnp.asarray(B[:1]), q)
    Fs = jnp.zeros((1, order + 1)).at[0, 0].set(F0[0]).at[0, 1].set(dF0[0] * B[1])
    if partner is not None:
        P0, dP0 = partner.value(jnp.asarray(B[:1]), q), partner.derivative(jnp.asarray(B[:1]), q)
        Ps = jnp.zeros((1, order + 1)).at[0, 0].set(P0[0]).at[0, 1].set(dP0[0] * B[1])
    for p in range(2, order + 1):
        mask = ((ks >= 1) & (ks <= p - 1)).astype(float)
        B0 = jnp.where(Bs[:, :1] == 0, 1.0, Bs[:, :1])
        c = RemainderContext(p, ks, mask, Bs, Fs, jnp.full((1, 1), q), B0,
                             Ps if partner is not None else Fs, order, jnp)
        rem = fn.remainder(c)[0, 0]
        if partner is not None:
            cp = RemainderContext(p, ks, mask, Bs, Ps, jnp.full((1, 1), q), B0, Fs, order, jnp)
            Ps = Ps.at[0, p].set(dP0[0] * B[p] + partner.remainder(cp)[0, 0])
        Bs = Bs.at[0, p].set(B[p])
        Fs = Fs.at[0, p].set(dF0[0] * B[p] + rem)
    np.testing.assert_allclose(np.asarray(Fs[0]), ref, rtol=1e-11, atol=1e-13)


def test_atan_system_matches_shooting():
    # a forced oscillator with an arctangent restoring force, recast by the function file
    # alone, against periodic shooting of its natural equations (scipy DOP853); the middle,
    # unstable solution at omega = 1.2 needs about 40 harmonics for 1e-6 (4.8e-5 at H = 20,
    # 1.3e-6 at 30: the truncation, not the recast)
    s = anm.System(name="atan", parameters={"zeta": 0.05, "F": 0.15, "omega": 0.5},
                   equations={"x": "x'' = -2*zeta*x' - 0.3*x - atan(2*x) + F*cos(omega*t)"},
                   harmonics=40, continuation={"parameter": "omega", "start": 0.5, "end": 2.0})
    b = anm.continuation(s)
    assert b.status == "end"
    assert any(v.startswith("aux_atan") for v in b.variables)

    def f(x, v):
        return -0.1 * v - 0.3 * x - np.arctan(2 * x)

    counts = []
    for w in (0.7, 1.2, 1.8):
        pts = b.at(w)
        counts.append(len(pts))
        for U in pts:                # every coexisting solution, stable or not
            X, V = b.coefficients("x", U), b.coefficients("x_dot", U)

            def rhs(t, y, w=w):
                return [y[1], f(y[0], y[1]) + 0.15 * np.cos(w * t)]

            y0, _ = S.periodic_orbit(rhs, np.array([X[0] + X[1::2].sum(),
                                                    V[0] + V[1::2].sum()]), 2 * np.pi / w)
            _, Y = S.orbit_samples(rhs, y0, 2 * np.pi / w, 64)
            xt = anm.branch.synthesize(X, 2 * np.pi * np.arange(64) / 64)
            assert np.max(np.abs(xt - Y[:, 0])) < 1e-6
    assert counts == [1, 3, 1] and len(b.folds()) == 2     # the softening spring's fold pair
    # stability of the recast's differential auxiliary (Hill's method) against the monodromy
    k = len(b) // 2
    chk = check_stability(b, k)
    assert chk["difference"] < 1e-5


# -- the constants of the smoothed forms in their ranges (issue 22) ---------------------------

@pytest.mark.parametrize("call, what", [
    ("deadzone(x, 1, 0)", "eta"), ("deadzone(x, 1, -0.1)", "eta"),
    ("deadzone(x, -1, 0.1)", "half_gap"), ("deadzone(x, 0, 0.1)", "half_gap"),
    ("deadzone(x, 1, 1e-200)", "eta"), ("deadzone(x, h, e)", "eta"),
    ("deadzone(x, -h, 0.1)", "half_gap"), ("smooth_abs(x, 0)", "eta"),
    ("smooth_abs(x, -e)", "eta"), ("smooth_sign(x, 0)", "eta"), ("smooth_max(x, 1, 0)", "eta"),
    ("smooth_min(x, 1, -0.5)", "eta"), ("smooth_abs(x, 1e200)", "eta"),
])
def test_smoothed_forms_refuse_constants_out_of_range(call, what):
    """eta = 0 is the non-smooth form itself, a negative eta or half gap a sign slip: refused,
    naming the equation and the allowed range (the parameters' values count: e = 0 here)."""
    s = anm.System(name="r", parameters={"omega": 1.0, "h": 0.5, "e": 0.0},
                   equations={"x": f"x' = -x + {call} + cos(omega*t)"},
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    with pytest.raises(anm.InputError) as exc:
        anm.build(s)
    msg = str(exc.value)
    assert "equation 'x'" in msg and f"the {what} of" in msg and "must be positive" in msg, msg
    if what == "eta":
        assert "from 1e-150 to 1e150" in msg, msg


@pytest.mark.parametrize("call", ["deadzone(x, 1, 0.1)", "deadzone(x, h, e)",
                                  "smooth_abs(x, 1e-100)", "smooth_max(x, 0, h*e)"])
def test_smoothed_forms_accept_positive_constants(call):
    s = anm.System(name="r", parameters={"omega": 1.0, "h": 0.5, "e": 0.05},
                   equations={"x": f"x' = -x + {call} + cos(omega*t)"},
                   continuation={"parameter": "omega", "start": 0.5, "end": 1.5})
    assert anm.build(s).auxiliaries
