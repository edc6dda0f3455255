"""Autonomous systems: limit cycles with omega an unknown and a phase condition."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import anm
from anm import InputError


def vdp(**kw):
    return anm.System(name="vdp", parameters={"mu": 0.2, "omega": 1.0}, autonomous=True,
                      equations={"x": "x'' = mu*(1 - x**2)*x' - x"}, harmonics=50,
                      initial_guess={"x": {"c1": 2.0}},
                      continuation={"parameter": "mu", "start": 0.2, "end": 2.0}, **kw)


def limit_cycle(mu):
    """Independent: integrate past the transient, then period and peak from the maxima of x."""
    f = lambda t, y: [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]]  # noqa: E731
    y = solve_ivp(f, (0, 300), [2.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    ev = lambda t, y: y[1]  # noqa: E731
    ev.direction = -1.0
    sol = solve_ivp(f, (0, 60), y, method="DOP853", rtol=1e-12, atol=1e-12, events=ev)
    t = sol.t_events[0]
    return t[-1] - t[-2], sol.y_events[0][-1][0]


@pytest.fixture(scope="module")
def branch():
    return anm.continuation(vdp())


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_van_der_pol_limit_cycle_matches_integration(branch, mu):
    U = branch.at(mu)[0] if mu < 2.0 else branch.points[-1]
    T_ref, peak_ref = limit_cycle(mu)
    omega = branch.coefficients("omega", U)[0]
    assert 2 * np.pi / omega == pytest.approx(T_ref, rel=1e-7)
    assert float(branch.amplitude("x", U=U[None])[0]) == pytest.approx(peak_ref, rel=1e-6)
    # the phase condition holds and omega is constant
    assert abs(branch.coefficients("x", U)[2]) < 1e-10
    assert np.max(np.abs(branch.coefficients("omega", U)[1:])) < 1e-12


def test_limit_cycle_is_stable_with_the_trivial_multiplier(branch):
    assert branch.stable.all()
    for m in branch.multipliers:
        assert np.min(np.abs(m - 1)) < 1e-6          # the phase direction
    # the other multiplier: exp(integral of the divergence mu (1 - x^2)) over a period
    U = branch.points[2]
    X = branch.coefficients("x", U)
    omega = branch.coefficients("omega", U)[0]
    tau = 2 * np.pi * np.arange(4096) / 4096
    x = anm.branch.synthesize(X, tau)
    mu = U[-1]
    expected = np.exp(np.mean(mu * (1 - x**2)) * 2 * np.pi / omega)
    other = branch.multipliers[2][np.argmax(np.abs(branch.multipliers[2] - 1))]
    assert abs(other) == pytest.approx(expected, rel=1e-6)


def test_autonomous_errors():
    with pytest.raises(InputError, match="first guess of its frequency"):
        anm.System(name="a", parameters={"mu": 1.0}, autonomous=True,
                   equations={"x": "x'' = -x"}, continuation={"parameter": "mu", "start": 1, "end": 2})
    with pytest.raises(InputError, match="omega is an unknown"):
        vdp().replace(continuation={"parameter": "omega", "start": 1.0, "end": 2.0})
    s = anm.System(name="a", parameters={"mu": 1.0, "omega": 1.0}, autonomous=True,
                   equations={"x": "x'' = -x + cos(omega*t)"},
                   continuation={"parameter": "mu", "start": 1, "end": 2})
    with pytest.raises(InputError, match="cannot contain time functions"):
        anm.build(s)


def test_backbone_of_the_conservative_duffing_matches_the_elliptic_integral():
    from scipy.special import ellipk

    g, w0 = 0.5, 1.05
    s = anm.System(name="bb", parameters={"gamma": g, "eps": 0.0, "omega": w0}, free="eps",
                   equations={"x": "x'' = -x - gamma*x**3 - eps*x'"}, harmonics=15,
                   initial_guess={"x": {"c1": np.sqrt(4 / 3 * (w0**2 - 1) / g)}},
                   continuation={"parameter": "omega", "start": w0, "end": 2.0})
    b = anm.continuation(s)
    assert b.status == "end"
    A, w = b.amplitude("x"), b.param
    m = g * A**2 / (2 * (1 + g * A**2))
    exact = np.pi * np.sqrt(1 + g * A**2) / (2 * ellipk(m))      # x'' + x + g x^3 = 0, max x = A
    np.testing.assert_allclose(w, exact, rtol=1e-8)
    assert np.max(np.abs(b.coefficients("eps")[:, 0])) < 1e-12   # the unfolding stays zero
    with pytest.raises(InputError, match="free"):
        s.replace(continuation={"parameter": "eps", "start": 0.0, "end": 1.0})


def test_van_der_pol_period_converges_in_H():
    T_ref, _ = limit_cycle(1.0)
    errs = []
    for H in (5, 10, 20, 30):
        b = anm.continuation(vdp(), harmonics=H, end=1.0)
        errs.append(abs(2 * np.pi / b.coefficients("omega")[-1, 0] - T_ref) / T_ref)
    assert errs[0] > errs[1] > errs[2] and errs[3] < 1e-7, errs
