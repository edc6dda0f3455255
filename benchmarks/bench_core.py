"""Core engine speed: the Duffing branch of systems/duffing.yaml at H = 5, 25, 100; what a
user runs around it (stability and special points, a whole `anm continue` process).

For each H: ANM steps, wall time of the whole branch (warm: compiled once before, median of
repeats), time per step, and the ratio (time per step) / (one dense LU factorisation of a matrix
the size of the Jacobian, scipy.linalg.lu_factor, measured in the same run) -- our distance from
the per-step limit of a method that factorises once per step.  Also the cold time (first call,
JIT compilation included).

Second table (section bench_core_stability), on the forced Duffing of issue 21 (zeta 0.05,
gamma 1, F 0.1, omega 0.5 -> 3) at H = 25 and 100: the branch alone, the branch with
``branch.stability()`` and ``branch.special_points()`` (what `anm continue` does by default:
the monodromy method), and the same with Hill's method at the points (the previous default),
interleaved, medians; with ``--busy`` a second process spins on another core meanwhile, with
``--one-thread`` BLAS and XLA run on one thread (set before they load).

Third: `anm --help` and `anm continue systems/duffing.yaml` as whole processes, the second
twice with a fresh compilation cache (the first run fills it).

    python benchmarks/bench_core.py [--repeats 5] [--busy] [--one-thread]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if "--one-thread" in sys.argv:       # before numpy, scipy and JAX load
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    os.environ["XLA_FLAGS"] = ("--xla_cpu_multi_thread_eigen=false "
                               "intra_op_parallelism_threads=1")

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402

SYSTEM = Path(__file__).resolve().parents[1] / "systems" / "duffing.yaml"


def time_lu(n: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(n, n))
    times = []
    for _ in range(max(repeats, 5) * 4):
        t0 = time.perf_counter()
        scipy.linalg.lu_factor(A, check_finite=False)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def issue_duffing(H: int):
    return anm.System(name="duffing", equations={"x": "x'' = -2*zeta*x' - x - gamma*x**3 + "
                                                      "F*cos(omega*t)"},
                      parameters={"zeta": 0.05, "gamma": 1.0, "F": 0.1, "omega": 0.5},
                      harmonics=H, initial_guess={"x": {"c1": 0.13}},
                      continuation={"parameter": "omega", "start": 0.5, "end": 3.0})


def stability_rows(harmonics, repeats):
    """(H, points, branch, branch + stability + special points, Hill at the points, special
    points found) medians, interleaved."""
    from anm.floquet import floquets

    rows = []
    for H in harmonics:
        system = issue_duffing(H)
        b = anm.continuation(system)
        b.stability(), b.special_points(), floquets(b, b.points, method="hill")  # compiled
        t_b, t_s, t_h = [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            b = anm.continuation(system)
            t1 = time.perf_counter()
            b.stability()
            sp = b.special_points()
            t2 = time.perf_counter()
            floquets(b, b.points, method="hill")
            t3 = time.perf_counter()
            t_b.append(t1 - t0), t_s.append(t2 - t1), t_h.append(t3 - t2)
        row = (H, len(b), statistics.median(t_b), statistics.median(t_s),
               statistics.median(t_h), [f"{p.kind.value} {p.param:.9f}" for p in sp])
        rows.append(row)
        print(f"H={H} points={row[1]} branch={row[2] * 1e3:.1f}ms "
              f"+stability+special points={row[3] * 1e3:.1f}ms "
              f"(x{1 + row[3] / row[2]:.2f} the branch) Hill at the points={row[4] * 1e3:.1f}ms",
              flush=True)
    return rows


def process_rows(extra=()):
    """Wall times of `anm --help` and of two `anm continue systems/duffing.yaml` processes
    sharing a fresh compilation cache, then of the `extra` (label, arguments of
    `python -m anm` or None for `python -c CODE`, CODE) in that cache:
    [(label, seconds, exit code)]."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "ANM_JAX_CACHE_DIR": os.path.join(tmp, "cache"),
               "MPLBACKEND": "Agg"}
        exe = [sys.executable, "-m", "anm"]
        cont = exe + ["continue", str(SYSTEM), "-o", os.path.join(tmp, "d.h5"), "--no-progress"]
        runs = [("anm --help", exe + ["--help"]),
                ("anm continue systems/duffing.yaml (empty cache)", cont),
                ("anm continue systems/duffing.yaml (second run)", cont)]
        runs += [(label, cont + args if args is not None else [sys.executable, "-c", code])
                 for label, args, code in extra]
        for label, cmd in runs:
            t0 = time.perf_counter()
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            out.append((label, time.perf_counter() - t0, r.returncode))
            print(f"{label}: {out[-1][1]:.2f} s (exit {r.returncode})", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--harmonics", type=int, nargs="*", default=[5, 25, 100])
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    ap.add_argument("--busy", action="store_true", help="a second process spins meanwhile")
    ap.add_argument("--one-thread", action="store_true",
                    help="BLAS and XLA on one thread (set before they load)")
    ap.add_argument("--only-stability", action="store_true",
                    help="only the stability and process tables")
    args = ap.parse_args(argv)
    spinner = None
    if args.busy:
        spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        _run(args)
    finally:
        if spinner is not None:
            spinner.kill()


def _run(args):
    conditions = (f"{'one thread' if args.one_thread else 'default threads'}, "
                  f"{'the other core busy' if args.busy else 'idle'}")
    srows = stability_rows([25, 100], args.repeats)
    prows = process_rows()
    lines = [f"### Stability at the cost of a step ({conditions})", "",
             f"Machine: {machine()}.", "",
             "The forced Duffing of issue 21 (zeta 0.05, gamma 1, F 0.1, omega 0.5 -> 3), "
             f"medians of {args.repeats} interleaved runs: the branch; `branch.stability()` + "
             "`branch.special_points()` (monodromy, test functions at the step ends); Hill's "
             "method at the same points (the previous default, for comparison).", "",
             "| H | points | branch (ms) | + stability + special points (ms) | total / branch | Hill at the points (ms) | special points |",
             "|---|---|---|---|---|---|---|"]
    for H, P, tb, ts, th, sp in srows:
        lines.append(f"| {H} | {P} | {tb * 1e3:.1f} | {ts * 1e3:.1f} | {1 + ts / tb:.2f} | "
                     f"{th * 1e3:.1f} | {'; '.join(sp)} |")
    lines += ["", "| process | wall (s) |", "|---|---|"]
    lines += [f"| `{label}` | {t:.2f} |" for label, t, _ in prows]
    if not args.no_write:
        key = "bench_core_stability" + ("_busy" if args.busy else "") + \
            ("_1thread" if args.one_thread else "")
        write_section(key, "\n".join(lines))
    if args.only_stability:
        return
    system = anm.load_system(SYSTEM)
    rows = []
    for H in args.harmonics:
        t0 = time.perf_counter()
        b = anm.continuation(system, harmonics=H)
        cold = time.perf_counter() - t0
        walls = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            b = anm.continuation(system, harmonics=H)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        size = b.points.shape[1]
        lu = time_lu(size - 1 + 1, args.repeats)
        steps = len(b.steps)
        per_step = wall / steps
        rows.append((H, size, steps, b.stats["newton_corrections"], cold, wall, per_step, lu,
                     per_step / lu, [f["param"] for f in b.folds()]))
        print(f"H={H:4d} size={size:5d} steps={steps:3d} corrections={rows[-1][3]} "
              f"cold={cold:.2f}s warm={wall * 1e3:.1f}ms per-step={per_step * 1e3:.2f}ms "
              f"LU={lu * 1e3:.3f}ms ratio={per_step / lu:.1f}", flush=True)
    lines = ["## Core engine: Duffing branch (`benchmarks/bench_core.py`)", "",
             f"Machine: {machine()}.", "",
             "`systems/duffing.yaml` (omega 0.5 -> 1.6, both folds), order 20, tolerance 1e-8. "
             "Warm = median of "
             f"{args.repeats} runs after a compiling run; cold = first call in the process "
             "(JIT included). LU = one `scipy.linalg.lu_factor` of a dense matrix of the "
             "Jacobian's size, measured in the same run; ratio = (time per step) / LU.", "",
             "| H | unknowns | steps | Newton corrections | cold (s) | warm branch (ms) | per step (ms) | one LU (ms) | per step / LU | folds (omega) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for H, size, steps, corr, cold, wall, ps, lu, ratio, folds in rows:
        lines.append(f"| {H} | {size} | {steps} | {corr} | {cold:.2f} | {wall * 1e3:.1f} | "
                     f"{ps * 1e3:.2f} | {lu * 1e3:.3f} | {ratio:.1f} | "
                     f"{', '.join(f'{f:.9f}' for f in folds)} |")
    if not args.no_write:
        write_section("bench_core", "\n".join(lines))
        print("updated benchmarks/RESULTS.md")


if __name__ == "__main__":
    main()
