"""Cold start: `import anm` and `anm --help` load neither JAX nor matplotlib (the engine's
modules are imported on first use), subsystems are found through their entry points, and the
persistent compilation cache goes where the environment says (or nowhere)."""

import os
import subprocess
import sys

from conftest import ROOT


def run(code, **env):
    e = {**os.environ, **env}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, env=e, timeout=300)


def test_import_and_help_load_no_jax_or_matplotlib():
    r = run("import sys, anm, anm.cli\n"
            "try:\n    anm.cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('jax' in sys.modules, 'matplotlib' in sys.modules, 'sympy' in sys.modules)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False False False"


def test_public_names_and_submodules_load_on_first_use():
    r = run("import sys, anm\n"
            "s = anm.load_system('systems/trains/table1_pair.yaml')   # a gears: file\n"
            "print(type(s).__name__, 'anm.gears' in sys.modules)\n"
            "print(anm.stability.check_stability.__module__, anm.Kind.FOLD.value)\n"
            "import jax; print(jax.config.jax_enable_x64)\n"
            "try:\n    anm.nope\nexcept AttributeError as e:\n    print(e)")
    assert r.returncode == 0, r.stderr
    out = r.stdout.strip().splitlines()
    assert out[0] == "System True"
    assert out[1] == "anm.stability fold"
    assert out[2] == "True"                     # float64 on, whichever module loads JAX first
    assert out[3] == "module 'anm' has no attribute 'nope'"


def test_the_compilation_cache_follows_the_environment(tmp_path):
    code = ("import anm.hbm, jax; print(jax.config.jax_compilation_cache_dir)")
    r = run(code, ANM_JAX_CACHE_DIR=str(tmp_path / "c"), JAX_COMPILATION_CACHE_DIR="",
            XLA_FLAGS="")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(tmp_path / "c" / "default")
    assert (tmp_path / "c" / "default").is_dir()
    # kernels compiled under other XLA flags (one thread) are kept apart
    r = run(code, ANM_JAX_CACHE_DIR=str(tmp_path / "c"), JAX_COMPILATION_CACHE_DIR="",
            XLA_FLAGS="intra_op_parallelism_threads=1")
    assert r.stdout.strip().startswith(str(tmp_path / "c")) and "default" not in r.stdout
    r = run(code, ANM_JAX_CACHE="0", JAX_COMPILATION_CACHE_DIR="")
    assert r.stdout.strip() in ("None", "")


def test_the_continuation_runs_small_problems_on_one_blas_thread():
    # the threads policy (anm.floquet.blas_threads): OpenBLAS's threads spin against other
    # work on a busy machine; a small problem's continuation holds them to one, and gives them
    # back afterwards (in a process of its own: the suite's workers are on one thread anyway)
    code = ("import os\n"
            "from threadpoolctl import threadpool_info\n"
            "import numpy, scipy.linalg, anm\n"
            "blas = lambda: max(i['num_threads'] for i in threadpool_info()\n"
            "                   if i['user_api'] == 'blas')\n"
            "before, seen = blas(), []\n"
            "anm.continuation(anm.load_system('systems/duffing.yaml'), max_steps=3,\n"
            "                 callback=lambda st: seen.append(blas()))\n"
            "print(before, set(seen), blas())")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    parts = r.stdout.strip().splitlines()[-1].split()
    assert parts[1] == "{1}"                      # one thread while continuing
    assert parts[2] == parts[0]                   # the library's own setting again after
