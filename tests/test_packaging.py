"""The package as it is installed: every subpackage listed in pyproject.toml, the bundled
systems/ folder shipped inside the wheel (as anm/systems/), and ``anm.systems_path`` finding
the bundled files from the package, in a checkout and in an installed wheel, whatever the
working directory."""

import shutil
import subprocess
import sys
import tomllib
import zipfile

import pytest

import anm
from conftest import ROOT

CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_subpackage_is_listed():
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "anm").rglob("__init__.py")}
    assert set(CONFIG["packages"]) == found | {"anm.systems"}, \
        "a new subpackage: add it to [tool.setuptools] packages in pyproject.toml"
    assert CONFIG["package-dir"] == {"anm.systems": "systems"}


def test_systems_path_in_the_checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                     # not from the working directory
    assert anm.systems_path() == ROOT / "systems"
    p = anm.systems_path("trains/table1_pair.yaml")
    assert p == ROOT / "systems" / "trains" / "table1_pair.yaml" and p.is_file()
    assert anm.load_system(anm.systems_path("duffing.yaml")).name == "duffing"
    with pytest.raises(anm.InputError, match=r"'trains/table1_pairs.yaml' is not a bundled "
                       r"system file \(did you mean 'trains/table1_pair.yaml'\?\)"):
        anm.systems_path("trains/table1_pairs.yaml")
    with pytest.raises(anm.InputError, match="is not a bundled system file"):
        anm.systems_path("../pyproject.toml")      # inside the folder only
    with pytest.raises(anm.InputError, match="is not a bundled system file"):
        anm.systems_path("trains")                  # a folder is not a file


@pytest.mark.slow
def test_the_wheel_carries_the_systems_and_systems_path_finds_them(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src)
    for name in ("anm", "systems"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp_path / "dist"), str(src)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    wheel = next((tmp_path / "dist").glob("anm-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    bundled = {f"anm/systems/{p.relative_to(ROOT / 'systems').as_posix()}"
               for p in (ROOT / "systems").rglob("*") if p.suffix in (".yaml", ".md")}
    assert bundled <= names, sorted(bundled - names)
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    run = tmp_path / "elsewhere"
    run.mkdir()
    code = ("import anm; p = anm.systems_path('trains/table1_pair.yaml'); print(p); "
            "print(anm.load_system(anm.systems_path('duffing.yaml')).name)")
    r = subprocess.run([sys.executable, "-c", code], cwd=run, capture_output=True, text=True,
                       env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    path, name = r.stdout.split()
    assert path == str(site / "anm" / "systems" / "trains" / "table1_pair.yaml")
    assert name == "duffing"
