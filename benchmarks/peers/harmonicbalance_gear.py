"""harmonicbalance (Milan Rother) driver: the gear pair FRF by its PredictorCorrectorSolver.

Run with the harmonicbalance venv's python.  The smoothed one-DOF gear pair (thesis eq. 26,
systems/gear_pair_natural.yaml; parameters in _folds.GEAR)

    x'' + 2 zeta x' + k(t) g(x) = F,   k(t) = 1 + dk/pi sum_{j<=8} sin(j pi d)/j cos(j omega t),

omega 0.3 -> 1.5 from the static-like solution x = 1.47.  The residual is written with the
package's Fourier objects: the linear part by X.dt(), the nonlinear force k(t) g(x(t)) by one
AFT through the package's own transforms (Fourier._to_time_domain(osr) / _from_time_domain, the
pair behind Fourier.nonlinearity), with k sampled on the same time grid, so the product is
projected once (not truncated twice as K * g(X) of two Fourier objects would be).  The package
samples n*osr + 1 points; its default osr = 4 (121 samples at H = 30) is kept in "default" mode.
The continuation is a secant predictor with a fixed arc-length step (hypersphere constraint on all
Fourier coefficients and omega) solved by scipy.optimize.root; there is no step adaptation and no
fold detection: folds are the turning points of omega, refined by a parabola (see _folds.py).
Usage: python harmonicbalance_gear.py [H] [default|tight] [osr]
  default: alpha_step 0.01, scipy root defaults (hybr, finite-difference Jacobian), osr 4.
  tight:   alpha_step 0.002, root tol 1e-12, osr 16 (481 samples at H = 30).
  osr:     optional override of the oversampling (a check that the folds do not move with it).
The package has no step default; 0.01 is the README example's order of magnitude.
"""
import contextlib
import io
import sys
import time

import numpy as np

from _folds import GEAR as P, emit, folds_from_branch, gear_g, gear_k

H = int(sys.argv[1]) if len(sys.argv) > 1 else 30
MODE = sys.argv[2] if len(sys.argv) > 2 else "tight"
from harmonicbalance.fourier import Fourier  # noqa: E402
from harmonicbalance.predictorcorrector import PredictorCorrectorSolver  # noqa: E402

STEP = 0.01 if MODE == "default" else 0.002
SOLVERARGS = {} if MODE == "default" else {"tol": 1e-12}
OSR = int(sys.argv[3]) if len(sys.argv) > 3 else (4 if MODE == "default" else 16)
NT = H * OSR + 1
KT = gear_k(2 * np.pi * np.arange(NT) / NT)  # k at the package's AFT samples of one period


def residual(X):
    fnl = X._from_time_domain(KT * gear_g(X._to_time_domain(osr=OSR)))
    return X.dt().dt() + 2 * P["zeta"] * X.dt() + fnl - P["F"]


def run():
    om0 = P["omega_start"]
    X0 = Fourier(P["x0"], np.zeros(H), np.zeros(H), om0, H)
    pcs = PredictorCorrectorSolver(residual, X0, om0, P["omega_end"], STEP, **SOLVERARGS)
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # its @timer prints a line per solve
        sols = pcs.solve()
    wall = time.perf_counter() - t0
    om = np.array([s.omega for s in sols])
    amp = np.array([np.linalg.norm(s.coeffs()) for s in sols])
    return om, amp, wall, len(sols)


om, amp, wall, n = run()  # numpy/scipy only, nothing to compile: timed cold
emit(folds_from_branch(om, amp), wall, H,
     f"PredictorCorrectorSolver, n={H} harmonics, {NT} AFT samples (osr {OSR}) for k(t) g(x), "
     f"fixed arc-length step {STEP:g}, scipy root {SOLVERARGS or 'defaults'}, {n} points, "
     f"branch end omega {om[-1]:.3f}; folds = parabola through the 3 points at each omega "
     f"extremum", points=n, settings=MODE, aft_samples=NT)
