"""Where does a sparse LU beat the dense one?  SuperLU against the dense LU on our Jacobians.

For the systems that take the dense path (no harmonic lattice): the pump, gear chains, the
gear pair at the mesh fundamental.  The step matrix [J; t] at a branch point is factored by
`scipy.linalg.lu_factor` (dense LAPACK) and by `scipy.sparse.linalg.splu` (SuperLU, COLAMD
ordering), each then solving the order+1 systems a step of order 20 needs.  Measured side by
side in one process; the sparse times include neither the conversion to CSC nor a host round
trip, so they favour the sparse path.

    python benchmarks/bench_sparse_lu.py [--no-write]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402
from anm import gears, pump  # noqa: E402
from anm.continuation import harmonic_balance, solve_start  # noqa: E402
from anm.sparse import SPARSE_MAX_DENSITY, SPARSE_MIN_SIZE  # noqa: E402
from bench_scaling import chain  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SOLVES = 20          # the back-substitutions of a step of order 20


def best(fn, repeat=3):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def step_matrix(system, random_point=False):
    """[J; t] at the start point of `system` (or at a random point)."""
    s = system.continuation
    hb = harmonic_balance(anm.build(system, s.parameter), system.harmonics, s.solver,
                          system.initial_guess)
    if random_point:
        U = np.random.default_rng(1).normal(size=hb.size)
    else:
        U, _ = solve_start(hb, s, system.initial_guess, None)
    # J's structural nonzeros, as anm.sparse gathers them (the dense J also holds the
    # projection's round-off, 1e-17 entries where a multiplier lacks harmonics)
    J = hb.jacobian_pattern.matrix(hb.ops, U).toarray()
    # the border the step uses: the unit tangent there (J t = 0), a dense row
    e = np.zeros(hb.size)
    e[-1] = 1.0
    t = np.linalg.solve(np.vstack([J, e[None]]), e)
    return np.vstack([J, t[None] / np.linalg.norm(t)])


def measure(name, K):
    n = K.shape[0]
    b = np.random.default_rng(0).normal(size=n)
    t_dense = best(lambda: scipy.linalg.lu_factor(K, check_finite=False))
    f = scipy.linalg.lu_factor(K, check_finite=False)
    t_dsolve = best(lambda: [scipy.linalg.lu_solve(f, b, check_finite=False)
                             for _ in range(SOLVES)]) / SOLVES
    Ks = scipy.sparse.csc_matrix(K)
    t_sparse = best(lambda: scipy.sparse.linalg.splu(Ks, permc_spec="COLAMD"))
    sf = scipy.sparse.linalg.splu(Ks, permc_spec="COLAMD")
    t_ssolve = best(lambda: [sf.solve(b) for _ in range(SOLVES)]) / SOLVES
    err = np.linalg.norm(K @ sf.solve(b) - b) / np.linalg.norm(b)
    # bordering instead: the square J without the column c where the tangent is largest (regular
    # at regular points and simple folds), its SuperLU, and one more solve (J_c^-1 J[:, c]) to
    # eliminate the tangent row
    c = int(np.argmax(np.abs(K[-1])))
    Jc = scipy.sparse.csc_matrix(np.delete(K[:-1], c, axis=1))
    t_border = best(lambda: scipy.sparse.linalg.splu(Jc, permc_spec="COLAMD"))
    bf = scipy.sparse.linalg.splu(Jc, permc_spec="COLAMD")
    t_bsolve = best(lambda: [bf.solve(b[:-1]) for _ in range(SOLVES)]) / SOLVES
    dense = t_dense + SOLVES * t_dsolve
    sparse = t_sparse + SOLVES * t_ssolve
    border = t_border + (SOLVES + 1) * t_bsolve
    return dict(name=name, n=n, density=Ks.nnz / n**2, fill=(sf.L.nnz + sf.U.nnz) / Ks.nnz,
                bfill=(bf.L.nnz + bf.U.nnz) / Jc.nnz, t_dense=t_dense, t_sparse=t_sparse,
                t_dsolve=t_dsolve, t_ssolve=t_ssolve, dense=dense, sparse=sparse,
                border=border, err=err)


def cases():
    for g in (9, 17):
        yield f"chain of {g} gears (torsional, H = 8)", chain(g), False
    tr = gears.load_train(ROOT / "systems/trains/table1_pair.yaml")
    yield ("gear pair (Table 1, torsional, mesh fundamental, H = 100)",
           gears.model(tr, level="torsional", harmonics=100).system, False)
    pm = pump.PumpModel(pump.load(ROOT / "systems/pump/axial_piston_9.yaml"), 100e5)
    # the pump's start needs an RK4 steady state; the sparsity pattern and the costs do not
    # depend on the point, so a random one serves
    yield "axial piston pump (100 bar)", pm.system, True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for name, system, random_point in cases():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            K = step_matrix(system, random_point=random_point)
        r = measure(name, K)
        print(r, flush=True)
        rows.append(r)
    lines = ["| system | unknowns | nonzeros | SuperLU fill (L + U) / nonzeros: [J; t] / J "
             "bordered | dense LU [ms] | SuperLU [ms] | one dense solve [ms] | one SuperLU "
             f"solve [ms] | LU + {SOLVES} solves: dense [ms] | SuperLU of [J; t] [ms] | "
             "SuperLU bordered [ms] | dense / SuperLU of [J; t] | dense / SuperLU bordered |",
             "|" + "---|" * 13]
    for r in rows:
        lines.append(f"| {r['name']} | {r['n']} | {100 * r['density']:.1f} % | {r['fill']:.1f} / "
                     f"{r['bfill']:.1f} | {1e3 * r['t_dense']:.1f} | {1e3 * r['t_sparse']:.1f} | "
                     f"{1e3 * r['t_dsolve']:.2f} | {1e3 * r['t_ssolve']:.2f} | "
                     f"{1e3 * r['dense']:.1f} | {1e3 * r['sparse']:.1f} | "
                     f"{1e3 * r['border']:.1f} | {r['dense'] / r['sparse']:.2f} | "
                     f"{r['dense'] / r['border']:.2f} |")
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return
    gains = {r["name"]: r["dense"] / r["border"] for r in rows}
    write_section("Sparse LU", f"""## Sparse LU against the dense LU (`benchmarks/bench_sparse_lu.py`)

The step matrix [J; t] of the systems without a harmonic lattice, at a branch point, factored
and solved {SOLVES} times (a step of order {SOLVES}) by the dense LU and by SuperLU
(`scipy.sparse.linalg.splu`, COLAMD), both on the host in one process, the sparse side not
charged for the conversion to CSC. "Bordered" is what `anm.sparse` does: SuperLU of J without
the column where the tangent is largest, then one elimination of the tangent row.
Machine: {machine()}.

{table}

Reading: the harmonic balance fills each coupled (equation, unknown) pair with a dense block of
(2H+1)^2, and the tangent row of [J; t] is dense: with it, SuperLU's fill-in grows with the
system (up to {max(r['fill'] for r in rows):.0f} times the nonzeros) and its gain fades (dense /
SuperLU {min(r['dense'] / r['sparse'] for r in rows):.1f} to {max(r['dense'] / r['sparse'] for r in rows):.1f}). Bordered, it is
{max(gains.values()):.1f} times faster at best (chains of gears, block tridiagonal; the pump
{list(gains.values())[-1]:.1f} times) and slower on the gear pair, whose blocks cover 45 % of the
Jacobian. Hence `solver: auto`: the sparse LU from {SPARSE_MIN_SIZE} unknowns with at most
{100 * SPARSE_MAX_DENSITY:.0f} % of the entries nonzero, the dense path otherwise (whole steps
and branches: "Scaling").
""")


if __name__ == "__main__":
    main()
