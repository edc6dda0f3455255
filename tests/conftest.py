import os
from pathlib import Path

if os.environ.get("PYTEST_XDIST_WORKER"):
    # parallel workers (``pytest -n``): one thread each, set before numpy, scipy or JAX load.
    # Multi-threaded BLAS and XLA pools in two processes on two cores spin against each other:
    # the suite then took 14.4 min on 2 cores with -n 2, against 13.5 min serial and 8.9 min
    # with one thread per worker.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                                       "intra_op_parallelism_threads=1")

import jax  # noqa: E402
import pytest

jax.config.update("jax_enable_x64", True)
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ROOT / "systems"


@pytest.fixture
def write_yaml(tmp_path):
    """Write YAML text to a file and return its path."""
    def _write(text, name="system.yaml"):
        p = tmp_path / name
        p.write_text(text)
        return p
    return _write


DUFFING_YAML = (SYSTEMS / "duffing.yaml").read_text()


def pytest_collection_modifyitems(config, items):
    """The tests marked slow run first: with ``-n 2`` (pytest-xdist) the long ones then overlap
    with each other and the short ones fill the gaps, so both workers finish together."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
