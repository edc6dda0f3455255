"""mousai driver: the gear pair by mousai.hb_freq on a frequency grid.

Run with the mousai venv's python.  The smoothed one-DOF gear pair (thesis eq. 26,
systems/gear_pair_natural.yaml; parameters in _folds.GEAR)

    x'' = F - 2 zeta x' - k(omega t) g(x),   k = 1 + dk/pi sum_{j<=8} sin(j pi d)/j cos(j omega t),

is passed to hb_freq in its second-order form, one time sample per call (mousai's interface);
hb_freq resamples the 2H+1 unknowns to NT = 256 time steps, evaluates the equation there and keeps
H harmonics of the error (AFT with 256 samples; 512 gives the same folds to the last digit of the
1e-7 bisection).  The mean of x is an unknown here (x ~ 1.47), so hb_freq's default
mask_constant=True (mean forced to zero) is switched off.  hb_freq divides its error by the
largest acceleration harmonic, which makes newton_krylov diverge from a constant or quasi-static
guess, so each sweep is started by mousai's own time-collocation solver hb_time (2H+1 collocation
points, unscaled error) from the constant guess x = 1.47, and hb_freq refines that.

mousai solves one frequency at a time (no continuation, no fold detection), so the "branch" is a
natural-parameter sweep: omega up from 0.3 and down from 1.5 on a uniform 0.01 grid, each solve
started from the previous solution.  The branch is a softening (contact-loss) resonance: the
sweep up stays on the non-resonant branch up to the upper fold (~0.8335), where the response
would jump UP to the resonant branch; the sweep down follows the resonant branch down to the
lower fold (~0.7105), where it would jump DOWN (the reverse of the Duffing case).  A jump is a
failed solve or a change of the first-harmonic amplitude by more than a factor 1.33 either way
between neighbouring solves (the other branch has ~1.9x (up) and ~0.17x (down) the amplitude
there; neighbouring grid points, the fold approach included, differ by < 1.2x).  In practice both
jumps show as failed solves: newton_krylov does not reach the other branch from the last
solution.  So, unlike the Duffing driver, each sweep ends at its jump: past it every solve would
fail (seconds each), and the branch beyond is the one the opposite sweep has followed, so the two
sweeps together cover the whole stable response.  A fold is thus only bracketed by a grid
interval; in "tight" mode that bracket is bisected (restarting from the last solution before the
jump) down to 1e-7 in omega, which locates the fold to that width -- the unstable middle branch
is never seen.  newton_krylov's maxiter is 200 for the grid solves (the Duffing driver's 40 fails
in the steep stretch near omega = 0.46, where the mean of x drops from 1.49 to 1.44 within 0.005
in omega).
Usage: python mousai_gear.py [H] [default|tight] [NT]
  default: grid step 0.01 (up to 121 points per direction), newton_krylov with its default f_tol
           (maxiter 200); fold = midpoint of the jump interval.
  tight:   the same grid sweep (default f_tol: its solutions only start the next solve), then
           the jump interval bisected to 1e-7 with f_tol 1e-11 (a loose tolerance lets a solve
           "converge" a little past the fold, where the residual's minimum is still small) and
           maxiter 40 (as in the Duffing driver: a solve from the last solution, 1e-7..1e-2 away,
           needs few iterations when it converges; 200 gives the same folds at 2.4x the time).
  NT:      optional override of the 256 time steps (a check that the folds do not move with it).
"""
import contextlib
import io
import math
import sys
import time
import warnings

import numpy as np

from _folds import GEAR as P, GEAR_NK, emit

H = int(sys.argv[1]) if len(sys.argv) > 1 else 30
MODE = sys.argv[2] if len(sys.argv) > 2 else "tight"
warnings.filterwarnings("ignore")
import mousai as ms  # noqa: E402

NT = int(sys.argv[3]) if len(sys.argv) > 3 else 256  # time steps of hb_freq's residual
STEP = 0.01
JUMP = 1.33  # amplitude ratio between neighbouring solves that counts as a jump
# maxiter bounds newton_krylov's iterations (its own default, 100*(n+1), makes a failed solve past a
# fold take minutes; 40 is too few near omega = 0.46, see above); mask_constant=False is needed for
# the nonzero mean
KW = {"maxiter": 200}
KW_BISECT = {"maxiter": 40, "f_tol": 1e-11}  # tight mode's bisection
BISECT_TOL = None if MODE == "default" else 1e-7

Z2, F, E2 = 2 * P["zeta"], P["F"], 4 * P["eta"] ** 2
KC = [P["dk"] / math.pi * math.sin(j * math.pi * P["d"]) / j for j in range(1, GEAR_NK + 1)]


def gear(x, v, params):
    th = params["omega"] * params["cur_time"]
    k = 1.0 + sum(c * math.cos(j * th) for j, c in enumerate(KC, start=1))
    y = x[0]
    g = y + 0.5 * math.sqrt((y - 1.0) ** 2 + E2) - 0.5 * math.sqrt((y + 1.0) ** 2 + E2)
    return np.array([[F - Z2 * v[0] - k * g]])


def solve(omega, x0, kw=KW):
    """(amplitude of harmonic 1, time history) at omega from x0, or None if mousai fails."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # it prints a notice when it fails
            _, x, _, amps, _ = ms.hb_freq(gear, x0=x0, omega=omega, num_harmonics=H,
                                          num_time_steps=NT, mask_constant=False, params={}, **kw)
    except Exception:  # noqa: BLE001 - newton_krylov's NoConvergence, re-raised by mousai
        return None
    return float(amps[0]), x


def jumped(a_prev, a_new):
    return a_new is None or not (a_prev / JUMP < a_new < JUMP * a_prev)


def sweep(grid):
    # the first guess: hb_time (collocation, unscaled error) from the constant x0, see above
    _, x, _, _, _ = ms.hb_time(gear, x0=np.full((1, 2 * H + 1), P["x0"]), omega=grid[0],
                               num_harmonics=H, params={}, maxiter=40)
    a_prev, fold, n, nfail, jump, om = None, None, 1, 0, None, grid[0]
    for i, om in enumerate(grid):
        r = solve(om, x)
        n += 1
        a = None if r is None else r[0]
        nfail += r is None
        if a_prev is not None and fold is None and jumped(a_prev, a):
            jump = [float(grid[i - 1]), float(om), a_prev, a]  # omega, omega, amp before, after
            lo, hi, x_lo, a_lo = grid[i - 1], om, x_keep, a_prev
            while BISECT_TOL and abs(hi - lo) > BISECT_TOL:
                mid = 0.5 * (lo + hi)
                rm = solve(mid, x_lo, KW_BISECT)
                n += 1
                nfail += rm is None
                if rm is None or jumped(a_lo, rm[0]):
                    hi = mid
                else:
                    lo, a_lo, x_lo = mid, rm[0], rm[1]
            fold = 0.5 * (lo + hi)
            break  # the rest of the way is the opposite sweep's branch (see above)
        if r is not None:
            a_prev, x = r[0], r[1]
            x_keep = x
    return fold, n, nfail, jump, float(om)


def run():
    grid = np.round(np.arange(P["omega_start"], P["omega_end"] + 1e-12, STEP), 12)
    t0 = time.perf_counter()
    up = sweep(grid)
    down = sweep(grid[::-1])
    return up, down, time.perf_counter() - t0, len(grid)


up, down, wall, npts = run()  # pure numpy/scipy, nothing to compile: timed cold
folds = [f for f in (up[0], down[0]) if f is not None]
n, nfail = up[1] + down[1], up[2] + down[2]
how = ("maxiter 200; fold = midpoint of the grid interval of the jump" if MODE == "default" else
       "jump interval bisected to 1e-7 by solves at newton_krylov f_tol 1e-11, maxiter 40 (grid "
       "solves at the default f_tol, maxiter 200)")
emit(sorted(folds, reverse=True), wall, H,
     f"hb_freq, num_harmonics={H}, {NT} time steps, mask_constant=False, "
     f"natural-parameter sweeps on a {STEP} grid, up from {P['omega_start']} to the jump at "
     f"{up[4]:.2f} and down from {P['omega_end']} to the jump at {down[4]:.2f}, each started by "
     f"hb_time (2H+1 collocation points) from x = {P['x0']}; {n} solves in all ({nfail} failed: past a fold); "
     f"jump = harmonic-1 amplitude ratio beyond {JUMP} either way or a failed solve (up: jumps "
     f"up at the upper fold, down: jumps down at the lower fold); {how}; no continuation, so no "
     f"unstable branch",
     solves=n, settings=MODE, fold_up=up[0], fold_down=down[0], jump_up=up[3],
     jump_down=down[3])
