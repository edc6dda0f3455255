"""MANLAB and NLvib (GNU Octave) against anm, in the same run, on the forced Duffing of issue 21.

    x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t),  zeta 0.05, gamma 1, F 0.1,
    omega from 0.5 to 3, at H = 5, 25, 100 harmonics, with stability.

Each tool runs its own best practice on this case, timed warm (median of --repeats runs after
one untimed run in the same process, which also loads and parses everything):

  anm     `anm.continuation` (order 20, tolerance 1e-8: the defaults), then
          `branch.stability()` + `branch.special_points()` (what `anm continue` does), as in
          benchmarks/bench_core.py.
  MANLAB  its ANM continuation (SystODE, or SystHBQ in older 4.x releases, of the quadratic
          recast x' = v, v' = -x - 2 zeta v - gamma r x + F cos t, r = x^2; order 20,
          ANMthreshold 1e-8, its Newton correction of the start point), the sections chained
          as its own `forwardcontinuation` does (ANMseries + CheckPoint) until omega passes
          3, without the GUI; "with Hill" = `StabilityCheck` on (Hill's method on each series,
          the stability changes located on the series). The time includes building the
          system (its operators), as anm's includes building the harmonic-balance problem.
  NLvib   HB_residual (AFT, N = 4H + 1 samples, analytical Jacobian) of a SingleMassOscillator
          with a cubic spring, continued by solve_and_continue (arclength, fsolve tolerances
          1e-10), at two settings: "default", ds 0.01 and its default largest step 5 ds (its
          Duffing example's), and "matched", ds = largest step = 0.003, where its folds come
          within about 3e-8 of anm's; stability: NLvib has no Hill method, its Floquet
          analysis is the monodromy matrix of shooting_residual (Newmark, 256 steps a period,
          as in its example 02) at every HB point, started from the HB orbit.

Accuracy: anm and MANLAB locate the folds on their series (MANLAB's by bisection on d omega/da
of its Taylor series, after the timing); NLvib's folds are the turning points of its point
sequence, refined by a parabola through the three points around each (after the timing). The
table gives each tool's folds against the reference (AUTO-07p, bice and shooting agree:
1.2287354913 and 1.1579517117) and against anm's at the same H, so the accuracies are
compared, not assumed: MANLAB's threshold 1e-8 is its tightest practical setting (folds about
2e-8 off, as anm's 1e-8 tolerance gives 3e-8); NLvib's accuracy is its step's, hence its two
settings (--nlvib-matched-ds sets the second; its cost grows as 1/ds).

The peers are not shipped with anm (MANLAB is free from its authors, LMA Marseille; NLvib is
maltekrack/NLvib on GitHub): point to them with environment variables.

    ANM_OCTAVE      the Octave executable (default: `octave-cli`, else `octave`, on PATH)
    ANM_MANLAB_DIR  MANLAB's folder (the one holding SRC/ with SystODE.m or SystHBQ.m)
    ANM_NLVIB_DIR   NLvib's folder (the one holding SRC/solve_and_continue.m)

A missing Octave or peer is reported with what to install or set, and skipped (exit 0). The
driver scripts are generated into a temporary folder (--keep DIR keeps them, with the Octave
logs). A section of RESULTS.md is written only when a peer actually ran. BLAS runs on one
thread in every tool (OMP/OPENBLAS/MKL_NUM_THREADS=1 and XLA's flags, as the recorded
figures were measured) unless --default-threads. A full run takes about an hour on a 2-core
machine, most of it NLvib's matched setting at H = 100 (4 runs of 4-6 minutes); --quick
(H <= 25, one timed run, NLvib's default step only) takes a few minutes.

    python benchmarks/bench_manlab.py [--harmonics 5 25 100] [--repeats 3] [--quick]
                                      [--only anm manlab nlvib] [--no-stability]
                                      [--nlvib-settings default matched]
                                      [--default-threads] [--keep DIR] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ONE_THREAD = "--default-threads" not in sys.argv
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
if ONE_THREAD:                      # before numpy, scipy and JAX load
    for var in THREAD_VARS:
        os.environ[var] = "1"
    os.environ["XLA_FLAGS"] = ("--xla_cpu_multi_thread_eigen=false "
                               "intra_op_parallelism_threads=1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402
from bench_core import issue_duffing  # noqa: E402

CASE = {"zeta": 0.05, "gamma": 1.0, "F": 0.1, "om0": 0.5, "om1": 3.0}
REF_FOLDS = (1.2287354913, 1.1579517117)   # ../shared/PEERS.md (AUTO-07p, bice, shooting)
PEERS = ("manlab", "nlvib")
NAMES = {"anm": "anm", "manlab": "MANLAB", "nlvib": "NLvib"}
RUN_TIMEOUT = 3600                  # one Octave process: one peer, one H, all repeats


def log(msg: str) -> None:
    print(msg, flush=True)


# -- finding Octave and the peers ------------------------------------------------------------

def find_octave() -> tuple[str | None, str]:
    """(the Octave executable, '') or (None, what to do)."""
    exe = os.environ.get("ANM_OCTAVE")
    if exe:
        path = shutil.which(exe) or (exe if os.access(exe, os.X_OK) else None)
        if path:
            return path, ""
        return None, (f"ANM_OCTAVE={exe} is not an executable: set it to GNU Octave's "
                      "octave-cli (or octave)")
    for name in ("octave-cli", "octave"):
        path = shutil.which(name)
        if path:
            return path, ""
    return None, ("GNU Octave not found: install it (Debian/Ubuntu: `apt-get install "
                  "octave`; conda: `conda install -c conda-forge octave`), or set ANM_OCTAVE "
                  "to its octave-cli")


def octave_version(exe: str) -> str:
    try:
        r = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return "?"
    m = re.search(r"version\s+(\S+)", r.stdout)
    return m.group(1) if m else "?"


def _src_of(root: Path, marker: str) -> Path | None:
    """The folder to put on Octave's path: the SRC folder above the first `marker` file found
    under root (its parent when there is no SRC folder), None when there is none."""
    hits = sorted(root.rglob(marker), key=lambda p: len(p.parts))
    hits = [p for p in hits if not any(part.startswith(".") for part in p.relative_to(root).parts)]
    if not hits:
        return None
    for parent in hits[0].parents:
        if parent.name.upper() == "SRC":
            return parent
        if parent == root:
            break
    return hits[0].parent


def find_manlab() -> tuple[dict | None, str]:
    """({'src', 'version'}, '') or (None, what to set)."""
    d = os.environ.get("ANM_MANLAB_DIR")
    how = ("set ANM_MANLAB_DIR to MANLAB's folder (MANLAB 4, free from its authors at LMA "
           "Marseille; the folder holding SRC/ with SystODE.m or SystHBQ.m, ANMseries.m and "
           "CheckPoint.m)")
    if not d:
        return None, f"MANLAB: ANM_MANLAB_DIR is not set: {how}"
    root = Path(d).expanduser()
    if not root.is_dir():
        return None, f"MANLAB: ANM_MANLAB_DIR={d} is not a folder: {how}"
    src = _src_of(root, "SystODE.m") or _src_of(root, "SystHBQ.m")
    if src is None:
        return None, f"MANLAB: no SystODE.m nor SystHBQ.m under {root}: {how}"
    missing = [f for f in ("ANMseries.m", "CheckPoint.m", "NRcorrection.m")
               if not any(src.rglob(f))]
    if missing:
        return None, f"MANLAB: {', '.join(missing)} not found under {src}: {how}"
    return {"src": src, "version": manlab_version(root, src)}, ""


def manlab_version(root: Path, src: Path) -> str:
    if os.environ.get("ANM_MANLAB_VERSION"):
        return os.environ["ANM_MANLAB_VERSION"]
    pat = re.compile(r"MANLAB[\s_-]*(?:v(?:ersion)?\s*)?(\d+\.\d+(?:\.\d+)?)", re.I)
    files = [p for p in list(root.iterdir()) + list(src.iterdir()) if p.is_file()
             and (p.suffix.lower() in (".m", ".txt", ".md") or p.name.upper().startswith("README"))
             and p.stat().st_size < 500_000]
    for p in sorted(files, key=lambda p: (not p.name.upper().startswith(("README", "VERSION")),
                                          p.name)):
        m = pat.search(p.read_text(errors="replace"))
        if m:
            return m.group(1)
    m = re.search(r"(\d+\.\d+(?:\.\d+)?)", root.resolve().name)
    return m.group(1) if m else "unknown version"


def find_nlvib() -> tuple[dict | None, str]:
    d = os.environ.get("ANM_NLVIB_DIR")
    how = ("set ANM_NLVIB_DIR to NLvib's folder (maltekrack/NLvib on GitHub, branch "
           "NLvib-Basic; the folder holding SRC/solve_and_continue.m, HB_residual.m, "
           "shooting_residual.m and SRC/MechanicalSystems/)")
    if not d:
        return None, f"NLvib: ANM_NLVIB_DIR is not set: {how}"
    root = Path(d).expanduser()
    if not root.is_dir():
        return None, f"NLvib: ANM_NLVIB_DIR={d} is not a folder: {how}"
    src = _src_of(root, "solve_and_continue.m")
    if src is None:
        return None, f"NLvib: no solve_and_continue.m under {root}: {how}"
    missing = [f for f in ("HB_residual.m", "shooting_residual.m", "SingleMassOscillator.m")
               if not any(src.rglob(f))]
    if missing:
        return None, f"NLvib: {', '.join(missing)} not found under {src}: {how}"
    mech = next(src.rglob("SingleMassOscillator.m")).parent
    text = next(src.rglob("solve_and_continue.m")).read_text(errors="replace")
    m = re.search(r"NLvib Version\s+(\S+?),", text)
    version = m.group(1) if m else "unknown version"
    try:
        r = subprocess.run(["git", "-C", str(root), "log", "-1", "--format=%h %cs"],
                           capture_output=True, text=True, timeout=30)
        if r.returncode == 0 and r.stdout.strip():
            version += f" (commit {r.stdout.strip()})"
    except OSError:
        pass
    return {"src": src, "mech": mech, "version": version}, ""


# -- the Octave drivers ----------------------------------------------------------------------

OCTAVE_COMMON = r"""
function s = anm_bench_json(v)
% a row of numbers as a JSON list (NaN as NaN, which Python's json reads)
if isempty(v)
  s = '[]';
else
  s = ['[' strjoin(arrayfun(@(x) sprintf('%.12g', x), v(:)', 'UniformOutput', false), ',') ']'];
end
end
"""

MANLAB_EQUATIONS = r"""function [R, dRaux, Forcing] = anm_bench_manlab_eq(sys, t, z, dz, d2z)
% Generated by benchmarks/bench_manlab.py: the forced Duffing oscillator in MANLAB's quadratic
% form, written as an explicit ODE (residual = f(z) - z', as MANLAB's Hill stability needs):
%   v - x' = 0,  -x - 2 zeta v - gamma r x - v' = -F cos(t),  r - x^2 = 0.
% z = [x; v; r; lambda]; the forcing is written for a unit angular frequency (time 2 pi).
zeta = sys.parameters.zeta; gam = sys.parameters.gamma; F = sys.parameters.F;
x = z(1); v = z(2); r = z(3);
R = [v - dz(1); -x - 2*zeta*v - gam*r*x - dz(2); r - x*x];
dRaux = zeros(sys.nz_aux, 1);
Forcing = zeros(2*sys.H + 1, sys.nz_tot);
Forcing(:, 2) = -F*cos(t(:));
end
"""

MANLAB_DISPLAY = r"""function anm_bench_display(varargin)
% Generated by benchmarks/bench_manlab.py: no display while timing.
end
"""

MANLAB_DRIVER = r"""function anm_bench_manlab()
% Generated by benchmarks/bench_manlab.py (anm): MANLAB's ANM continuation of the forced
% Duffing oscillator x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t), omega @@OM0@@ -> @@OM1@@,
% without the GUI: the sections are chained as MANLAB's forwardcontinuation chains them.
addpath(genpath('@@SRC@@'));
global Ck
H = @@H@@; repeats = @@REPEATS@@; modes = @@MODES@@;
p = struct('zeta', @@ZETA@@, 'gamma', @@GAMMA@@, 'F', @@F@@, 'om0', @@OM0@@, 'om1', @@OM1@@);
o = struct('order', @@ORDER@@, 'anm', @@ANMTHR@@, 'nr', @@NRTHR@@, 'maxsec', @@MAXSEC@@);
if exist('SystODE') > 0, cls = 'SystODE'; else, cls = 'SystHBQ'; end
printf('ANMBENCH_INFO {"octave":"%s","class":"%s"}\n', OCTAVE_VERSION, cls);
for rep = 0:repeats
  for stab = modes
    r = manlab_once(cls, H, p, o, stab);
    printf(['ANMBENCH {"peer":"manlab","H":%d,"stability":%d,"rep":%d,"wall_s":%.6f,' ...
            '"setup_s":%.6f,"steps":%d,"param_end":%.10g,"folds":%s,' ...
            '"stability_changes":%s,"unstable_steps":%d}\n'], H, stab, rep, r.wall, ...
           r.setup, r.sections, r.lam_end, anm_bench_json(r.folds), ...
           anm_bench_json(r.changes), r.unstable);
    fflush(stdout);
  end
end
end

function r = manlab_once(cls, H, p, o, stab)
global Ck
t0 = tic;
parameters = struct('zeta', p.zeta, 'gamma', p.gamma, 'F', p.F, 'angfreq', 'omega');
sys = feval(cls, 2, 1, H, @anm_bench_manlab_eq, @anm_bench_display, @anm_bench_display, ...
            parameters, 'forced', 'standard');
sys = set(sys, 'order', o.order);
sys = set(sys, 'ANMthreshold', o.anm);
sys = set(sys, 'NRthreshold', o.nr);
sys = set(sys, 'StabilityCheck', stab);
% start: the linear response at omega0 (and its velocity and square, as MANLAB's examples do)
omega = p.om0;
Z0 = zeros(2*H + 1, sys.nz_tot);
Q = p.F/(1 - omega^2 + 2i*p.zeta*omega);
Z0(2, 1) = real(Q); Z0(H + 2, 1) = -imag(Q);
Z0(:, 2) = omega*sys.D(Z0(:, 1));
Z0(:, 3) = sys.Prod(Z0(:, 1), Z0(:, 1));
U = NRcorrection(sys, sys.init_U0(Z0, omega, omega));
[Ut, ~, ~] = sys.tangentvector(sys.Jacobian(U));
il = sys.getcoord('lambda');
if Ut(il) < 0, Ut = -Ut; end
params = struct('dispcolors', 'brgcmyk', 'dispvars', [il sys.getcoord('cos', 1, 1)], ...
                'markers', '.', 'nbpts', 10);
params.drawtype = {'-', ':'};
r.setup = toc(t0);
secs = cell(1, o.maxsec); n = 0;
while n < o.maxsec
  if get(sys, 'NRmethod') ~= 0
    U = NRcorrection(sys, U);
  end
  [S, Amax, DataBif, DataStab] = ANMseries(sys, U, Ut);
  if get(sys, 'BifDetection') == 0, DataBif.status = 'nothing'; end
  cp = CheckPoint(S, Ut, Amax, params, DataBif, DataStab);
  n = n + 1; secs{n} = cp;
  U = cp.Uend; Ut = cp.Utend;
  if U(il) >= p.om1 || U(il) < p.om0 - 0.25, break; end
end
r.wall = toc(t0); r.sections = n; r.lam_end = U(il);
% not timed: the folds on the series (d lambda/da = 0, bisection), the stability changes
r.folds = []; r.changes = []; r.unstable = 0;
for k = 1:n
  cp = secs{k};
  a = linspace(0, cp.Amax, 21);
  d = zeros(size(a));
  for j = 1:numel(a), v = evalderiv(cp.U0, a(j), Ck); d(j) = v(il); end
  for j = 1:numel(a) - 1
    if d(j)*d(j + 1) < 0
      lo = a(j); hi = a(j + 1);
      for it = 1:60
        mid = (lo + hi)/2; v = evalderiv(cp.U0, mid, Ck);
        if v(il)*d(j) > 0, lo = mid; else, hi = mid; end
      end
      v = evalseries(cp.U0, (lo + hi)/2, Ck); r.folds(end + 1) = v(il);
    end
  end
  if stab
    if cp.Astab > 0, r.changes(end + 1) = cp.Ustab(il); end
    if any(strcmp(cp.StabStatus, 'unstable')), r.unstable = r.unstable + 1; end
  end
end
end
""" + OCTAVE_COMMON

NLVIB_DRIVER = r"""function anm_bench_nlvib()
% Generated by benchmarks/bench_manlab.py (anm): NLvib's harmonic balance (HB_residual, AFT,
% analytical Jacobian) and continuation (solve_and_continue) of the forced Duffing oscillator
% x'' + 2 zeta x' + x + gamma x^3 = F cos(omega t), omega @@OM0@@ -> @@OM1@@; stability: the
% monodromy matrix of shooting_residual at every point (NLvib's Floquet analysis).
addpath('@@SRC@@'); addpath('@@MECH@@');
H = @@H@@; repeats = @@REPEATS@@; modes = @@MODES@@;
p = struct('zeta', @@ZETA@@, 'gamma', @@GAMMA@@, 'F', @@F@@, 'om0', @@OM0@@, 'om1', @@OM1@@);
o = struct('ds', @@DS@@, 'dsmax', @@DSMAX@@, 'tol', @@TOL@@, 'Ntd', @@NTD@@, ...
           'stepmax', @@STEPMAX@@);
printf('ANMBENCH_INFO {"octave":"%s"}\n', OCTAVE_VERSION);
for rep = 0:repeats
  for stab = modes
    r = nlvib_once(H, p, o, stab);
    printf(['ANMBENCH {"peer":"nlvib","H":%d,"stability":%d,"rep":%d,"wall_s":%.6f,' ...
            '"branch_s":%.6f,"steps":%d,"param_end":%.10g,"folds":%s,' ...
            '"folds_at_points":%s,"stability_changes":%s,"unstable_steps":%d}\n'], ...
           H, stab, rep, r.wall, r.branch, r.points, r.lam_end, anm_bench_json(r.folds), ...
           anm_bench_json(r.folds_pt), anm_bench_json(r.changes), r.unstable);
    fflush(stdout);
  end
end
end

function r = nlvib_once(H, p, o, stab)
t0 = tic;
osc = SingleMassOscillator(1, 2*p.zeta, 1, ...
                           {struct('type', 'cubicSpring', 'stiffness', p.gamma)}, p.F);
N = 4*H + 1;
Q = p.F/(1 - p.om0^2 + 2i*p.zeta*p.om0);
x0 = [0; real(Q); -imag(Q); zeros(2*(H - 1), 1)];
Sopt = struct('Dscale', [ones(size(x0)); p.om0], 'stepmax', o.stepmax, 'dsmax', o.dsmax);
Solopt = optimset(optimset('fsolve'), 'Display', 'off', 'Jacobian', 'on', 'MaxIter', 50, ...
                  'TolFun', o.tol, 'TolX', o.tol);
X = solve_and_continue(x0, @(X) HB_residual(X, osc, H, N, 'frf'), p.om0, p.om1, o.ds, ...
                       Sopt, {}, Solopt);
r.branch = toc(t0);
P = size(X, 2); stable = true(1, P);
if stab
  for i = 1:P
    Xi = X(:, i);
    % the HB orbit's state at t = 0: x(0), and dx/dtau(0) (shooting's time is omega t)
    ys = [Xi(1) + sum(Xi(2:2:end - 1)); sum((1:H)'.*Xi(3:2:end - 1))];
    [~, ~, ~, ~, M] = shooting_residual([ys; Xi(end)], osc, o.Ntd, 1, 'frf');
    stable(i) = max(abs(eig(M))) <= 1;
  end
end
r.wall = toc(t0); r.points = P; r.lam_end = X(end, end);
% not timed: the folds (turning points of omega, a parabola through the three points around
% each in arclength) and the stability changes (midpoints, as NLvib's example does)
Om = X(end, :);
s = [0 cumsum(sqrt(sum(diff(X, 1, 2).^2, 1)))];
r.folds = []; r.folds_pt = []; r.changes = [];
for i = 2:P - 1
  if (Om(i) - Om(i - 1))*(Om(i + 1) - Om(i)) < 0
    r.folds_pt(end + 1) = Om(i);
    c = polyfit(s(i - 1:i + 1) - s(i), Om(i - 1:i + 1), 2);
    r.folds(end + 1) = polyval(c, -c(2)/(2*c(1)));
  end
end
r.unstable = 0;
if stab
  r.unstable = sum(~stable);
  for i = 2:P
    if stable(i) ~= stable(i - 1), r.changes(end + 1) = (Om(i) + Om(i - 1))/2; end
  end
end
end
""" + OCTAVE_COMMON


def _fill(template: str, **values) -> str:
    for key, val in values.items():
        template = template.replace(f"@@{key}@@", str(val))
    left = re.findall(r"@@\w+@@", template)
    assert not left, left
    return template


def _octave_str(path: Path) -> str:
    return str(path).replace("'", "''")


def peer_settings(args, peers: dict) -> list[tuple[str, str, dict]]:
    """(peer, label of the settings, options) for each peer run."""
    out = []
    if "manlab" in peers:
        out.append(("manlab", f"order {args.order}, ANMthreshold {args.manlab_threshold:g}",
                     {"order": args.order, "threshold": args.manlab_threshold}))
    if "nlvib" in peers:
        for name in args.nlvib_settings:
            if name == "default":
                ds = args.nlvib_ds
                out.append(("nlvib", f"ds {ds:g}, dsmax 5 ds (its example's)",
                            {"ds": ds, "dsmax": 5 * ds}))
            else:
                ds = args.nlvib_matched_ds
                out.append(("nlvib", f"ds = dsmax = {ds:g} (folds at anm's accuracy)",
                            {"ds": ds, "dsmax": ds}))
    return out


def write_drivers(folder: Path, peer: str, H: int, args, info: dict, opts: dict) -> str:
    """Write the peer's driver files into `folder`; the function to call."""
    modes = "[0 1]" if args.stability else "[0]"
    common = dict(H=H, REPEATS=args.repeats, MODES=modes, ZETA=CASE["zeta"],
                  GAMMA=CASE["gamma"], F=CASE["F"], OM0=CASE["om0"], OM1=CASE["om1"])
    if peer == "manlab":
        (folder / "anm_bench_manlab_eq.m").write_text(MANLAB_EQUATIONS)
        (folder / "anm_bench_display.m").write_text(MANLAB_DISPLAY)
        (folder / "anm_bench_manlab.m").write_text(_fill(
            MANLAB_DRIVER, SRC=_octave_str(info["src"]), ORDER=opts["order"],
            ANMTHR=opts["threshold"], NRTHR=opts["threshold"], MAXSEC=5000, **common))
        return "anm_bench_manlab"
    (folder / "anm_bench_nlvib.m").write_text(_fill(
        NLVIB_DRIVER, SRC=_octave_str(info["src"]), MECH=_octave_str(info["mech"]),
        DS=opts["ds"], DSMAX=opts["dsmax"], TOL=1e-10, NTD=256, STEPMAX=100000, **common))
    return "anm_bench_nlvib"


def run_peer(octave: str, peer: str, H: int, args, info: dict, opts: dict,
             work: Path) -> dict:
    """Run one peer at one H with one setting in a fresh Octave process:
    {'runs': [...], 'info': {...}} or {'error': why}."""
    work.mkdir(parents=True, exist_ok=True)
    func = write_drivers(work, peer, H, args, info, opts)
    env = dict(os.environ)
    if ONE_THREAD:
        env.update({var: "1" for var in THREAD_VARS})
    logfile = work / "octave.log"
    cmd = [octave, "--norc", "--quiet", "--no-window-system", "--eval", f"{func}()"]
    t0 = time.perf_counter()
    try:
        with open(logfile, "w") as out:
            r = subprocess.run(cmd, cwd=work, env=env, stdout=out, stderr=subprocess.STDOUT,
                               stdin=subprocess.DEVNULL, timeout=args.timeout)
        rc = r.returncode
    except subprocess.TimeoutExpired:
        rc = "timeout"
    elapsed = time.perf_counter() - t0
    runs, meta = [], {}
    text = logfile.read_text(errors="replace")
    for line in text.splitlines():
        if line.startswith("ANMBENCH "):
            runs.append(json.loads(line[len("ANMBENCH "):]))
        elif line.startswith("ANMBENCH_INFO "):
            meta = json.loads(line[len("ANMBENCH_INFO "):])
    expected = (args.repeats + 1) * (2 if args.stability else 1)
    if rc != 0 or len(runs) < expected:
        tail = [ln for ln in text.splitlines() if ln.strip()]
        why = "timed out" if rc == "timeout" else f"exit {rc}"
        return {"error": f"{NAMES[peer]} at H={H}: {why} after {elapsed:.0f} s, "
                         f"{len(runs)}/{expected} runs; log {logfile}:\n    "
                         + "\n    ".join(tail[-12:])}
    return {"runs": runs, "info": meta, "process_s": elapsed}


def summarize(runs: list[dict], stability: int) -> dict | None:
    """Median wall time of the timed runs (rep >= 1) with `stability`, and the last run's
    results."""
    sel = [r for r in runs if r["stability"] == stability]
    timed = [r for r in sel if r["rep"] >= 1] or sel
    if not timed:
        return None
    out = dict(timed[-1])
    out["wall_s"] = statistics.median(r["wall_s"] for r in timed)
    out["first_s"] = sel[0]["wall_s"]
    return out


# -- anm -------------------------------------------------------------------------------------

def run_anm(H: int, repeats: int, stability: bool) -> dict:
    """anm on the same case: the branch, and the branch + stability + special points, warm
    (one compiling run first), interleaved, medians."""
    system = issue_duffing(H)
    b = anm.continuation(system)
    if stability:
        b.stability(), b.special_points()
    t_b, t_all, sp = [], [], []
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        b = anm.continuation(system)
        t1 = time.perf_counter()
        if stability:
            b.stability()
            sp = b.special_points()
        t2 = time.perf_counter()
        t_b.append(t1 - t0)
        t_all.append(t2 - t0)
    return {"H": H, "wall_s": statistics.median(t_b),
            "stab_s": statistics.median(t_all) if stability else None,
            "steps": len(b.steps), "points": len(b), "param_end": float(b.points[-1, -1]),
            "folds": [float(f.param) for f in b.folds()],
            "special": [f"{p.kind.value} {p.param:.9f}" for p in sp],
            "unstable_points": int((~b.stable).sum()) if stability else None}


# -- accuracy and formatting -----------------------------------------------------------------

def two_folds(folds) -> list[float] | None:
    """The upper and the lower fold (the two largest parameters found), None unless two."""
    f = sorted(folds or [], reverse=True)
    return f[:2] if len(f) >= 2 else None


def fold_error(folds, against) -> float | None:
    f = two_folds(folds)
    if f is None or against is None:
        return None
    return max(abs(f[0] - against[0]), abs(f[1] - against[1]))


def fmt_e(e: float | None) -> str:
    return "-" if e is None else f"{e:.1e}"


def fmt_s(t: float | None) -> str:
    return "-" if t is None else (f"{t:.3f}" if t < 10 else f"{t:.1f}")


def fmt_ratio(num: float | None, den: float | None) -> str:
    if num is None or den is None or den <= 0:
        return "-"
    r = num / den
    return f"{r:.1f}x" if r < 100 else f"{r:.0f}x"


def fmt_folds(folds) -> str:
    return ", ".join(f"{f:.9f}" for f in folds) if folds else "none"


# -- main ------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--harmonics", type=int, nargs="+", default=[5, 25, 100])
    ap.add_argument("--repeats", type=int, default=3,
                    help="timed runs of each tool (median), after one untimed run")
    ap.add_argument("--quick", action="store_true",
                    help="H <= 25 only, one timed run each, NLvib at its default step only")
    ap.add_argument("--only", nargs="+", choices=["anm", *PEERS], default=["anm", *PEERS],
                    help="the tools to run (anm runs whenever a peer does)")
    ap.add_argument("--no-stability", dest="stability", action="store_false",
                    help="the branches only")
    ap.add_argument("--order", type=int, default=20, help="MANLAB's series order")
    ap.add_argument("--manlab-threshold", type=float, default=1e-8,
                    help="MANLAB's ANMthreshold (and NRthreshold)")
    ap.add_argument("--nlvib-settings", nargs="+", choices=["default", "matched"],
                    default=["default", "matched"],
                    help="NLvib at its example's step, and at a step small enough for "
                         "anm's fold accuracy")
    ap.add_argument("--nlvib-ds", type=float, default=0.01, help="NLvib's default step")
    ap.add_argument("--nlvib-matched-ds", type=float, default=0.003,
                    help="NLvib's step (= its largest) in the matched setting")
    ap.add_argument("--timeout", type=float, default=RUN_TIMEOUT,
                    help="seconds for one Octave process (one peer, one setting, one H)")
    ap.add_argument("--keep", type=Path, help="write the drivers and Octave logs here")
    ap.add_argument("--default-threads", action="store_true",
                    help="leave BLAS and XLA threads at their defaults (read before import)")
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = ap.parse_args(argv)
    if args.quick:
        args.harmonics = [h for h in args.harmonics if h <= 25] or [5]
        args.repeats, args.nlvib_settings = 1, ["default"]

    wanted = [p for p in PEERS if p in args.only]
    peers, skipped = {}, []
    octave = None
    if wanted:
        octave, why = find_octave()
        if octave is None:
            skipped.append(why)
        else:
            for peer, finder in (("manlab", find_manlab), ("nlvib", find_nlvib)):
                if peer in wanted:
                    info, why = finder()
                    if info is None:
                        skipped.append(why)
                    else:
                        peers[peer] = info
    for why in skipped:
        log(f"SKIP {why}")
    not_run = [why.split(": set ")[0].split(": install")[0] for why in skipped]
    if wanted and not peers:
        log("No peer to run: nothing to compare with, skipping (exit 0); `--only anm` runs "
            "anm's part alone.")
        return 0

    oct_version = octave_version(octave) if peers else None
    threads = "one BLAS/XLA thread for every tool" if ONE_THREAD else "default threads"
    log(f"Machine: {machine()}; {platform.platform()}, {os.cpu_count()} CPUs; {threads}")
    if peers:
        log(f"GNU Octave {oct_version} ({octave}); "
            + "; ".join(f"{NAMES[p]} {i['version']} ({i['src']})" for p, i in peers.items()))
    settings = peer_settings(args, peers)
    load0 = os.getloadavg()[0]

    tmp = None
    if args.keep:
        folder = args.keep.resolve()
        folder.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="anm_bench_manlab_")
        folder = Path(tmp.name)
    results, errors = {}, []
    try:
        for H in args.harmonics:
            a = run_anm(H, args.repeats, args.stability)
            results[("anm", "", H)] = a
            log(f"H={H:3d} anm: {a['steps']} steps, branch {a['wall_s'] * 1e3:.1f} ms"
                + (f", + stability + special points {a['stab_s'] * 1e3:.1f} ms; "
                   f"{'; '.join(a['special'])}" if args.stability else "")
                + f"; folds {fmt_folds(a['folds'])}")
            for k, (peer, label, opts) in enumerate(settings):
                log(f"H={H:3d} {NAMES[peer]} ({label}): in Octave, {args.repeats} timed "
                    f"run(s) after an untimed one"
                    + (", without and with stability" if args.stability else ""))
                out = run_peer(octave, peer, H, args, peers[peer], opts,
                               folder / f"{peer}{k}_H{H}")
                if "error" in out:
                    errors.append(out["error"])
                    log(f"FAILED {out['error']}")
                    continue
                peers[peer].setdefault("meta", out["info"])
                for stab in ((0, 1) if args.stability else (0,)):
                    s = summarize(out["runs"], stab)
                    results[(peer, label, H, stab)] = s
                    unit = "sections" if peer == "manlab" else "points"
                    log(f"H={H:3d} {NAMES[peer]}{' + stability' if stab else ''}: "
                        f"{s['steps']} {unit}, {s['wall_s']:.3f} s (first run "
                        f"{s['first_s']:.3f} s), omega end {s['param_end']:.4f}, folds "
                        f"{fmt_folds(s['folds'])}"
                        + (f", stability changes {fmt_folds(s['stability_changes'])}"
                           if stab else ""))
    finally:
        if tmp is not None and not errors:
            tmp.cleanup()
        elif tmp is not None:
            log(f"drivers and logs kept in {folder}")

    conditions = (f"{threads}; load average {load0:.1f} at the start, "
                  f"{os.getloadavg()[0]:.1f} at the end")
    text = report(results, args, peers, settings, oct_version, conditions, not_run)
    print("\n" + text)
    ran = any(key[0] in PEERS for key in results)
    if ran and not args.no_write:
        write_section("bench_manlab", text)
        log("updated benchmarks/RESULTS.md")
    elif not ran:
        log("no peer ran: RESULTS.md not updated")
    return 1 if errors else 0


def report(results: dict, args, peers: dict, settings, oct_version, conditions: str,
           not_run: list[str]) -> str:
    stab = args.stability
    versions = [f"anm {anm.__version__}"] + ([f"GNU Octave {oct_version}"] if oct_version
                                              else [])
    for p, i in peers.items():
        cls = i.get("meta", {}).get("class")
        versions.append(f"{NAMES[p]} {i['version']}" + (f" ({cls})" if cls else ""))
    lines = ["## MANLAB and NLvib in the same run (`benchmarks/bench_manlab.py`)", "",
             f"Machine: {machine()}; {platform.platform()}, {os.cpu_count()} CPUs; "
             f"{conditions}. " + "; ".join(versions) + "."
             + (f" Not run: {'; '.join(not_run)}." if not_run else ""), "",
             "The forced Duffing of issue 21 (zeta 0.05, gamma 1, F 0.1, omega 0.5 -> 3); "
             f"each tool warm: the median of {args.repeats} run(s) after an untimed one, in "
             "one process per tool, setting and H. anm: `anm.continuation` (order 20, tol "
             "1e-8); + stability = `branch.stability()` + `branch.special_points()`. "
             + ("MANLAB: its ANM chained as its `forwardcontinuation` chains the sections, "
                "without the GUI, system construction included; + stability = "
                "`StabilityCheck` on (Hill); its folds located on its series. "
                if "manlab" in peers else "")
             + ("NLvib: HB_residual (AFT, analytical Jacobian) + solve_and_continue (fsolve "
                "tol 1e-10); + stability = shooting_residual's monodromy matrix (Newmark, 256 "
                "steps a period) at every point, NLvib's own Floquet analysis; its folds by a "
                "parabola through its three points around each turning point (at the points "
                "themselves in brackets). " if "nlvib" in peers else "")
             + "Ratios: the peer's time over anm's (branch against branch, with stability "
             "against with stability). Folds: against the reference (1.2287354913, "
             "1.1579517117) and against anm's at the same H (the larger of the two errors).",
             "",
             "| H | tool | settings | steps or points | branch (s) | ratio | "
             + ("+ stability (s) | ratio | " if stab else "")
             + "folds vs reference | vs anm | stability |",
             "|" + "---|" * (9 + (2 if stab else 0))]
    for H in args.harmonics:
        a = results.get(("anm", "", H))
        if a is None:
            continue
        anm_f = two_folds(a["folds"])
        lines.append(f"| {H} | anm | order 20, tol 1e-8 | {a['steps']} steps | "
                     f"{fmt_s(a['wall_s'])} | 1 | "
                     + (f"{fmt_s(a['stab_s'])} | 1 | " if stab else "")
                     + f"{fmt_e(fold_error(a['folds'], REF_FOLDS))} | 0 | "
                     + (f"{a['unstable_points']} of {a['points']} points unstable; "
                        f"{'; '.join(a['special'])}" if stab else "-") + " |")
        for peer, label, _ in settings:
            r0 = results.get((peer, label, H, 0))
            r1 = results.get((peer, label, H, 1))
            r = r1 or r0
            if r is None:
                lines.append(f"| {H} | {NAMES[peer]} | {label} | failed | - | - | "
                             + ("- | - | " if stab else "") + "- | - | - |")
                continue
            unit = "sections" if peer == "manlab" else "points"
            extra = ""
            if r.get("folds_at_points"):
                extra = f" [{fmt_e(fold_error(r['folds_at_points'], REF_FOLDS))}]"
            st = "-"
            if r1 is not None:
                st = (f"{r1['unstable_steps']} {unit} unstable; changes at "
                      f"{', '.join(f'{c:.6f}' for c in r1['stability_changes']) or 'none'}")
            lines.append(
                f"| {H} | {NAMES[peer]} | {label} | {r['steps']} {unit} | "
                f"{fmt_s(r0 and r0['wall_s'])} | {fmt_ratio(r0 and r0['wall_s'], a['wall_s'])} | "
                + (f"{fmt_s(r1 and r1['wall_s'])} | "
                   f"{fmt_ratio(r1 and r1['wall_s'], a['stab_s'])} | " if stab else "")
                + f"{fmt_e(fold_error(r['folds'], REF_FOLDS))}{extra} | "
                  f"{fmt_e(fold_error(r['folds'], anm_f))} | {st} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
