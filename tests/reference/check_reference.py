"""Self-check of the shooting reference (not a pytest file).

Run from anywhere:  python tests/reference/check_reference.py [--no-crosscheck]

Prints the Duffing reference numbers (10 significant digits; 12 for the fold
curve's cusp) and the forced van der Pol's 1:1 resonance (12 digits, with three
other ways to the same point), compares them with published values, and (by default)
cross-checks the fold-based peak values against a plain 1-D maximisation along
the branch done with the generic physical-time shooting (periodic_orbit +
orbit_max / FFT).
"""

import math
import os
import sys
import time

import numpy as np
from scipy.optimize import brentq, minimize_scalar

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shooting as S  # noqa: E402

PUBLISHED = {
    (0.05, 1.0, 0.1): dict(folds=(1.2287354913, 1.1579517117), H1=0.814357, A=0.82626),
    (0.05, 1.0, 1.0): dict(folds=(3.0390547204, 1.6462496114), H1=3.24435, A=None),
}


def g10(x):
    return f"{x:.10g}"


def mults(mu):
    return "[" + ", ".join(
        (f"{m.real:.10g}" if abs(m.imag) < 1e-14 else f"{m.real:.10g}{m.imag:+.10g}j")
        for m in mu) + "]"


def branch_max_1d(zeta, gamma, F, omega0, y0, which):
    """Independent check: maximise along the branch with omega as parameter."""
    state = {"y": np.array(y0, float)}

    def val(om):
        rhs = S.duffing_rhs(zeta, gamma, F, om)
        T = 2 * math.pi / om
        y, _ = S.periodic_orbit(rhs, state["y"], T, jac=S.duffing_jac(zeta, gamma, F, om))
        state["y"] = y
        if which == "A":
            return S.orbit_max(rhs, y, T)[0]
        c = S.fourier_coefficients(S.orbit_samples(rhs, y, T, 128)[1][:, 0], 25)
        return math.hypot(c[1], c[2])

    r = minimize_scalar(lambda w: -val(w), bracket=(omega0 - 1e-3, omega0, omega0 + 5e-4),
                        tol=1e-9)
    return -r.fun, r.x


def case(zeta, gamma, F, crosscheck):
    print(f"\n=== zeta={zeta}, gamma={gamma}, F={F} ===")
    t = time.time()
    om, y0s, mus = S.duffing_folds(zeta, gamma, F)
    print(f"folds (omega):         {', '.join(g10(w) for w in om)}   [{time.time() - t:.2f} s]")
    for w, y, mu in zip(om, y0s, mus):
        print(f"   omega={g10(w)}  y0(t=0)=({g10(y[0])}, {g10(y[1])})  multipliers={mults(mu)}")
    t = time.time()
    p = S.duffing_peak(zeta, gamma, F)
    print(f"peak max x:            {g10(p['A_max'])} at omega={g10(p['omega_A'])}"
          f"   [{time.time() - t:.2f} s, both peaks]")
    print(f"peak |H1|:             {g10(p['H1_max'])} at omega={g10(p['omega_H1'])}"
          f"  (c1, s1)=({g10(p['c1s1_H1'][0])}, {g10(p['c1s1_H1'][1])})")
    ref = PUBLISHED.get((zeta, gamma, F))
    if ref:
        d = [a - b for a, b in zip(om, ref["folds"])]
        print(f"   published folds {ref['folds']}: diff {d[0]:.2e}, {d[1]:.2e}")
        print(f"   published |H1| peak {ref['H1']}: diff {p['H1_max'] - ref['H1']:.2e}")
        if ref["A"] is not None:
            print(f"   published max x peak {ref['A']}: diff {p['A_max'] - ref['A']:.2e}")
    if crosscheck:
        t = time.time()
        a1, wa = branch_max_1d(zeta, gamma, F, p["omega_A"], p["y0_A"], "A")
        h1, wh = branch_max_1d(zeta, gamma, F, p["omega_H1"], p["y0_H1"], "H1")
        print(f"   1-D branch maximisation: max x {g10(a1)} (diff {a1 - p['A_max']:.1e}), "
              f"|H1| {g10(h1)} (diff {h1 - p['H1_max']:.1e})   [{time.time() - t:.2f} s]")
    return om, p


def vdp_resonance(mu, omega_guess, F_guess):
    """vdp_double_one against: tighter integration; det M = 1 from Liouville's integral
    instead of det(M - I) = 0; and the fold curve (3 x 3 solves at fixed F, first-order
    flow, finite-difference Jacobian) with brentq on F for tr M = 2 along it."""
    t = time.time()
    r = S.vdp_double_one(mu, omega_guess, F_guess)
    dt = time.time() - t
    print(f"\n1:1 resonance of the forced van der Pol, mu={mu}: omega={r['omega']:.12g}, "
          f"F={r['F']:.12g}   [{dt:.2f} s, {r['iterations']} Newton steps]")
    print(f"   multipliers={mults(r['multipliers'])}  tr M - 2={r['trace'] - 2:.1e}  "
          f"det M - 1={r['det'] - 1:.1e}")
    X0 = [r["y0"][0], r["y0"][1] / r["omega"], r["omega"], r["F"]]
    tight = S.vdp_double_one(mu, r["omega"], r["F"], r["y0"], rtol=3e-14, atol=1e-14)

    def liouville(X):
        u0, w0, om, F = X
        fl = S.vdp_tau_flow(mu, F, om, (u0, w0))
        return (np.array([fl["yT"][0] - u0, fl["yT"][1] - w0, fl["log_det"],
                          np.trace(fl["Phi"]) - 2]),
                np.column_stack([fl["Phi"] - np.eye(2), fl["s"], fl["sF"]]))

    Xl = S.newton_system(liouville, [X0[0], X0[1], X0[2] * (1 + 1e-3), X0[3] * (1 + 1e-2)],
                          2, 1e-12)[0]
    state = [np.array(X0[:3])]

    def fold_trace(F):
        def fun(Y):
            fl = S.vdp_tau_flow(mu, F, Y[2], Y[:2])
            return (np.array([fl["yT"][0] - Y[0], fl["yT"][1] - Y[1],
                              np.linalg.det(fl["Phi"] - np.eye(2))]), np.empty((0, 3)))

        state[0] = S.newton_system(fun, state[0], 0, 1e-13)[0]
        return np.trace(S.vdp_tau_flow(mu, F, state[0][2], state[0][:2])["Phi"]) - 2

    Ff = brentq(fold_trace, r["F"] * (1 - 1e-3), r["F"] * (1 + 1e-3), xtol=1e-15, rtol=1e-15)
    fold_trace(Ff)
    for name, om, F in (("rtol 3e-14", tight["omega"], tight["F"]),
                        ("det M = 1 (Liouville)", Xl[2], Xl[3]),
                        ("fold curve, tr M = 2", state[0][2], Ff)):
        print(f"   {name:22s} omega={om:.12g} F={F:.12g}  "
              f"(differences {om - r['omega']:.1e}, {F - r['F']:.1e})")


def main():
    crosscheck = "--no-crosscheck" not in sys.argv
    t_all = time.time()
    case(0.05, 1.0, 0.1, crosscheck)
    case(0.05, 1.0, 1.0, crosscheck)
    om, _ = case(0.05, 0.1, 0.18, crosscheck)

    zeta, gamma, F = 0.05, 0.1, 0.18
    w_lo, w_hi = min(om), max(om)
    print(f"\nmultivalued range for gamma=0.1, F=0.18: [{g10(w_lo)}, {g10(w_hi)}]"
          " (1.45 lies outside it; omega=1.102 is used as the 3-solution point)")
    for w in (0.7, 1.25, 1.45, 1.102):
        t = time.time()
        sols = S.duffing_periodic_solutions(zeta, gamma, F, w)
        print(f"omega={w}: {len(sols)} periodic solution(s)   [{time.time() - t:.2f} s]")
        for s in sols:
            print(f"   max x={g10(s['xmax'])}  y0(t=0)=({g10(s['y0'][0])}, {g10(s['y0'][1])})"
                  f"  multipliers={mults(s['multipliers'])}  "
                  f"{'stable' if s['stable'] else 'UNSTABLE'}")
    for zeta, gamma in ((0.05, 0.1), (0.1, 1.0)):
        t = time.time()
        c = S.duffing_cusp(zeta, gamma)
        w1, F1, _ = S.duffing_hb1_cusp(zeta, gamma)
        print(f"\ncusp of the fold curve, zeta={zeta}, gamma={gamma}: omega={c['omega']:.12g}, "
              f"F={c['F']:.12g}   [{time.time() - t:.2f} s]  (HB1: {g10(w1)}, {g10(F1)})")
    vdp_resonance(0.2, 0.95, 0.19)
    print(f"\ntotal {time.time() - t_all:.1f} s")


if __name__ == "__main__":
    main()
