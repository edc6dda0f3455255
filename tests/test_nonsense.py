"""Accepted nonsense is refused: each case gives an InputError naming the file and the line."""

import pytest

from anm import InputError
from anm.system import System

from conftest import DUFFING_YAML


def _line_of(text, key):
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.lstrip().startswith(key))


CASES = [
    # (replace, by, the key whose line is named, words of the message)
    ("harmonics: 7", "harmonics: 7\ndefinitions: {r: \"r + 1\"}", "definitions",
     ["'r'", "itself"]),
    ("harmonics: 7", "harmonics: 7\ndefinitions: {r: \"2*v\", v: \"x + r\"}", "definitions",
     ["r -> v -> r"]),
    ("harmonics: 7", "harmonics: 7\ninitial_guess: {x: {c100: 1}}", "initial_guess",
     ["harmonic 100", "7 harmonics"]),
    ("harmonics: 7", "harmonics: 7\ninitial_guess: {x: {c01: 1}}", "initial_guess",
     ["'c01'", "leading zeros"]),
    ("start: 0.5", "start: 0", "continuation", ["positive", "`start` is 0"]),
    ("start: 0.5, end: 1.6", "start: 0.5, end: -1", "continuation", ["positive", "`end` is -1"]),
    ("omega: 0.5}", "omega: -0.5}\nautonomous: false", "parameters", ["positive"]),
]


@pytest.mark.parametrize("old, new, key, words", CASES)
def test_nonsense_is_refused_with_file_and_line(tmp_path, old, new, key, words):
    text = DUFFING_YAML.replace(old, new, 1)
    if key == "parameters":    # omega is not the continuation parameter here
        text = text.replace("parameter: omega", "parameter: F")
    assert text != DUFFING_YAML
    p = tmp_path / "s.yaml"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        System.from_yaml(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:{_line_of(text, key)}:"), msg
    for w in words:
        assert w in msg, msg


def test_a_guess_beyond_the_harmonics_set_later_is_refused_too():
    s = System.from_yaml_text(DUFFING_YAML.replace("harmonics: 7",
                                                   "harmonics: 7\ninitial_guess: {x: {c5: 1}}"))
    with pytest.raises(InputError, match="c5 is harmonic 5, beyond the 3 harmonics"):
        s.replace(harmonics=3)
    assert s.replace(harmonics=5).harmonics == 5
