"""The thesis' gear pair (Table 1) at its own setting: 400 harmonics of the shaft frequency.

Every excitation of the pair is a harmonic of the mesh frequency (50 x the shaft's), so the
default solver (`solver: auto`) solves the harmonic lattice 0, 50, ..., 400 only: the class-0
block of a Jacobian that is block diagonal by residue classes (anm.hbm.lattice).  Measured side
by side, warm, in one process, for the torsional model and the 4-DOF model (eq. 34: rotation and
line-of-action displacement of each gear):

- the whole branch 1000-12000 rpm on the lattice, and its time per ANM step;
- one factorisation of the Jacobian as the step assembles it (`[J; t]` of the lattice, the
  kernel's own `jax.scipy.linalg.lu_factor`, and assembly + factorisation);
- the dense path (`solver: full`): its time per step over a few steps, and one dense LU
  (`scipy.linalg.lu_factor`) of the full HBM Jacobian at a branch point;
- the sparse path on the full balance (`solver: sparse`): its time per step (7 steps), and its
  own factorisation (the condensed or the bordered LU, as `Pattern.factor` chooses) at that
  point (median of 5).

    python benchmarks/bench_gear_pair.py [--no-write] [--full-steps N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, time_per_step, write_section  # noqa: E402
from anm import gears  # noqa: E402
from anm.problem import harmonic_balance  # noqa: E402
from anm.hbm import HarmonicBalance, jacobian_matrix  # noqa: E402
from anm.sparse import BorderedLU, CondensedLU, jacobian_pattern  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPARSE_STEPS = 8        # steps of the sparse path timed (the first one's end to the last's)


def best_of(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def case(level, full_steps):
    tr = gears.load_train(ROOT / "systems/trains/table1_pair.yaml")
    m = gears.model(tr, level=level, harmonics=400, fundamental="shaft")
    system = m.system
    b, t_step, t_branch = time_per_step(system, repeats=7)
    qs = anm.build(system, system.continuation.parameter)
    hb = harmonic_balance(qs, 400)
    k = len(b.steps) // 2
    U = jnp.asarray(hb.compress(b.points[k]))
    t = b.steps[k].derivative(0.0)
    t = jnp.asarray(hb.compress(t / np.linalg.norm(t)))
    assemble = jax.jit(lambda ops, U, t: jnp.vstack([jacobian_matrix(ops, U), t[None]]))
    lu = jax.jit(jax.scipy.linalg.lu_factor)
    K = assemble(hb.ops, U, t)
    lu(K)
    t_lu = best_of(lambda: lu(K), 200)
    t_asm_lu = best_of(lambda: lu(assemble(hb.ops, U, t)), 200)
    # the back-substitutions a step cannot avoid: the tangent's and one per Taylor order
    # (order + 1 - 1 of them), chained as in the kernel, with that LU
    order = system.continuation.order
    solves = jax.jit(lambda f, b: jax.lax.fori_loop(
        0, order, lambda i, x: jax.scipy.linalg.lu_solve(f, x) * 1e-3, b))
    factors = lu(K)
    solves(factors, U)
    t_solves = best_of(lambda: solves(factors, U), 200)
    # the dense path on the same problem
    full = HarmonicBalance.build(qs, 400)
    Kf = np.vstack([np.asarray(jax.jit(jacobian_matrix)(full.ops, jnp.asarray(b.points[k]))),
                    np.asarray(b.steps[k].derivative(0.0))[None]])
    t_dense = best_of(lambda: scipy.linalg.lu_factor(Kf, check_finite=False), 2)
    Kf = None                  # frees the dense matrix (hundreds of MB) before the dense steps
    bf, t_full_step, _ = time_per_step(system, solver="full", max_steps=full_steps)
    # the sparse path on the same full balance (`solver: sparse`): its step, and its own
    # factorisation (condensed or bordered, as Pattern.factor chooses) at the branch point
    _, t_sparse_step, _ = time_per_step(system, solver="sparse", max_steps=SPARSE_STEPS)
    hbs = harmonic_balance(qs, 400, "full")
    Uf = np.asarray(b.points[k])
    tf = np.asarray(b.steps[k].derivative(0.0))
    tf = tf / np.linalg.norm(tf)
    pattern = jacobian_pattern(hbs)
    Js = pattern.matrix(hbs.ops, Uf)
    pattern.factor(Js, tf)              # chooses the condensed or the bordered LU, as a branch does
    if pattern.condense:
        t_sparse_lu = best_of(lambda: CondensedLU(Js, tf, pattern.partition()), 5)
    else:
        pattern.bordered(Js, tf)
        t_sparse_lu = best_of(lambda: BorderedLU(Js, tf, *pattern.ordering[1:]), 5)
    return dict(level=level, n=hb.n, lattice=hb.size, full=full.size, steps=len(b.steps),
                branch=t_branch, step=t_step, lu=t_lu, asm_lu=t_asm_lu, solves=t_solves,
                order=order, dense=t_dense,
                full_step=t_full_step, sparse_step=t_sparse_step, sparse_lu=t_sparse_lu,
                density=pattern.density, factorisation=pattern.describe(),
                solver=b.stats["solver"], status=b.status,
                folds=[round(float(m.rpm(f["param"]))) for f in b.folds()])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--full-steps", type=int, default=3,
                    help="steps of the dense path to time (default 3)")
    args = ap.parse_args(argv)
    rows = []
    for level in ("torsional", "lateral"):
        r = case(level, args.full_steps)
        print(r, flush=True)
        rows.append(r)
    head = ("| model | unknowns | HBM unknowns: lattice / full | ANM steps | branch 1000-12000 rpm "
            "[s] | per step [ms] | LU of the lattice [J; t] [ms] | assembly + LU [ms] | step / "
            f"LU | step / (assembly + LU) | the step's {rows[0]['order']} back-substitutions [ms] | "
            "step / "
            "(assembly + LU + back-substitutions) | dense path: per step [s] | one dense LU of "
            "the full Jacobian [s] | dense LU / step | dense step / step | sparse path on the "
            "full balance: per step [s] | its factorisation [s] | step / factorisation | dense "
            "LU / sparse step |")
    lines = [head, "|" + "---|" * 20]
    for r in rows:
        name = {"torsional": "torsional (1 DOF)", "lateral": "4-DOF (eq. 34)"}[r["level"]]
        lines.append(
            f"| {name} | {r['n']} | {r['lattice']} / {r['full']} | {r['steps']} | "
            f"{r['branch']:.2f} | {1e3 * r['step']:.2f} | {1e3 * r['lu']:.3f} | "
            f"{1e3 * r['asm_lu']:.3f} | {r['step'] / r['lu']:.1f} | "
            f"{r['step'] / r['asm_lu']:.1f} | {1e3 * r['solves']:.3f} | "
            f"{r['step'] / (r['asm_lu'] + r['solves']):.2f} | {r['full_step']:.2f} | {r['dense']:.2f} | "
            f"**{r['dense'] / r['step']:.0f}** | {r['full_step'] / r['step']:.0f} | "
            f"{r['sparse_step']:.2f} | {r['sparse_lu']:.2f} | "
            f"{r['sparse_step'] / r['sparse_lu']:.2f} | {r['dense'] / r['sparse_step']:.1f} |")
    table = "\n".join(lines)
    print(table)
    folds = "; ".join(f"{r['level']}: {r['folds']}" for r in rows)
    print("folds [rpm]:", folds)
    if args.no_write:
        return
    r = rows[-1]
    floor = r["asm_lu"] + r["solves"]
    write_section("Gear pair H = 400", f"""## The thesis' gear pair at 400 shaft harmonics (`benchmarks/bench_gear_pair.py`)

Table 1 pair (`systems/trains/table1_pair.yaml`), `fundamental: shaft`, `harmonics: 400`
(8 mesh harmonics, the thesis' setting), branch 1000-12000 rpm, order {r['order']}, tolerance 1e-8.
Warm, in one process (the lattice branch: medians of 7 runs). Machine: {machine()}.

Solver chosen (`solver: auto`), as the summary says: "{r['solver']}".

{table}

Reading: every excitation is a mesh harmonic, so the harmonics that are not multiples of 50 stay
exactly zero on the branch and the Jacobian is block diagonal by residue classes mod 50; the
ANM step needs only the class-0 block. A step is then **{r['dense'] / r['step']:.0f}
times** below one dense LU of the full 4-DOF Jacobian and {r['full_step'] / r['step']:.0f}
times below a step of the dense path. It is {r['step'] / r['lu']:.1f} times the LU of that block
and {r['step'] / r['asm_lu']:.1f} times its assembly and LU: at {r['lattice']} unknowns the LU is
a fraction of a millisecond, and the {r['order']} back-substitutions that a step of order
{r['order']} needs (the tangent's and one per Taylor order, each waiting for the one before)
cost as much as the LU: {1e3 * r['solves']:.2f} ms with the kernel's own LAPACK triangular
solves, timed alone. Assembly, LU and back-substitutions are
{1e3 * floor:.2f} ms; the whole step is {r['step'] / floor:.2f} times that (the products of the
orders, the end point's residual, the driver's share). A step within 2 LUs is therefore out
of reach at this size: one back-substitution takes {1e6 * r['solves'] / r['order']:.0f} us
against {1e6 * r['lu']:.0f} us for the LU (LAPACK's triangular solves with one right-hand side
run far below their flop rate), so the {r['order']} of them and the assembly alone exceed one
LU. It would take triangular solves several times faster, or a much lower order (more steps
per branch). On the dense path the step is {r['full_step'] / r['dense']:.2f} dense LUs. Off the
lattice, on the sparse path (`solver: sparse`: the full balance's structural nonzeros,
{100 * r['density']:.1f} % of the 4-DOF Jacobian, {r['factorisation']}), the step is
{r['sparse_step'] / r['sparse_lu']:.2f} times its own factorisation and {r['dense'] / r['sparse_step']:.1f} times below a dense LU of the
full Jacobian; the lattice step is still {r['sparse_step'] / r['step']:.0f} times faster than that.
Folds [rpm]: {folds}.
""")


if __name__ == "__main__":
    main()
