"""Cold start: `anm continue systems/duffing.yaml` and `anm --help` as whole processes.

Each run is a fresh Python process, as a user's shell starts it. In one run of this script:

- `anm --help` and `anm continue systems/duffing.yaml` with an empty JAX compilation cache (a
  fresh temporary folder: the first run on a machine), then twice with that cache filled
  (bench_core's `process_rows`), and twice more with `--no-plot` (medians of 2);
- the imports alone (`import anm.continuation, anm.io, anm.plot` and matplotlib's pyplot), and
  ml_dtypes's import (JAX's dtypes: its version 0.7.0 took 0.9 s here, pyproject.toml excludes
  it).

The issue's target: under 3 s the second time on the 2-core development machine, `anm --help`
under 0.5 s.

    python benchmarks/bench_cold.py [--no-write]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys

from _common import machine, write_section
from bench_core import process_rows

IMPORTS = "import anm.continuation, anm.io, anm.plot, matplotlib.pyplot"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    # bench_core's processes (help, an empty cache, the second run), then in the same cache
    rows = process_rows([("second run again", [], None),
                         ("--no-plot", ["--no-plot"], None), ("--no-plot", ["--no-plot"], None),
                         ("imports", None, IMPORTS), ("imports", None, IMPORTS)])
    failed = [label for label, _, rc in rows if rc]
    if failed:
        raise SystemExit(f"failed: {', '.join(failed)}")
    t = {}
    for label, wall, _ in rows:
        t.setdefault(label, []).append(wall)
    help_ = t["anm --help"][0]
    first = t["anm continue systems/duffing.yaml (empty cache)"][0]
    second = statistics.median(t["anm continue systems/duffing.yaml (second run)"]
                               + t["second run again"])
    no_plot, imports = statistics.median(t["--no-plot"]), statistics.median(t["imports"])
    code = ("import time, numpy; t = time.perf_counter(); import ml_dtypes; "
            "print(ml_dtypes.__version__, time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.split()
    version, ml = out[0], float(out[1])
    body = f"""## Cold start (`benchmarks/bench_cold.py`)

Machine: {machine()}.

Whole processes, as a shell starts them (`python -m anm ...`), in one run; the JAX
compilation cache in a fresh temporary folder for the first `anm continue`, the same folder
after it.

| what | wall [s] |
|---|---|
| `anm --help` | {help_:.2f} |
| `anm continue systems/duffing.yaml`, empty compilation cache | {first:.2f} |
| the same, cache filled (the second time) | **{second:.2f}** |
| the same with `--no-plot` | {no_plot:.2f} |
| the imports alone (anm's modules, JAX, sympy, h5py, matplotlib's pyplot) | {imports:.2f} |
| of which `import ml_dtypes` {version} (JAX's dtypes) | {ml:.3f} |

Target (issue 21): under 3 s the second time, `anm --help` under 0.5 s. The second run is
{first / second:.1f}x faster than the first: the persistent cache spares the compilations,
not the tracing and lowering of the run's kernels. The imports are most of what remains:
JAX's about 0.6 s, sympy's 0.5 s, matplotlib's 0.6 s, and the two figures' drawing. Two
changes measured here on 2026-12-22: ml_dtypes 0.7.0 took 0.9 s more on its own (its
extension's init; 0.5.3-0.6.0: 10 ms), so pyproject.toml excludes it; and caching every kernel
(`anm.jaxconfig.MIN_COMPILE_SECONDS` 0 instead of 0.1 s) took the second run from 3.98 s to
3.69 s (with `--no-plot`: 3.15 s to 2.64 s). Before both, the second run took 4.6-4.8 s.
"""
    print(body)
    if not args.no_write:
        write_section("Cold start", body)


if __name__ == "__main__":
    main()
