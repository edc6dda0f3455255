"""cyclic_sum(x, N): N identical subsystems 1/N of a period apart, of which one is modelled."""

import numpy as np
import pytest

import anm
from anm import timeint
from anm.errors import InputError

N = 3
PARAMS = dict(omega=0.7, a=1.0, b=-0.3, c=0.5)
CONT = dict(parameter="omega", start=0.7, end=2.0)


def _reduced(**eq):
    eqs = {"x": "x' = -x - x**3 + a*cos(omega*t) + b*z", "z": f"z' = -c*z + cyclic_sum(x, {N})"}
    eqs.update(eq)
    return anm.System.from_dict(dict(name="reduced", parameters=PARAMS, equations=eqs,
                                      harmonics=15, continuation=CONT))


def _full():
    """The same N copies written out: copy k is copy 0 delayed by k T / N."""
    eqs = {f"x{k}": f"x{k}' = -x{k} - x{k}**3 + a*cos(omega*t - {2 * np.pi * k / N!r}) + b*z"
           for k in range(N)}
    eqs["z"] = "z' = -c*z + " + " + ".join(f"x{k}" for k in range(N))
    return anm.System.from_dict(dict(name="full", parameters=PARAMS, equations=eqs,
                                      harmonics=15, continuation=CONT))


def test_reduced_equals_full_model():
    br, bf = anm.continuation(_reduced()), anm.continuation(_full())
    for w in (0.8, 1.3, 1.9):
        ur, uf = br.at(w)[0], bf.at(w)[0]
        z = bf.coefficients("z", uf)
        assert np.max(np.abs(z)) > 1e-3          # the sum is not trivially zero
        np.testing.assert_allclose(br.coefficients("z", ur), z, atol=1e-8)
        np.testing.assert_allclose(br.coefficients("x", ur), bf.coefficients("x0", uf),
                                   atol=1e-8)
    # against time integration of the full model
    st = timeint.steady_state(_full(), 1.3, steps_per_period=256)
    uf = bf.at(1.3)[0]
    np.testing.assert_allclose(st.coefficients["z"][:7], bf.coefficients("z", uf)[:7],
                               atol=1e-8)


def test_cyclic_sum_keeps_the_multiples_of_n():
    br = anm.continuation(_reduced())
    U = br.points[len(br.points) // 2]
    x, s = br.coefficients("x", U), br.coefficients(f"x__cyclic{N}", U)
    harm = np.r_[0, np.repeat(np.arange(1, br.H + 1), 2)]
    np.testing.assert_allclose(s, np.where(harm % N == 0, N * x, 0.0), atol=1e-12)


def test_quadratic_form_round_trip_and_description():
    from anm.quadratic import build

    qs = build(_reduced())
    assert f"cyclic_sum(x, {N})" in qs.describe()
    text = qs.to_yaml(_reduced())
    assert "cyclic_sum(x, 3)" in text
    b1 = anm.continuation(_reduced())
    b2 = anm.continuation(anm.System.from_yaml_text(text))
    np.testing.assert_allclose(b2.coefficients("z", b2.at(1.3)[0]),
                               b1.coefficients("z", b1.at(1.3)[0]), atol=1e-8)


@pytest.mark.parametrize("z, msg", [
    ("z' = -c*z + cyclic_sum(x + 1, 3)", "x an unknown"),
    ("z' = -c*z + cyclic_sum(x, 2.5)", "positive integer"),
    ("z' = -c*z + cyclic_sum(y, 3)", "x an unknown"),
    ("z' = -c*z + cyclic_sum(x)", "x an unknown"),
])
def test_bad_cyclic_sum(z, msg):
    with pytest.raises(InputError, match=msg) as e:
        anm.continuation(_reduced(z=z))
    assert "equation 'z'" in str(e.value)


def test_no_time_domain_and_no_hill_stability():
    with pytest.raises(InputError, match="integrate the full model"):
        timeint.steady_state(_reduced(), 1.0)
    br = anm.continuation(_reduced())
    with pytest.raises(InputError, match="cyclic_sum"):
        br.stability()
