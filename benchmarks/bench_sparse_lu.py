"""Where does a sparse LU beat the dense one?  SuperLU and the condensed LU against the dense LU.

For the systems without a harmonic lattice: the pump, gear chains, the
gear pair at the mesh fundamental.  The step matrix [J; t] at a branch point is factored by
`scipy.linalg.lu_factor` (dense LAPACK), by `scipy.sparse.linalg.splu` (SuperLU: of [J; t]
with COLAMD, and bordered as anm.sparse does, with COLAMD and with the column order anm
chooses) and by anm.sparse.CondensedLU (the Schur complement onto the dense blocks' unknowns),
each then solving the systems a step of order 20 needs.  Measured side by side in one process;
the sparse times include neither the conversion to CSC nor a host round trip, so they favour
the sparse path.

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
from anm.linsolve import SparseLU  # noqa: E402
from anm.newton import solve_start  # noqa: E402
from anm.problem import PeriodicProblem  # noqa: E402
from anm.sparse import (SPARSE_LARGE_SIZE, SPARSE_MAX_DENSITY, SPARSE_MIN_SIZE,  # noqa: E402
                        jacobian_pattern,
                        SPARSE_SMALL_DENSITY, SPARSE_CONDENSED_SHARE, BorderedLU,
                        CondensedLU)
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
    """J (sparse, in its pattern's layout) and the unit tangent t at the start point of
    `system` (or at a random point), and J's pattern."""
    s = system.continuation
    problem = PeriodicProblem.from_system(system, lattice=s.lattice)
    hb = problem.hb
    if random_point:
        U = np.random.default_rng(1).normal(size=hb.size)
    else:
        U, _ = solve_start(problem, SparseLU(), s.start, s.newton_tol, s.max_newton)
    # J's structural nonzeros, as anm.sparse gathers them (the dense J also holds the
    # projection's round-off, 1e-17 entries where a multiplier lacks harmonics)
    J = jacobian_pattern(hb).matrix(hb.ops, U)
    # the border the step uses: the unit tangent there (J t = 0), a dense row
    e = np.zeros(hb.size)
    e[-1] = 1.0
    t = np.linalg.solve(np.vstack([J.toarray(), e[None]]), e)
    return J, t / np.linalg.norm(t), jacobian_pattern(hb)


def measure(name, J, t, pattern):
    K = np.vstack([J.toarray(), t[None]])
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
    # bordering instead (anm.sparse.BorderedLU): the square J without the column c where the
    # tangent is largest (regular at regular points and simple folds), its SuperLU, and one
    # more solve (J_c^-1 J[:, c]) to eliminate the tangent row; with SuperLU's COLAMD, and
    # with the column order anm chooses (Pattern.bordered: the least fill of its candidates);
    # and the condensed LU where the pattern has one (Pattern.partition); Pattern.factor's
    # first call chooses between the bordered and the condensed by their time
    pattern.ordering = pattern.condense = None
    x = pattern.factor(J, t).solve(b)
    pattern.bordered(J, t)
    err = max(err, np.linalg.norm(K @ x - b) / np.linalg.norm(b))
    out = {}
    factorisations = [("colamd", lambda: BorderedLU(J, t, None, "COLAMD")),
                      ("anm", lambda: BorderedLU(J, t, *pattern.ordering[1:]))]
    partition = pattern.partition()
    if partition is not None:
        factorisations.append(("condensed", lambda: CondensedLU(J, t, partition)))
    for key, factorise in factorisations:
        t_factor = best(factorise)
        bf = factorise()
        t_bsolve = best(lambda: [bf.solve(b) for _ in range(SOLVES)]) / SOLVES
        err = max(err, np.linalg.norm(K @ bf.solve(b) - b) / np.linalg.norm(b))
        out[key] = t_factor + SOLVES * t_bsolve
        out[key + "_fill"] = bf.fill / J.nnz
    dense = t_dense + SOLVES * t_dsolve
    sparse = t_sparse + SOLVES * t_ssolve
    choice = "condensed" if pattern.condense else "anm"
    return dict(name=name, n=n, density=Ks.nnz / n**2, fill=(sf.L.nnz + sf.U.nnz) / Ks.nnz,
                t_dense=t_dense, t_sparse=t_sparse, t_dsolve=t_dsolve, t_ssolve=t_ssolve,
                dense=dense, sparse=sparse, ordering=pattern.ordering[0], err=err,
                condensed_onto=None if partition is None else partition.Dc.size,
                choice=choice, chosen=out[choice], **out)


def cases():
    for g in (9, 17):
        yield f"chain of {g} gears (torsional, H = 8)", chain(g), False
    tr = gears.load_train(ROOT / "systems/trains/table1_pair.yaml")
    for H in (100, 400):
        yield (f"gear pair (Table 1, torsional, mesh fundamental, H = {H})",
               gears.model(tr, level="torsional", harmonics=H).system, False)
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
            J, t, pattern = step_matrix(system, random_point=random_point)
        r = measure(name, J, t, pattern)
        print(r, flush=True)
        rows.append(r)
    lines = ["| system | unknowns | nonzeros | dense LU [ms] | one dense solve [ms] | dense: LU + "
             f"{SOLVES} solves [ms] | SuperLU of [J; t], COLAMD: LU + {SOLVES} solves [ms] | fill "
             "(L + U) / nonzeros | bordered, COLAMD [ms] | fill | bordered, anm's column order "
             "[ms] | fill | anm's order | condensed [ms] | onto unknowns | fill | anm's choice | "
             "dense / SuperLU of [J; t] | dense / bordered COLAMD | dense / bordered, anm's order "
             "| dense / condensed | dense / anm's choice |", "|" + "---|" * 21]
    for r in rows:
        cond = (f"{1e3 * r['condensed']:.1f} | {r['condensed_onto']} | {r['condensed_fill']:.1f}"
                if r["condensed_onto"] else "- | - | -")
        lines.append(f"| {r['name']} | {r['n']} | {100 * r['density']:.1f} % | "
                     f"{1e3 * r['t_dense']:.1f} | {1e3 * r['t_dsolve']:.2f} | "
                     f"{1e3 * r['dense']:.1f} | {1e3 * r['sparse']:.1f} | {r['fill']:.1f} | "
                     f"{1e3 * r['colamd']:.1f} | {r['colamd_fill']:.1f} | {1e3 * r['anm']:.1f} | "
                     f"{r['anm_fill']:.1f} | {r['ordering']} | {cond} | "
                     f"{'condensed' if r['choice'] == 'condensed' else 'bordered'} | "
                     f"{r['dense'] / r['sparse']:.2f} | {r['dense'] / r['colamd']:.2f} | "
                     f"{r['dense'] / r['anm']:.2f} | "
                     + (f"{r['dense'] / r['condensed']:.2f}" if r["condensed_onto"] else "-")
                     + f" | **{r['dense'] / r['chosen']:.2f}** |")
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return
    gains = [r["dense"] / r["chosen"] for r in rows]
    cond = [r for r in rows if r["condensed_onto"]]
    write_section("Sparse LU", f"""## Sparse LU against the dense LU (`benchmarks/bench_sparse_lu.py`)

The step matrix [J; t] of the systems without a harmonic lattice, at a branch point, factored
and solved {SOLVES} times (a step of order {SOLVES}) by the dense LU, by SuperLU
(`scipy.sparse.linalg.splu`) and by the condensed LU, all on the host in one process, the sparse
side not charged for the conversion to CSC. "Bordered" is what `anm.sparse.BorderedLU` does:
SuperLU of J without the column where the tangent is largest, then one elimination of the
tangent row; with SuperLU's COLAMD ordering, and with the column order `anm.sparse.Pattern`
chooses at a balance's first factorisation (the least fill among the variables' own order,
their reverse Cuthill-McKee order and COLAMD). "Condensed" is `anm.sparse.CondensedLU`, where
dense blocks hold most nonzeros: the Schur complement onto the dense blocks' unknowns (and the
tangent's row, the parameter's column), factored by LAPACK, the other unknowns inverted in their
independent blocks (harmonics of linear unknowns). anm's choice: the faster of the bordered and
the condensed LU, as `Pattern.factor` measures them at the first factorisation. Nonzeros: the
structural ones, which anm gathers (not the projection's 1e-17 round-off). Largest residual of
the solves: {max(r['err'] for r in rows):.0e}.
Machine: {machine()}.

{table}

Reading: each coupled (equation, unknown) block is dense where its multiplier is an unknown's
signal and banded where it is a known function (a mesh stiffness), and the tangent row of
[J; t] is dense: with it, SuperLU fills up to {max(r['fill'] for r in rows):.0f} times the
nonzeros; COLAMD breaks the dense blocks up and fills more. With anm's choice the factorisation
and its {SOLVES} solves are {min(gains):.1f} to {max(gains):.1f} times faster than the dense ones.
The condensed LU has a partition on {len(cond)} of the {len(rows)} systems (the chains too: their
backlash auxiliaries' blocks are most of the nonzeros); it wins where the dense blocks are large
(the gear pair: dense LU / condensed {", ".join(f"{r['dense'] / r['condensed']:.1f}" for r in cond if "pair" in r["name"])}), and loses on
the chains, whose Schur complement is block tridiagonal, not dense. `solver: auto` takes the
sparse path where whole steps gain (`anm.sparse.sparse_pays`: from {SPARSE_MIN_SIZE} unknowns at
most {100 * SPARSE_SMALL_DENSITY:.0f} % nonzero or condensed onto at most
{100 * SPARSE_CONDENSED_SHARE:.0f} % of the unknowns, from {SPARSE_LARGE_SIZE} at most
{100 * SPARSE_MAX_DENSITY:.0f} % nonzero), as measured on whole steps and branches in "Scaling": the step's
order loop runs on the host there, a few milliseconds a step.
""")


if __name__ == "__main__":
    main()
