"""Start points: the guesses of the unknowns that the equations define follow from the given
ones, and an autonomous start that reaches an equilibrium is refused."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import anm
from anm.errors import ConvergenceError
from anm.problem import PeriodicProblem, derive_guesses
from anm.system import System

VDP = """\
name: vdp_quadratic
parameters: {mu: 0.5, omega: 1.0}
autonomous: true
recast: false
equations:
  x: "x' = v"
  v: "v' = mu*v - mu*w - x"
  r: "0 = r - x*x"
  w: "0 = w - r*v"
harmonics: 14
initial_guess: {x: {c1: 2.0}}
continuation: {parameter: mu, start: 0.5, end: 0.6, max_steps: 3}
"""


def vdp_period(mu):
    """The limit cycle's period by time integration (upward zero crossings of x after the
    transient)."""
    sol = solve_ivp(lambda t, y: [y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]], (0, 400),
                    [2.0, 0.0], rtol=1e-12, atol=1e-12, dense_output=True,
                    events=lambda t, y: y[0], max_step=0.5)
    up = [t for t, y in zip(sol.t_events[0], sol.y_events[0]) if y[1] > 0]
    return float(np.mean(np.diff(up[-20:])))


def test_quadratic_van_der_pol_from_x_alone_finds_the_limit_cycle(tmp_path):
    p = tmp_path / "vdp.yaml"
    p.write_text(VDP)
    b = anm.continuation(System.from_yaml(p))
    period = 2 * np.pi / b.omega[0]
    assert period == pytest.approx(6.3806758, abs=2e-7)
    assert period == pytest.approx(vdp_period(0.5), abs=1e-7)
    assert np.max(np.abs(b.coefficients("x")[:, 1:])) > 1.9        # an oscillation


def test_guesses_of_defined_unknowns_follow_from_the_given_ones():
    system = System.from_yaml_text(VDP.replace("{x: {c1: 2.0}}", "{x: {c1: 1.5, s2: 0.3}}"))
    problem = PeriodicProblem.from_system(system, "mu")
    hb = problem.hb
    U = problem.initial_vector(0.5)
    # independent: the same on a fine grid, from the guess of x written out
    t = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    omega = system.parameters["omega"]
    x = 1.5 * np.cos(t) + 0.3 * np.sin(2 * t)
    v = omega * (-1.5 * np.sin(t) + 0.6 * np.cos(2 * t))          # x' = v, d/dt = omega d/dtau
    w_ = 2 * hb.H + 1

    def coeffs(sig):
        c = np.fft.rfft(sig) / len(sig)
        out = np.zeros(w_)
        out[0] = c[0].real
        out[1::2] = 2 * c[1:hb.H + 1].real
        out[2::2] = -2 * c[1:hb.H + 1].imag
        return out

    for name, sig in (("v", v), ("r", x * x), ("w", x * x * v)):
        i = hb.qs.variables.index(name)
        assert np.allclose(U[i * w_:(i + 1) * w_], coeffs(sig), atol=1e-13), name
    # nothing is filled that the equations do not define
    U2 = np.zeros(hb.size)
    assert derive_guesses(hb, U2, set()) == []


def test_an_autonomous_start_at_an_equilibrium_is_refused(tmp_path):
    p = tmp_path / "small.yaml"
    p.write_text(VDP.replace("{x: {c1: 2.0}}", "{x: {c1: 0.2}}"))
    with pytest.raises(ConvergenceError, match="equilibrium") as exc:
        anm.continuation(System.from_yaml(p))
    assert str(p) in str(exc.value) and "initial_guess" in str(exc.value)
