"""The forced van der Pol's 1:1 resonance in the shooting reference (tests/reference/shooting.py)
against checks that share none of its pieces: the physical-time monodromy (periodic_orbit,
monodromy with vdp_jac), and the fold and det M = 1 curves through it, each solved at a fixed F
with first-order phase-time flows only (det M from Liouville's integral of the trace)."""

import math

import numpy as np
import pytest

from reference import shooting as S

MU = 0.2


@pytest.fixture(scope="module")
def bt():
    return S.vdp_double_one(MU, 0.95, 0.19)        # default orbit guess: periodic_orbit from HB1


def test_vdp_jacobian_is_the_derivative_of_the_field():
    rhs, jac = S.vdp_rhs(MU, 0.3, 0.9), S.vdp_jac(MU, 0.3, 0.9)
    for t, y in ((0.0, (1.3, -0.4)), (2.1, (-0.7, 1.9))):
        np.testing.assert_allclose(jac(t, y), S.fd_jacobian(rhs, t, y), atol=1e-9)


def test_both_multipliers_are_one_in_physical_time(bt):
    om, F, y0 = bt["omega"], bt["F"], bt["y0"]
    T = 2 * math.pi / om
    yT, M = S.monodromy(S.vdp_rhs(MU, F, om), y0, T, jac=S.vdp_jac(MU, F, om))
    assert np.linalg.norm(yT - y0) < 1e-10                      # a T-periodic orbit
    assert abs(np.trace(M) - 2) < 1e-10
    assert abs(np.linalg.det(M - np.eye(2))) < 1e-10
    assert not np.allclose(M, np.eye(2), atol=1e-3)              # a Jordan block, not M = I
    # the multipliers: a double root, split by ~sqrt(integration error)
    assert np.all(np.abs(np.linalg.eigvals(M) - 1) < 1e-6)
    assert np.all(np.abs(bt["multipliers"] - 1) < 1e-6)


def _on_curve(F, bt, condition):
    """(omega, M) of the T-periodic orbit at forcing F near the resonance where
    condition(flow) = 0: unknowns (u0, w0, omega), first-order flow, FD Jacobian."""
    om0, y0 = bt["omega"], bt["y0"]

    def fun(X):
        fl = S.vdp_tau_flow(MU, F, X[2], X[:2])
        return np.array([fl["yT"][0] - X[0], fl["yT"][1] - X[1], condition(fl)]), np.empty((0, 3))

    X = S.newton_system(fun, [y0[0], y0[1] / om0, om0], 0, 1e-13, name="curve")[0]
    return X[2], S.vdp_tau_flow(MU, F, X[2], X[:2])["Phi"]


@pytest.mark.parametrize("curve", ["fold", "det_one"])
def test_the_curves_through_the_resonance_change_type_there(bt, curve):
    condition = {"fold": lambda fl: np.linalg.det(fl["Phi"] - np.eye(2)),   # a multiplier 1
                 "det_one": lambda fl: fl["log_det"]}[curve]                 # |product| = 1
    d = 1e-4
    side, oms = {}, []
    for s in (-1, 1):
        om, M = _on_curve(bt["F"] * (1 + s * d), bt, condition)
        oms.append(om)
        side[s] = (np.trace(M) - 2, np.linalg.eigvals(M))
    # the curve passes through (omega_bt, F_bt): the midpoint's omega to O(d^2) (measured 8e-5
    # of the two points' distance)
    assert 0 < abs(oms[1] - oms[0]) < 10 * d
    assert abs((oms[0] + oms[1]) / 2 - bt["omega"]) < 1e-3 * abs(oms[1] - oms[0])
    # tr M - 2 (on the fold: the second multiplier minus 1) crosses zero linearly at F_bt: the
    # two sides cancel to O(d^2) (measured 9e-5 of their difference), so the zero lies within
    # 1e-3 d = 1e-7 (relative) of F_bt
    lo, hi = side[-1][0], side[1][0]
    assert lo * hi < 0 and abs(lo + hi) < 1e-3 * abs(lo - hi)
    assert 1e-5 < abs(lo) < 1e-2
    if curve == "fold":
        for _, mult in side.values():                  # real: 1 and the other one
            assert np.all(np.isreal(mult)) and np.min(np.abs(mult - 1)) < 1e-9
    else:
        # above F_bt a Neimark-Sacker point (a complex pair on the unit circle), below it a
        # neutral saddle (a real pair l, 1/l): the Neimark-Sacker curve ends at the resonance
        ns, saddle = side[1][1], side[-1][1]
        assert np.all(np.abs(ns.imag) > 1e-3) and np.allclose(np.abs(ns), 1, atol=1e-10)
        assert np.all(np.isreal(saddle)) and abs(np.prod(saddle) - 1) < 1e-10
        assert np.min(np.abs(saddle - 1)) > 1e-3


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="mu > 0"):
        S.vdp_double_one(0.0, 0.95, 0.19)
    with pytest.raises(ValueError, match="omega_guess > 0"):
        S.vdp_double_one(MU, -1.0, 0.19)
