"""ANM against a classical Newton pseudo-arclength predictor-corrector on the same HBM residual.

The predictor-corrector (written here, the textbook method of AUTO/MatCont/NLvib): tangent
predictor, Newton corrector on [R(U) = 0, t.(U - U_pred) = 0] -- anm's own compiled Newton
(`anm.newton.newton`, a lax.while_loop: one dispatch per step, the same residual, analytic
Jacobian and relative tolerance as the ANM's corrections) -- step adapted to the iteration
count.  Folds are located
on each step by the cubic Hermite interpolant of lambda(s) (values and tangents at both ends).

Equal accuracy: the predictor-corrector's largest step is halved until its folds agree with the
ANM folds to `--fold-tol` (the ANM folds agree with shooting to 1e-7, tests/); the time of that
run is compared with the ANM branch, both warm (compiled before), in the same process.

    python benchmarks/bench_predictor_corrector.py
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402
from anm.newton import newton  # noqa: E402
from anm.hbm import HarmonicBalance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def predictor_corrector(hb: HarmonicBalance, U0, end: float, ds_max: float, tol=1e-9,
                        max_steps=20000):
    """Branch points and fold parameters by Newton pseudo-arclength continuation."""
    n = hb.size
    R = jax.jit(hb.residual)
    J = jax.jit(hb.jacobian)

    @jax.jit
    def newton_step(U, t, Up):
        K = jnp.vstack([J(U), t[None, :]])
        rhs = jnp.concatenate([-R(U), jnp.atleast_1d(t @ (Up - U))])
        return U + jnp.linalg.solve(K, rhs)

    @jax.jit
    def tangent(U, t_old):
        K = jnp.vstack([J(U), t_old[None, :]])
        e = jnp.zeros(n).at[-1].set(1.0)
        t = jnp.linalg.solve(K, e)
        return t / jnp.linalg.norm(t)

    U = jnp.asarray(U0)
    t = tangent(U, jnp.zeros(n).at[-1].set(1.0))
    if t[-1] < 0:
        t = -t
    ds = ds_max / 4
    pts, folds, newton_its = [np.asarray(U)], [], 0
    for _ in range(max_steps):
        Up = U + ds * t
        # the corrector: anm's compiled Newton (one dispatch per step, like the ANM kernel)
        V, it, res = newton(hb.ops, Up, t, tol, 8)
        it, res = int(it), float(res)
        newton_its += it
        ok = np.isfinite(res) and res <= tol
        if not ok:
            ds /= 2
            if ds < 1e-9:
                raise RuntimeError("predictor-corrector: step collapsed")
            continue
        t_new = tangent(V, t)
        # fold inside the step: dlambda/ds changes sign; Hermite cubic of lambda(s)
        l0, l1, d0, d1 = float(U[-1]), float(V[-1]), float(t[-1]) * ds, float(t_new[-1]) * ds
        if d0 * d1 < 0:
            # derivative of the Hermite cubic in x in [0, 1]: a x^2 + b x + c
            a = 3 * (2 * l0 - 2 * l1 + d0 + d1)
            b = 2 * (-3 * l0 + 3 * l1 - 2 * d0 - d1)
            c = d0
            roots = np.roots([a, b, c]) if abs(a) > 1e-300 else np.array([-c / b])
            x = [r.real for r in roots if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
            if x:
                x = x[0]
                h00, h10 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x
                h01, h11 = -2 * x**3 + 3 * x**2, x**3 - x**2
                folds.append(h00 * l0 + h10 * d0 + h01 * l1 + h11 * d1)
        U, t = V, t_new
        pts.append(np.asarray(U))
        if it <= 2:
            ds = min(ds * 1.5, ds_max)
        elif it >= 5:
            ds /= 1.5
        if float(U[-1]) >= end:
            break
    return np.array(pts), folds, newton_its


def case(name, system, fold_tol, repeats):
    b = anm.continuation(system)          # compile
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        b = anm.continuation(system)
        walls.append(time.perf_counter() - t0)
    t_anm = statistics.median(walls)
    ref = sorted(f["param"] for f in b.folds())
    hb = HarmonicBalance.build(anm.build(system), system.harmonics)
    U0 = b.points[0]
    end = system.continuation.end
    ds = 0.5
    while True:
        predictor_corrector(hb, U0, end, ds)             # compile / warm
        t0 = time.perf_counter()
        pts, folds, its = predictor_corrector(hb, U0, end, ds)
        t_pc = time.perf_counter() - t0
        err = (max(abs(a - c) for a, c in zip(sorted(folds), ref))
               if len(folds) == len(ref) else np.inf)
        if err <= fold_tol or ds < 1e-4:
            break
        ds /= 2
    return {"case": name, "size": hb.size, "anm_steps": len(b.steps), "anm_s": t_anm,
            "pc_points": len(pts) - 1, "pc_newton": its, "pc_s": t_pc, "ds_max": ds,
            "fold_err": err, "ratio": t_pc / t_anm}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fold-tol", type=float, default=1e-6)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    from anm import gears

    duffing = anm.load_system(ROOT / "systems" / "duffing.yaml").replace(harmonics=15)
    gm = gears.model(gears.load_train(ROOT / "systems/trains/table1_pair.yaml"), harmonics=16,
                     fundamental="mesh")
    gear = gm.system.replace(continuation={"end": float(gm.omega(6000))})
    rows = [case("Duffing, H = 15", duffing, args.fold_tol, args.repeats),
            case("gear pair (Table 1, torsional), H = 16 mesh harmonics, 1000-6000 rpm", gear,
                 args.fold_tol, args.repeats)]
    lines = ["| case | HBM unknowns | ANM steps | ANM [s] | PC points | PC Newton iterations | "
             "PC [s] | PC max step | PC fold error | PC / ANM |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['size']} | {r['anm_steps']} | {r['anm_s']:.3f} | "
                     f"{r['pc_points']} | {r['pc_newton']} | {r['pc_s']:.3f} | {r['ds_max']:.3g} | "
                     f"{r['fold_err']:.1e} | **{r['ratio']:.1f}** |")
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section("ANM vs Newton predictor-corrector", f"""Both continue the same compiled
HBM residual with the same analytic Jacobian, warm, in one process; the predictor-corrector's
step is refined until its folds agree with the ANM folds to {args.fold_tol:g}.
`python benchmarks/bench_predictor_corrector.py`. Machine: {machine()}.

{text}
""")


if __name__ == "__main__":
    main()
