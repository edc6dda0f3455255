"""Edge cases found in review: scale independence, aliasing of forcing, boundaries, inputs."""

import h5py
import numpy as np
import pytest

import anm
from anm import InputError
from anm.cli import main

from conftest import SYSTEMS


def linear(F, **kw):
    return anm.System(name="linear", parameters={"zeta": 0.05, "F": F, "omega": 0.2},
                      equations={"x": "x' = v", "v": "v' = -2*zeta*v - x + F*cos(omega*t)"},
                      harmonics=3, continuation={"parameter": "omega", "start": 0.2, "end": 3.0},
                      **kw)


@pytest.mark.parametrize("F", [1e-9, 1e3])
def test_accuracy_does_not_depend_on_the_units(F):
    b = anm.continuation(linear(F))
    w = b.param
    exact = F / np.sqrt((1 - w**2) ** 2 + (2 * 0.05 * w) ** 2)
    np.testing.assert_allclose(b.amplitude("x", 1), exact, rtol=1e-6)
    assert b.status == "end"


def test_forcing_above_H_does_not_alias():
    s = anm.System(name="f", parameters={"zeta": 0.05, "F": 1.0, "omega": 0.5},
                   equations={"x": "x' = v", "v": "v' = -2*zeta*v - x + F*cos(3*omega*t)"},
                   harmonics=1, continuation={"parameter": "omega", "start": 0.5, "end": 1.0})
    with pytest.warns(UserWarning, match="dropped"):
        U = anm.periodic_solution(s)
    np.testing.assert_allclose(U[:-1], 0.0, atol=1e-14)


def test_last_step_ends_exactly_at_the_bound_even_when_corrected():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    b = anm.continuation(s, tolerance=1e-3, order=5, max_steps=2000)
    assert b.status == "end" and b.param[-1] == pytest.approx(1.6, abs=1e-12)


def test_at_finds_step_end_points():
    b = anm.continuation(anm.load_system(SYSTEMS / "duffing.yaml"))
    for k in (1, 3, 5, 10):
        pts = b.at(b.param[k])
        assert any(np.allclose(p, b.points[k], atol=1e-7) for p in pts)


def test_start_vector_is_checked_and_moved_to_start():
    s = anm.load_system(SYSTEMS / "duffing.yaml")
    b = anm.continuation(s)
    b2 = anm.continuation(s, U_start=b.points[5], start=1.3, end=1.6)
    assert b2.param[0] == 1.3 and b2.status == "end"
    with pytest.raises(InputError, match="entries, expected"):
        anm.continuation(s, U_start=np.zeros(5))


def test_yaml_aliases_are_rejected_without_hanging(write_yaml):
    for text in ("a: &a [*a]\n", "a: &a {b: *a}\n",
                 "name: t\nparameters: &p {omega: 1}\nother: *p\n"):
        with pytest.raises(InputError, match="aliases"):
            anm.load_system(write_yaml(text))


def test_numpy_scalars_are_numbers():
    s = linear(np.float32(0.3))
    b = anm.continuation(s, harmonics=np.int64(3), start=np.float64(0.2), max_steps=2)
    assert len(b.steps) == 2 and b.H == 3


def test_overrides_are_not_blamed_on_the_file(write_yaml):
    p = write_yaml((SYSTEMS / "duffing.yaml").read_text())
    s = anm.load_system(p)
    with pytest.raises(InputError) as exc:
        anm.continuation(s, order=1)
    assert not str(exc.value).startswith(str(p)), str(exc.value)


def test_non_finite_coefficient_names_file_and_line(write_yaml):
    p = write_yaml("name: t\nparameters: {omega: 1, a: 0}\nequations:\n"
                   "  x: \"x' = -x/a\"\ncontinuation: {parameter: omega, start: 1, end: 2}\n")
    with pytest.raises(InputError) as exc:
        anm.build(anm.load_system(p))
    assert str(exc.value).startswith(f"{p}:4:") and "not a finite number" in str(exc.value)


def test_harmonic_multiples_too_large_or_not_integer():
    for expr, words in (("cos(1e20*omega*t)", "above"), ("cos(1e-10*omega*t)", "not an integer")):
        s = anm.System(name="h", parameters={"omega": 1.0},
                       equations={"x": f"x' = -x + {expr}"},
                       continuation={"parameter": "omega", "start": 1, "end": 2})
        with pytest.raises(InputError, match=words):
            anm.build(s)


def test_very_long_expression_message_is_short():
    s = anm.System(name="h", parameters={"omega": 1.0},
                   equations={"x": "x' = -x" + " + x" * 30000},
                   continuation={"parameter": "omega", "start": 1, "end": 2})
    with pytest.raises(InputError) as exc:
        anm.build(s)
    assert len(str(exc.value)) < 300


def test_autonomous_system_warns():
    vdp = anm.System(name="vdp", parameters={"mu": 0.5, "omega": 1.0},
                     equations={"x": "x'' = mu*(1 - x**2)*x' - x"}, initial_guess={"x": {"c1": 2}},
                     continuation={"parameter": "mu", "start": 0.5, "end": 1.0})
    import contextlib

    with pytest.warns(UserWarning, match="autonomous: true"):
        with contextlib.suppress(anm.ConvergenceError):
            anm.continuation(vdp, max_steps=2)


def test_cli_checks_paths_before_computing(tmp_path, capsys):
    assert main(["continue", str(SYSTEMS / "duffing.yaml"), "-o", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert main(["continue", str(SYSTEMS / "duffing.yaml"), "-o", str(tmp_path / "b.h5"),
                 "--plot", str(tmp_path / "p.xyz")]) == 2
    assert "unknown image type" in capsys.readouterr().err
    assert not (tmp_path / "b.h5").exists()


def test_load_incomplete_file(tmp_path):
    p = tmp_path / "b.h5"
    with h5py.File(p, "w") as f:
        f.attrs["format"] = "anm-branch"
    with pytest.raises(InputError, match="incomplete"):
        anm.load(p)
