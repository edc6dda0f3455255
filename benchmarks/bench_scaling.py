"""Scaling of the ANM continuation: time per step and per branch against the harmonic count H
and against the number of gears of a chain, with fitted exponents, and the ratio of a step to
one dense LU of the same size.

Gear pair: thesis Table 1, torsional, mesh fundamental, H = 5 .. 400 mesh harmonics (x 50 for
shaft harmonics).  Chains: 2 .. 17 identical gears (Table 3's first gear data, ISO stiffness
wave), gear 1 on a shaft to the motor, a load on the last, torsional, H = 8.  The time per step
is that of a short warm continuation (compiled once before), from its first step's end to its
last's, for `solver: auto` and, where auto takes the sparse LU, for the dense path beside it; the branch time is a whole warm continuation over the model's speed range, start point
included (up to --branch-max unknowns: beyond, a branch takes minutes).

    python benchmarks/bench_scaling.py [--harmonics H ...] [--gears N ...] [--no-write]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, time_per_step, write_section  # noqa: E402
from anm import gears  # noqa: E402
from anm.sparse import (SPARSE_CONDENSED_SHARE, SPARSE_LARGE_SIZE,  # noqa: E402
                        SPARSE_MAX_DENSITY, SPARSE_MIN_SIZE, SPARSE_SMALL_DENSITY)

ROOT = Path(__file__).resolve().parents[1]


def branch_time(system, **kw):
    """(wall time, steps) of the whole branch, warm: the second of two runs (the first compiles
    what the short runs of time_per_step did not reach, such as the end's Newton)."""
    anm.continuation(system, **kw)
    t0 = time.perf_counter()
    b = anm.continuation(system, **kw)
    return time.perf_counter() - t0, len(b.steps)


def lu_time(n, repeats=3):
    A = np.random.default_rng(0).normal(size=(n, n))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        scipy.linalg.lu_factor(A, check_finite=False)
        ts.append(time.perf_counter() - t0)
    return min(ts)


def chain(n):
    g = {"mass": 0.12, "inertia": 8.49e-5, "teeth": 25, "module": 3e-3, "pressure_angle": 20}
    d = {"name": f"chain{n}", "model": "torsional", "fundamental": "mesh", "harmonics": 8,
         "speed": {"gear": "g1", "rpm": [1000, 1500]},
         "gears": {f"g{i}": dict(g) for i in range(1, n + 1)},
         "meshes": [{"gears": [f"g{i}", f"g{i + 1}"], "backlash": 20e-6, "damping": 300,
                     "stiffness": {"iso6336": {"face_width": 0.015}, "terms": 4}}
                    for i in range(1, n)],
         "links": [{"gears": ["g1", "motor"], "stiffness": 1e4, "damping": 1.0}],
         "torques": {f"g{n}": {"mean": 50 if n % 2 == 0 else -50}}}   # a load: opposes g_n
    return gears.model(gears.train_from_dict(d)).system


def fit(x, y):
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--harmonics", type=int, nargs="*", default=[5, 10, 25, 50, 100, 200, 400])
    ap.add_argument("--gears", type=int, nargs="*", default=[2, 3, 5, 9, 13, 17])
    ap.add_argument("--branch-max", type=int, default=1500,
                    help="largest system (unknowns) whose whole branch is timed")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    tr = gears.load_train(ROOT / "systems/trains/table1_pair.yaml")

    def measure(system, **kw):
        big = n_guess(system) > 2500
        b, per, _ = time_per_step(system, repeats=1 if big else 3, max_steps=4 if big else 6,
                                  **kw)
        n = b.points.shape[1]
        br, steps = branch_time(system, **kw) if n <= args.branch_max else (None, None)
        return n, per, lu_time(n), br, steps, b.stats["solver"]

    def both(x, system, rows, other):
        """`auto`, and from SPARSE_MIN_SIZE unknowns the other path beside it (the dense one
        where `auto` is sparse, the sparse one where it is dense)."""
        rows.append((x, *measure(system)))
        sparse = rows[-1][-1].startswith("sparse")
        other.append(measure(system, solver="full" if sparse else "sparse")
                     if rows[-1][1] >= SPARSE_MIN_SIZE else None)
        print(rows[-1], other[-1], flush=True)

    rows_h, other_h, rows_g, other_g = [], [], [], []
    for H in args.harmonics:
        both(H, gears.model(tr, harmonics=H, fundamental="mesh").system, rows_h, other_h)
    for n_g in args.gears:
        both(n_g, chain(n_g), rows_g, other_g)

    def br(b, steps):
        return "- | -" if b is None else f"{b:.2f} | {steps}"

    def fits(x, rows, col):
        pts = [(a, r[col]) for a, r in zip(x, rows) if r[col] is not None][-4:]
        return fit([p[0] for p in pts], [p[1] for p in pts])

    def kind(solver):
        return "sparse" if solver.startswith("sparse") else "dense"

    head = ("solver (`auto`) | time per ANM step [s] | one dense LU [s] | step / LU | branch "
            "[s] | branch steps | the other path: solver | time per step [s] | branch [s] | "
            "other / auto: step | branch |")

    def table(first, rows, other):
        t = [f"| {first} | HBM unknowns | {head}", "|" + "---|" * 13]
        for (x, n, p, lu, b, k, sol), d in zip(rows, other):
            if d is None:
                rest = "- | - | - | - | -"
            else:
                rest = (f"{kind(d[5])} | {d[1]:.4f} | {'-' if d[3] is None else f'{d[3]:.2f}'} | "
                        f"**{d[1] / p:.1f}** | "
                        f"{'-' if d[3] is None or b is None else f'{d[3] / b:.1f}'}")
            t.append(f"| {x} | {n} | {kind(sol)} | {p:.4f} | "
                     f"{lu:.4f} | {p / lu:.1f} | {br(b, k)} | {rest} |")
        return "\n".join(t)

    def dense_of(rows, other):
        """The dense path's rows (time per step in column 1)."""
        return [r[1:] if kind(r[-1]) == "dense" else d for r, d in zip(rows, other)]

    size_h = [r[1] for r in rows_h]
    text = (
        "Gear pair (Table 1, torsional, mesh fundamental), against H (the shaft harmonics are "
        "50 H):\n\n" + table("mesh harmonics H", rows_h, other_h)
        + "\n\nFitted over the last four points: time per step ~ "
        f"unknowns^{fits(size_h, rows_h, 2):.2f} (dense path: unknowns^"
        f"{fits(size_h, dense_of(rows_h, other_h), 1):.2f}; dense LU: unknowns^"
        f"{fits(size_h, rows_h, 3):.2f}); branch ~ unknowns^{fits(size_h, rows_h, 4):.2f}.\n\n"
        "Chains of 2-17 gears (torsional, 8 mesh harmonics), against the number of gears:\n\n"
        + table("gears", rows_g, other_g) + "\n\nFitted over the last four points: time per "
        f"step ~ gears^{fits([r[0] for r in rows_g], rows_g, 2):.2f}; branch ~ gears^"
        f"{fits([r[0] for r in rows_g], rows_g, 4):.2f}.")
    print(text)
    if not args.no_write:
        write_section("Scaling", f"""## Scaling in H and in the number of gears (`benchmarks/bench_scaling.py`)

Machine: {machine()}.
These systems have no harmonic lattice (mesh fundamental). `solver: auto` takes the sparse LU
(anm.sparse, on the host) where the size and the structural density of the Jacobian make it pay
(`anm.sparse.sparse_pays`: from {SPARSE_MIN_SIZE} unknowns at most {100 * SPARSE_SMALL_DENSITY:.0f} % nonzero or
condensed onto at most {100 * SPARSE_CONDENSED_SHARE:.0f} % of the unknowns, from {SPARSE_LARGE_SIZE} at most
{100 * SPARSE_MAX_DENSITY:.0f} % nonzero), else the dense path: one LU of the full Jacobian, then the
Taylor orders, compiled (where the step is cheap, one kernel call chains several steps). The
gear pair's Jacobian is 9-15 % nonzero (a few dense blocks: the backlash's auxiliaries), the
chains' 2-10 % (block tridiagonal). From {SPARSE_MIN_SIZE} unknowns the other path is timed
beside `auto` (`solver: full` where `auto` is sparse, `solver: sparse` where it is dense): the
measurements behind `sparse_pays`.

{text}
""")


def n_guess(system):
    return len(system.equations) * (2 * system.harmonics + 1)


if __name__ == "__main__":
    main()
