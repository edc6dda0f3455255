"""pyHarm-os driver: FRF of the gear pair with pyHarm's arc-length continuation.

Run with the pyharm-os venv's python.  The smoothed one-DOF gear pair (thesis eq. 26,
systems/gear_pair_natural.yaml; parameters in _folds.GEAR)

    x'' + 2 zeta x' + k(omega t) g(x) = F,   k = 1 + dk/pi sum_{j<=8} sin(j pi d)/j cos(j omega t),

omega 0.3 -> 1.5, nh = H harmonics, nti = 256 time samples for the AFT (512 move the folds by
< 1e-10).  pyHarm's catalogue has no element for a time-varying stiffness times a smooth
deadzone (its polynomial GOElement/CubicSpring, penalty gaps and friction elements are all
autonomous in time), but its element interface is open: a user subclass of NodeToNodeElement
registered with pyHarm.pyHarm_plugin (pyHarm's own plugin hook for user classes, no patching)
computes the force k(theta) g(x(theta)) in the time domain with the system's DFT operators
(element.D["ft"], ["tf"], on nti samples of theta = omega t) and its analytic Jacobian
(D["ft"] diag(k g'(x)) D["tf"], no omega dependence), exactly as pyHarm's GOEResidual_AFT does for
polynomials.  The rest is pyHarm's own: substructure matrices M = 1, C = 2 zeta, K = 0 (the whole
stiffness is in the element), the constant load F by its GOForcing element (ho = 0), and the
initial guess x = 1.47 (mean) passed to Maestro.operate(x0) (pyHarm's default start, the linear
solution at x = 0 where g'(0) ~ 0.005, would be x ~ 95).  pyHarm has no fold detection for FRFs:
folds are the turning points of omega among accepted solutions, refined by a parabola (see
_folds.py).  Usage: python pyharm-os_gear.py [H] [default|tight] [nti]
("default": pyHarm's default FRF settings (ds0 = ds_max = 1, tangent predictor, arc length,
scipy root solver); "tight": ds_max 1e-2, Newton-Raphson with tolerances 1e-10, as in the Duffing
driver; nti: optional override of the 256 AFT samples, a check that the folds do not move.)
"""
import logging
import sys
import time

import numpy as np

from _folds import GEAR as P, emit, folds_from_branch, gear_g, gear_k

H = int(sys.argv[1]) if len(sys.argv) > 1 else 30
MODE = sys.argv[2] if len(sys.argv) > 2 else "tight"
NTI = int(sys.argv[3]) if len(sys.argv) > 3 else 256

logging.disable(logging.CRITICAL)
import pyHarm  # noqa: E402
from pyHarm.Elements.NodeToNodeElements.NodeToNodeElement import NodeToNodeElement  # noqa: E402


def gear_dg(x):
    e2 = 4.0 * P["eta"] ** 2
    return (1.0 + 0.5 * (x - 1.0) / np.sqrt((x - 1.0) ** 2 + e2)
            - 0.5 * (x + 1.0) / np.sqrt((x + 1.0) ** 2 + e2))


class GearMesh(NodeToNodeElement):
    """Mesh force k(omega t) g(x) of the smoothed backlash, by AFT on the system's nti samples."""

    factory_keyword: str = "GearMeshSmoothedBacklash"

    def __post_init__(self):
        nti = self.D["ft"].shape[1]
        self.kt = gear_k(2 * np.pi * np.arange(nti) / nti)  # k at the DFT operators' samples

    def __flag_update__(self):
        self.flag_nonlinear = True
        self.flag_AFT = True

    def adim(self, lc, wc):
        raise NotImplementedError("GearMesh is written for adim status False")

    def _sel(self):
        return self.Pdir[0, :, :] @ (self.Pslave - self.Pmaster)

    def evalResidual(self, xg, om, **kwargs):
        S = self._sel()
        x_t = (S @ xg[self.indices]) @ self.D["ft"]
        self.R = S.T @ ((self.kt * gear_g(x_t)) @ self.D["tf"])
        return self.R

    def evalJacobian(self, xg, om, **kwargs):
        S = self._sel()
        x_t = (S @ xg[self.indices]) @ self.D["ft"]
        jh = ((self.D["ft"] * (self.kt * gear_dg(x_t))) @ self.D["tf"]).T
        self.J = S.T @ jh @ S
        self.dJdom = np.zeros(len(self.indices))
        return self.J, self.dJdom


pyHarm.pyHarm_plugin(GearMesh)

linsys = {"M": np.array([1.0]), "C": np.array([2 * P["zeta"]]), "K": np.array([0.0])}
linsys["G"] = 0 * linsys["M"]

# pyHarm's default stopper ("bounds") ends the run only when omega leaves [puls_inf, puls_sup]; at
# the default steps the continuation here stalls (it alternates between two points near omega 0.46
# and 0.51 for ever, growing memory), so both modes use its "solnumber" stopper: the same bounds
# plus a cap on the number of solutions
CAP = 1000 if MODE == "default" else 10000
ANALYSIS = {"study": "frf", "puls_inf": P["omega_start"], "puls_sup": P["omega_end"],
            "puls_start": P["omega_start"], "verbose": False,
            "stopper": "solnumber", "stopper_options": {"max_solutions": CAP}}
if MODE == "tight":
    ANALYSIS.update({"ds0": 1e-2, "ds_min": 1e-10, "ds_max": 1e-2, "stepsizer": "acceptance",
                     "predictor": "tangent", "corrector": "arc_length",
                     "solver": "NewtonRaphson",
                     "solver_options": {"tol_residual": 1e-10, "tol_delta_x": 1e-10}})
SETTINGS = ("defaults (ds0 = ds_max = 1, tangent predictor, arc length, scipy root)"
            if MODE == "default" else
            "ds_max 1e-2, arc length, NewtonRaphson tol 1e-10")


def inp():
    return {
        "analysis": {"FRF": ANALYSIS},
        "system": {"type": "Base", "nh": H, "nti": NTI,
                   "adim": {"status": False, "lc": 1.0, "wc": 1.0}},
        "substructures": {"gear": {"matrix": linsys, "ndofs": 1}},
        "connectors": {
            "load": {"type": "GOForcing", "connect": {"gear": [0]}, "dirs": [0],
                     "dto": 0, "ho": 0, "amp": P["F"]},
            "mesh": {"type": GearMesh.factory_keyword, "connect": {"gear": [0]}, "dirs": [0]},
        },
    }


def run():
    m = pyHarm.Maestro(inp())
    x0 = np.zeros(2 * H + 1)
    x0[0] = P["x0"]  # harmonic block 0 (the mean) of the single dof
    t0 = time.perf_counter()
    m.operate(x0)
    wall = time.perf_counter() - t0
    allsols = m.nls["FRF"].SolList
    sols = [s for s in allsols if s.flag_accepted]
    om = np.array([s.x[-1] for s in sols])
    amp = np.array([np.linalg.norm(s.x[:-1]) for s in sols])
    return om, amp, wall, len(sols), len(allsols) - len(sols), sols[0].x[0]


run()  # warm-up (pyHarm's own elements are numba-compiled)
om, amp, wall, n, nrej, mean0 = run()
reached = not (P["omega_start"] <= om[-1] <= P["omega_end"])  # the bounds stopper ended it
folds = folds_from_branch(om, amp)
if reached:
    how = (f"branch end omega {om[-1]:.3f}; folds = parabola through the 3 points at each omega "
           f"extremum")
else:  # stopped by the cap: report no folds, the turning points of a stalled run are artefacts
    distinct = len(np.unique(np.round(om, 9)))
    how = (f"did NOT reach omega {P['omega_end']}: stopped by the {CAP}-solution cap with only "
           f"{distinct} distinct accepted omegas, the last ones alternating between "
           f"{om[-2]:.5f} and {om[-1]:.5f} (the arc-length corrector converges back onto the "
           f"previous point); its {len(folds)} omega turning points are artefacts of that, so no "
           f"folds are reported (first ones: {[round(f, 6) for f in folds[:4]]})")
    folds = []
emit(folds, wall, H,
     f"nh={H}, nti={NTI}, {SETTINGS}, stopper bounds or {CAP} solutions, user element GearMesh "
     f"(NodeToNodeElement subclass registered by pyHarm_plugin: k(t) g(x) by AFT, analytic "
     f"Jacobian), constant load by GOForcing ho=0, x0 mean {P['x0']} (first solution mean "
     f"{mean0:.4f}), {n} accepted points ({nrej} rejected); {how}; time = Maestro.operate() "
     f"(model build excluded)", points=n, settings=MODE, nti=NTI, reached_end=reached)
