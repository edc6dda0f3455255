"""docs/thesis.md against its script, benchmarks/thesis.py: every row of the doc's table is a
row function of the script (and the reverse), no cell is empty, and every row function runs at
the script's small size and returns a complete row.  The cheap rows run in the fast suite; the
ones that integrate or continue a model (a few seconds to half a minute each at small size) are
marked slow.  The doc's numbers are those of a full run (`python benchmarks/thesis.py`)."""

import importlib.util
import math
import re
import sys

import numpy as np
import pytest

from conftest import ROOT

DOC = ROOT / "docs" / "thesis.md"


def _script():
    spec = importlib.util.spec_from_file_location("thesis_script", ROOT / "benchmarks" / "thesis.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


thesis = _script()
NAMES = [f.__name__ for f in thesis.ROWS]
#: rows without a continuation or an integration: the fast suite
FAST = ["table1_design", "fig19_mesh_stiffness", "speed_ratio_rk4_anm", "fig42_alpha",
        "fig43_gamma", "figs44_45_amplitudes", "table8_fig47_modes"]
SLOW = [n for n in NAMES if n not in FAST]


def _doc_rows():
    text = DOC.read_text()
    body = text.split("<!-- thesis table:start -->", 1)[1].split("<!-- thesis table:end -->")[0]
    rows = [ln for ln in body.strip().splitlines()[2:] if ln.startswith("| ")]
    return [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in rows]


def test_every_doc_row_comes_from_a_row_function_and_every_function_has_its_row():
    rows = _doc_rows()
    named = [re.search(r"thesis\.py::(\w+)", r[3]).group(1) for r in rows]
    assert named == NAMES                                   # same rows, same order
    for r in rows:
        assert len(r) == 5 and all(c for c in r), r        # every cell filled
    # the detail blocks belong to existing rows
    text = DOC.read_text()
    assert set(re.findall(r"<!-- row: (\w+) -->", text)) <= set(NAMES)
    assert "Last full run" in text


def test_the_doc_lists_the_thesis_items_the_issue_asks_for():
    items = " ".join(r[0] for r in _doc_rows())
    for item in ["Fig. 19", "Fig. 20", "Fig. 21", "Fig. 22", "Figs. 23-25", "fig. 28",
                 "Table 1", "Table 2", "Table 4", "Table 5", "Tables 6-7", "Table 8",
                 "Fig. 42", "Fig. 43", "Figs. 44-45", "figs. 46-47", "Figs. 48-49", "Fig. 50",
                 "Fig. 51", "Figs. 57-58", "Table 9", "Fig. 60", "Figs. 62-64"]:
        assert item in items, item


def _check(row, name):
    assert row.function.endswith(name) or f"::{name}" in row.function
    for field in (row.item, row.thesis, row.ours, row.verdict):
        assert isinstance(field, str) and field.strip()
    assert "nan" not in row.ours.split() and "inf" not in row.ours.split()
    line = thesis.table_line(row)
    assert line.count(" | ") == 4                          # no stray cell separators


@pytest.mark.parametrize("name", FAST)
def test_cheap_rows_at_small_size(name):
    (row,) = thesis.run(True, [name], progress=False)
    _check(row, name)


def test_ellipse_rows_state_what_the_closed_form_gives():
    """The parametric rows' numbers against the ellipse written out here from eqs. 71-74."""
    (r42,) = thesis.run(True, ["fig42_alpha"], progress=False)
    # at alpha = 90 deg the two meshing forces act along y only: a segment of half-length
    # |A - B e^{i Gamma}| = sqrt(A^2 + B^2 - 2 A B cos Gamma)
    seg = math.sqrt(10**2 + 7**2 - 2 * 10 * 7 * math.cos(math.radians(45)))
    assert r42.values["minor90"] < 1e-9
    assert r42.values["major90"] == pytest.approx(seg, rel=1e-9)
    (r44,) = thesis.run(True, ["figs44_45_amplitudes"], progress=False)
    a, b = r44.values["A"], r44.values["B"]
    assert a[0] and a[1] and b[0] and b[1] and a[2] > 0 > b[2]


def test_modes_row_keeps_the_thesis_highest_mode():
    (r,) = thesis.run(True, ["table8_fig47_modes"], progress=False)
    assert r.values["f9"][-1] == pytest.approx(28040, rel=2e-4)
    # the 7-DOF model loses exactly the two bearing modes no mesh excites
    f9, f7 = np.array(r.values["f9"]), np.array(r.values["f7"])
    assert len(f7) == 7 and all(np.min(np.abs(f9 - f)) < 1e-6 * f9[-1] for f in f7)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_heavy_rows_at_small_size(name):
    (row,) = thesis.run(True, [name], progress=False)
    _check(row, name)
