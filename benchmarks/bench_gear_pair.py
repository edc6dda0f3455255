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
  (`scipy.linalg.lu_factor`) of the full HBM Jacobian at a branch point.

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
from anm.continuation import harmonic_balance  # noqa: E402
from anm.hbm import HarmonicBalance, jacobian_matrix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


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
    # the dense path on the same problem
    full = HarmonicBalance.build(qs, 400)
    Kf = np.vstack([np.asarray(jax.jit(jacobian_matrix)(full.ops, jnp.asarray(b.points[k]))),
                    np.asarray(b.steps[k].derivative(0.0))[None]])
    t_dense = best_of(lambda: scipy.linalg.lu_factor(Kf, check_finite=False), 2)
    del Kf
    bf, t_full_step, _ = time_per_step(system, solver="full", max_steps=full_steps)
    return dict(level=level, n=hb.n, lattice=hb.size, full=full.size, steps=len(b.steps),
                branch=t_branch, step=t_step, lu=t_lu, asm_lu=t_asm_lu, dense=t_dense,
                full_step=t_full_step, solver=b.stats["solver"], status=b.status,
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
            "LU | step / (assembly + LU) | dense path: per step [s] | one dense LU of the full "
            "Jacobian [s] | dense LU / step | dense step / step |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        name = {"torsional": "torsional (1 DOF)", "lateral": "4-DOF (eq. 34)"}[r["level"]]
        lines.append(
            f"| {name} | {r['n']} | {r['lattice']} / {r['full']} | {r['steps']} | "
            f"{r['branch']:.2f} | {1e3 * r['step']:.2f} | {1e3 * r['lu']:.3f} | "
            f"{1e3 * r['asm_lu']:.3f} | {r['step'] / r['lu']:.1f} | "
            f"{r['step'] / r['asm_lu']:.1f} | {r['full_step']:.2f} | {r['dense']:.2f} | "
            f"**{r['dense'] / r['step']:.0f}** | {r['full_step'] / r['step']:.0f} |")
    table = "\n".join(lines)
    print(table)
    folds = "; ".join(f"{r['level']}: {r['folds']}" for r in rows)
    print("folds [rpm]:", folds)
    if args.no_write:
        return
    within = (", within 2 times" if rows[-1]["step"] <= 2 * rows[-1]["asm_lu"]
              else ", not within 2 times")
    write_section("Gear pair H = 400", f"""## The thesis' gear pair at 400 shaft harmonics (`benchmarks/bench_gear_pair.py`)

Table 1 pair (`systems/trains/table1_pair.yaml`), `fundamental: shaft`, `harmonics: 400`
(8 mesh harmonics, the thesis' setting), branch 1000-12000 rpm, order 20, tolerance 1e-8.
Warm, in one process (the lattice branch: medians of 7 runs). Machine: {machine()}.

Solver chosen (`solver: auto`), as the summary says: "{rows[-1]['solver']}".

{table}

Reading: every excitation is a mesh harmonic, so the harmonics that are not multiples of 50 stay
exactly zero on the branch and the Jacobian is block diagonal by residue classes mod 50; the
ANM step needs only the class-0 block. A step is then **{rows[-1]['dense'] / rows[-1]['step']:.0f}
times** below one dense LU of the full 4-DOF Jacobian and {rows[-1]['full_step'] / rows[-1]['step']:.0f}
times below a step of the dense path. It is {rows[-1]['step'] / rows[-1]['asm_lu']:.1f} times
the assembly and factorisation of that block{within}: at {rows[-1]['lattice']}
unknowns the LU is a fraction of a millisecond and the fixed costs of a step weigh (the 19
Taylor orders' back-substitutions and products, tens of microseconds each in XLA on this CPU;
the driver's share is small, as one kernel call chains the steps of about 50 ms). On the dense path the step is {rows[-1]['full_step'] / rows[-1]['dense']:.2f}
dense LUs. Folds [rpm]: {folds}.
""")


if __name__ == "__main__":
    main()
