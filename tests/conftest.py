import os
from pathlib import Path

import jax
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
