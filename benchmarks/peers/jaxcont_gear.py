"""jaxcont driver: the gear pair FRF as an algebraic continuation problem in jaxcont.

Run with the jaxcont venv's python.  The smoothed one-DOF gear pair (thesis eq. 26,
systems/gear_pair_natural.yaml; parameters in _folds.GEAR)

    x'' + 2 zeta x' + k(omega t) g(x) = F,   k = 1 + dk/pi sum_{j<=8} sin(j pi d)/j cos(j omega t),

omega 0.3 -> 1.5 from the static-like solution x = 1.47.  jaxcont continues equilibria
F(u, p) = 0 (its periodic-orbit problem is for autonomous orbits), so the harmonic-balance residual
is written here in JAX: u = (a0, a1..aH, b1..bH), x(t) = a0 + sum a_k cos k wt + b_k sin k wt,
p = omega, the force k(t) g(x(t)) by an AFT with NT = 256 samples per period (k sampled once on
the same grid; 512 samples move the folds by < 1e-10), the linear terms exactly.  jaxcont's
PseudoArclength continuation runs it, and its Fold event (sign change of the tangent's parameter
component, refined by jaxcont on the extended system) gives the folds.
Usage: python jaxcont_gear.py [H] [default|tight] [NT]
  default: ContinuationPar() defaults (ds 0.01, ds_max 0.1, newton_tol 1e-6), Fold event.
  tight:   ds_max 0.01, newton_tol 1e-10, max_steps 3000.
  NT:      optional override of the 256 AFT samples (a check that the folds do not move with it).
compute_stability=False in both (eigenvalues of the HB Jacobian are not Floquet stability).
"""
import sys
import time

import numpy as np

from _folds import GEAR as P, emit, folds_from_branch, gear_g, gear_k

H = int(sys.argv[1]) if len(sys.argv) > 1 else 30
MODE = sys.argv[2] if len(sys.argv) > 2 else "tight"

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import jaxcont as jc  # noqa: E402

NT = int(sys.argv[3]) if len(sys.argv) > 3 else 256
th = 2 * np.pi * np.arange(NT) / NT
k = np.arange(1, H + 1)
E = np.hstack([np.ones((NT, 1)), np.cos(np.outer(th, k)), np.sin(np.outer(th, k))])  # synthesis
Pm = np.linalg.pinv(E)                                                              # projection
KT = gear_k(th)                                                     # mesh stiffness at the samples
E, Pm, KT, kj = jnp.asarray(E), jnp.asarray(Pm), jnp.asarray(KT), jnp.asarray(k, dtype=float)
Z = P["zeta"]


def residual(u, omega, args):
    a, b = u[1:H + 1], u[H + 1:]
    w = kj * omega
    lin_a = -w**2 * a + 2 * Z * w * b
    lin_b = -w**2 * b - 2 * Z * w * a
    nl = Pm @ (KT * gear_g(E @ u, jnp))
    f = jnp.zeros(2 * H + 1).at[0].set(P["F"])
    return jnp.concatenate([jnp.zeros(1), lin_a, lin_b]) + nl - f


if MODE == "default":
    SET = jc.ContinuationPar(compute_stability=False)
else:
    SET = jc.ContinuationPar(ds=0.01, ds_max=0.01, newton_tol=1e-10, max_steps=3000,
                             compute_stability=False)


def run():
    om0 = P["omega_start"]
    u0 = np.zeros(2 * H + 1)
    u0[0] = P["x0"]
    prob = jc.bif_problem(residual, jnp.asarray(u0), om0)
    t0 = time.perf_counter()
    res = jc.continuation(prob, jc.PseudoArclength(), p_span=(om0, P["omega_end"]),
                          settings=SET, events=[jc.Fold()])
    jax.block_until_ready(res.branch.params)
    wall = time.perf_counter() - t0
    return res, wall


run()  # compile
res, wall = run()
om = np.asarray(res.branch.params)
amp = np.linalg.norm(np.asarray(res.branch.states), axis=1)
fev = [e for e in res.events if "fold" in e.kind.lower() or e.kind == "LP"]
ev = sorted([float(e.p) for e in fev], reverse=True)
conv = [bool((e.info or {}).get("converged", True)) for e in sorted(fev, key=lambda e: -e.p)]
parab = folds_from_branch(om, amp)
# a fold missed by jaxcont's Fold event (it has missed one in the Duffing case) would be taken from
# the parabola estimate, and the notes say which
extra = [f for f in parab if all(abs(f - g) > 1e-3 for g in ev)]
emit(sorted(ev + extra, reverse=True), wall, H,
     f"own HB residual (jnp, {NT} AFT samples for k(t) g(x)) in PseudoArclength, {MODE} "
     f"ContinuationPar (ds_max {SET.ds_max:g}, newton_tol {SET.newton_tol:g}), {len(om)} points, "
     f"branch end omega {om[-1]:.3f}; folds from jaxcont's Fold event "
     f"{[round(x, 9) for x in ev]} (refinement converged: {conv}); missed by the event, from "
     f"the parabola through the 3 points at the omega extremum: {[round(x, 9) for x in extra]}",
     points=len(om), settings=MODE, parabola=parab)
