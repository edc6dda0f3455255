"""Hill's method and the special points: the eigenproblem as `anm` solves it, against the QZ of
the whole pencil, and on one BLAS thread against the libraries' own thread setting.

For each system, at points spread over its branch (warm, in one process, the variants
interleaved, medians):

- QZ: `scipy.linalg.eig` of Hill's pencil (J, B), as `anm` solved it before `hill_eig`;
- `hill_eig` (the algebraic unknowns eliminated) with numpy's and scipy's OpenBLAS on their
  default threads;
- `hill_eig` on one BLAS thread (`anm.stability.blas_threads`: what `floquet` does below
  `ONE_BLAS_THREAD_BELOW` unknowns);

and the special points of the whole branch (`anm.stability.special_points`: Hill's problems at
four samples per step and in the root finding), with and without the one-thread setting.  The pencils are the ones `floquet` builds (captured from it).

    python benchmarks/bench_stability.py [--no-write]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402
from anm import stability  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ("duffing.yaml", "nlvib_2dof.yaml", "gear_pair_natural.yaml", "gear_pair.yaml")
POINTS = 8


def pencils(branch, k):
    """The (J, B, size) of Hill's problems at k points spread over `branch`, from floquet."""
    seen, solve = [], stability.hill_eig

    def capture(J, B, size):
        seen.append((J.copy(), B.copy(), size))
        return solve(J, B, size)

    stability.hill_eig = capture
    try:
        for i in np.linspace(0, len(branch) - 1, k).astype(int):
            stability.floquet(branch, branch.points[i])
    finally:
        stability.hill_eig = solve
    return seen


def interleaved(fns, repeat):
    """Median wall time of each function, the functions called in turn `repeat` times."""
    times = [[] for _ in fns]
    for f in fns:
        f()
    for _ in range(repeat):
        for t, f in zip(times, fns):
            t0 = time.perf_counter()
            f()
            t.append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


BOUND = stability.ONE_BLAS_THREAD_BELOW


def one_thread(flag):
    """Set whether Hill's problems take one BLAS thread (anm's bound) or the libraries'."""
    stability.ONE_BLAS_THREAD_BELOW = BOUND if flag else 0


def case(name, repeat):
    b = anm.continuation(anm.load_system(ROOT / "systems" / name), progress=False)
    ps = pencils(b, POINTS)
    n = ps[0][0].shape[0]

    def each(fn):
        return lambda: [fn(J, B, size) for J, B, size in ps]

    def hill_one(J, B, size):
        with stability.blas_threads(J.shape[0]):
            stability.hill_eig(J, B, size)

    qz, dflt, one = interleaved([each(lambda J, B, s: scipy.linalg.eig(J, B)),
                                 each(stability.hill_eig), each(hill_one)], repeat)

    def special(flag):
        def run():
            one_thread(flag)
            return stability.special_points(b)       # not Branch.special_points: cached
        return run

    sp_default, sp_one = interleaved([special(False), special(True)], 2)
    one_thread(True)
    kinds = [p["kind"] for p in stability.special_points(b)]
    return dict(system=name, unknowns=n, points=len(ps), qz=qz / len(ps), default=dflt / len(ps),
                one=one / len(ps), sp_default=sp_default, sp_one=sp_one,
                special=", ".join(f"{kinds.count(k)} {k}" for k in dict.fromkeys(kinds)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--repeat", type=int, default=6)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")      # Hill's selection warnings: not what is timed here
    rows = [case(s, args.repeat) for s in SYSTEMS]
    for r in rows:
        print(r)
    table = ["| system | Hill unknowns | QZ of the pencil [ms] | hill_eig, default BLAS threads "
             "[ms] | hill_eig, one BLAS thread [ms] | QZ / anm | default / one thread | "
             "special points, default threads [s] | special points, one thread [s] | "
             "default / one thread | special points found |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {r['system']} | {r['unknowns']} | {r['qz'] * 1e3:.1f} | "
                     f"{r['default'] * 1e3:.1f} | {r['one'] * 1e3:.1f} | "
                     f"**{r['qz'] / r['one']:.1f}** | {r['default'] / r['one']:.1f} | "
                     f"{r['sp_default']:.2f} | {r['sp_one']:.2f} | "
                     f"**{r['sp_default'] / r['sp_one']:.1f}** | {r['special'] or '-'} |")
    body = f"""## Hill's method and special points (`benchmarks/bench_stability.py`)

Machine: {machine()}.

Per Hill problem, the medians of {args.repeat} interleaved runs over {POINTS} points spread over
each branch (the pencils `floquet` builds); the special points of the whole branch: medians of
2 interleaved runs. "QZ"
is the generalised eigenproblem of the whole pencil (`scipy.linalg.eig(J, B)`); "anm" is
`hill_eig` on one BLAS thread, what `floquet` runs below
{stability.ONE_BLAS_THREAD_BELOW} unknowns.

{chr(10).join(table)}

Reading: numpy and scipy each bundle an OpenBLAS with its own threads. Hill's method mixes the
two, and at these sizes one library's idle threads spin while the other works; one thread
avoids that. The eigenvalues are the same (the tests compare `hill_eig` with the QZ to 1e-10).
"""
    print(body)
    if not args.no_write:
        write_section("Stability", body)


if __name__ == "__main__":
    main()
