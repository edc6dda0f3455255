"""The notebooks run from top to bottom as `jupyter nbconvert --execute` runs them: the kernel in
the notebook's folder (notebooks/), so every path they read is found from the package
(``anm.systems_path``), not from the working directory.  Their cells assert what they show; a
last cell, added here, checks every figure they drew against the figure rules
(tests/figure_rules.py).  The README's command itself runs once, on a copy of one notebook in
a folder that has no systems/ beside it.

The short settings run in the suite; the full figures (``ANM_FULL=1`` in the kernel) run with
``ANM_NOTEBOOKS=full`` (test_notebook_executes_full): their run times are in notebooks/README.md."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

nbformat = pytest.importorskip("nbformat", reason="notebook tests need the test extras")
nbclient = pytest.importorskip("nbclient", reason="notebook tests need the test extras")

NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))

#: run in the kernel after the notebook: every figure still open (the Agg backend keeps them)
CHECK = (Path(__file__).with_name("figure_rules.py").read_text() + """

import matplotlib.pyplot as plt
_figures = [plt.figure(n) for n in plt.get_fignums()]
_found = [p for f in _figures for p in problems(f)]
assert not _found, "\\n".join(_found)
print(f"{len(_figures)} figures follow the figure rules")
""")


def test_the_readme_table_lists_every_notebook():
    text = (ROOT / "notebooks" / "README.md").read_text()
    listed = {line.split("`")[1] for line in text.splitlines()
              if line.startswith("| `") and line.split("`")[1].endswith(".ipynb")}
    assert listed == set(NOTEBOOKS)
    assert "jupyter nbconvert --execute --inplace notebooks/*.ipynb" in text


#: the full settings run only where asked for: ``ANM_NOTEBOOKS=full pytest tests/test_notebooks.py
#: -k full`` (hours: the pump's alone takes an hour, notebooks/README.md)
FULL = os.environ.get("ANM_NOTEBOOKS") == "full"


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes(name, monkeypatch):
    _execute(name, monkeypatch, full=False)


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="the full settings run with ANM_NOTEBOOKS=full")
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes_full(name, monkeypatch):
    _execute(name, monkeypatch, full=True)


def _execute(name, monkeypatch, full: bool):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    if full:
        monkeypatch.setenv("ANM_FULL", "1")
    else:
        monkeypatch.delenv("ANM_FULL", raising=False)
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(CHECK))
    client = nbclient.NotebookClient(nb, timeout=7200 if full else 900, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT / "notebooks")}})
    client.execute()           # raises CellExecutionError, with the cell, on the first error
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    assert "figures follow the figure rules" in "".join(
        o.get("text", "") for o in nb.cells[-1].get("outputs", []))


@pytest.mark.slow
def test_the_readme_command_runs_a_notebook_without_systems_beside_it(tmp_path):
    # the command as notebooks/README.md gives it, from a folder whose notebooks/ holds a copy
    # of a notebook and which has no systems/: the kernel runs in tmp/notebooks and finds the
    # system files from the package
    jupyter = shutil.which("jupyter", path=str(Path(sys.executable).parent))
    if jupyter is None or subprocess.run([jupyter, "nbconvert", "--version"],
                                         capture_output=True).returncode:
        pytest.skip("jupyter nbconvert is not installed (the test extras have it)")
    (tmp_path / "notebooks").mkdir()
    shutil.copy(ROOT / "notebooks" / "branch_diagrams.ipynb", tmp_path / "notebooks")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    env.pop("ANM_FULL", None)
    env.pop("MPLBACKEND", None)          # the kernel's own (inline) backend, as for a user
    r = subprocess.run("jupyter nbconvert --execute --inplace notebooks/*.ipynb", shell=True,
                       cwd=tmp_path, env=dict(env, PATH=str(Path(jupyter).parent) + os.pathsep
                                              + env.get("PATH", "")),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    nb = nbformat.read(tmp_path / "notebooks" / "branch_diagrams.ipynb", as_version=4)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert outputs and not [o for o in outputs if o.get("output_type") == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)      # the figures are in it
