"""Helpers shared by the benchmarks: machine description and RESULTS.md sections."""

from __future__ import annotations

import datetime
import os
import platform
import re
from pathlib import Path

RESULTS = Path(__file__).with_name("RESULTS.md")


def machine() -> str:
    import jax
    import numpy as np

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        cfg = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        blas = f"{cfg.get('name')} {cfg.get('version')}"
    except Exception:  # noqa: BLE001 - the description is informative only
        blas = "unknown BLAS"
    return (f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy "
            f"{np.__version__} ({blas}), jax {jax.__version__} on {jax.default_backend()}; "
            f"{datetime.date.today().isoformat()}")


def time_per_step(system, repeats=1, **kw):
    """(branch, time per step, total time) of a warm continuation of `system` (`kw`: its
    overrides), medians over `repeats` runs after one run that compiles everything the run
    needs (its last step's Newton too).  The time per step is measured from the first step's
    end to the last's, divided by the steps in between: the start point and the first kernel
    call (one step) are outside it, and later calls chain several steps, so one step's own
    time is not observable."""
    import statistics
    import time

    import anm

    anm.continuation(system, **kw)
    per, total = [], []
    for _ in range(repeats):
        times = []
        t0 = time.perf_counter()
        b = anm.continuation(system, callback=lambda _: times.append(time.perf_counter()),
                             **kw)
        total.append(time.perf_counter() - t0)
        per.append((times[-1] - times[0]) / (len(times) - 1))
    return b, statistics.median(per), statistics.median(total)


def write_section(name: str, body: str) -> None:
    """Replace (or append) the section `name` of RESULTS.md."""
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\nWritten by the scripts in `benchmarks/`; rerun them to refresh.\n"
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    block = f"{start}\n{body.rstrip()}\n{end}"
    if start in text:
        text = re.sub(re.escape(start) + ".*?" + re.escape(end), lambda m: block, text,
                      flags=re.S)
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    RESULTS.write_text(text)
