"""anm against peer Python packages, on two cases: the forced Duffing oscillator and the gear pair.

    duffing  systems/duffing.yaml:  x'' + 0.1 x' + x + 0.1 x^3 = 0.18 cos(omega t),
             omega 0.5 -> 1.6, H = 15 harmonics
    gear     systems/gear_pair_natural.yaml (thesis eq. 26, Table 1 data):
             x'' + 2 zeta x' + k(t) g(x) = F, mesh stiffness k(t) (8 harmonics of omega), smoothed
             backlash g(x) = x + sqrt((x-1)^2 + 4 eta^2)/2 - sqrt((x+1)^2 + 4 eta^2)/2,
             omega 0.3 -> 1.5, H = 30 harmonics

Each peer gets its own virtual environment under benchmarks/.peers/<name> (created and
`pip install`ed here when missing; pyHarm-os pins an old jax, hence one venv per peer) and a driver
script benchmarks/peers/<name>_<case>.py run as a subprocess with that venv's python.  A driver
prints one JSON line {"folds", "wall_s", "H", "notes", ...}: the two folds (turning points of
omega) and the wall time of the computation, warm (second run) where the peer compiles.  Each
driver is run at the peer's default settings first; if it does not give both folds within 1e-4 of
the reference, it is rerun with tightened settings ("tight") and that is the row reported.  anm is
timed in this process on the same case (one compiling call, then the median of timed calls).

Reference folds, from periodic shooting (time integration, no harmonic truncation): Duffing
1.103377838 (upper) and 1.100155035 (lower); gear pair: see GEAR_REF
(benchmarks/peers/gear_reference.py computes them).

    python benchmarks/bench_peers.py [--cases duffing gear] [--peers NAME ...] [--reinstall]
                                     [--no-write]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import anm  # noqa: E402
from _common import machine, write_section  # noqa: E402

PEERS_DIR = HERE / ".peers"
DRIVERS = HERE / "peers"
GEAR_REF = (0.8334882241, 0.7105317603)  # benchmarks/peers/gear_reference.py (shooting)
CASES = {
    "duffing": dict(
        system=ROOT / "systems" / "duffing.yaml", H=15, ref=(1.103377838, 1.100155035),
        section="Peers", title="Peers: Duffing frequency response",
        what="`systems/duffing.yaml` at H = 15: x'' + 0.1 x' + x + 0.1 x^3 = 0.18 cos(omega t), "
             "omega 0.5 -> 1.6"),
    "gear": dict(
        system=ROOT / "systems" / "gear_pair_natural.yaml", H=30, ref=GEAR_REF,
        section="Peers gear pair", title="Peers: the gear pair (thesis eq. 26)", more_H=(60, 90, 120),
        what="`systems/gear_pair_natural.yaml` at H = 30: x'' + 2 zeta x' + k(t) g(x) = F with "
             "the mesh stiffness k(t) of 8 harmonics of omega and the smoothed backlash g(x) = "
             "x + sqrt((x-1)^2 + 4 eta^2)/2 - sqrt((x+1)^2 + 4 eta^2)/2 (Table 1 data: zeta "
             "0.0706, F 0.473, eta 0.05), omega 0.3 -> 1.5; anm recasts the natural equation "
             "itself (two square-root auxiliaries). The peers evaluate g(x(t)) on time "
             "samples (AFT); anm's quadratic recast also truncates the auxiliaries "
             "sqrt((x-+1)^2 + 4 eta^2) at H harmonics, so at equal H its lower fold is less "
             "accurate (the rows at H = 60, 90, 120 show the convergence)"),
}
TOL = 1e-4
INSTALL_TIMEOUT = 900
RUN_TIMEOUT = 600

# name -> (pip requirement, distribution name for the version)
PEERS = {
    "pyharm-os": ("pyHarm-os", "pyHarm-os"),
    "mousai": ("mousai", "mousai"),
    "harmonicbalance": ("harmonicbalance", "harmonicbalance"),
    "jaxcont": ("jaxcont", "jaxcont"),
    "bice": ("bice", "bice"),
    "xpplab": ("xpplab", "xpplab"),
    "bifpy": ("bifpy", "bifpy"),
}

# Peers that install but have no driver: why they cannot run this case (as judged from their
# documentation and source; see the report in RESULTS.md).
NO_DRIVER = {
    "bice": "no harmonic-balance or forced-periodic continuation: its continuation works on "
            "PDE/ODE steady states (and autonomous time-periodic orbits by finite differences in "
            "time); a driver with a hand-written HB residual was not written within the budget",
    "xpplab": "XPPAUT/AUTO continues equilibria and autonomous periodic orbits by collocation "
              "(no harmonics); the forced case needs the autonomous-oscillator trick in an .ode "
              "file, not written within the budget",
}


def log(msg: str) -> None:
    print(msg, flush=True)


def venv_python(name: str) -> Path:
    return PEERS_DIR / name / "bin" / "python"


def ensure_venv(name: str, reinstall: bool) -> tuple[Path | None, str]:
    """(python of the peer's venv, '') or (None, reason) when it cannot be installed."""
    req, dist = PEERS[name]
    env = PEERS_DIR / name
    failed = env / "INSTALL_FAILED"
    py = venv_python(name)
    if reinstall and env.exists():
        shutil.rmtree(env)
    if failed.exists():
        return None, failed.read_text().strip()
    if py.exists() and version_of(py, dist):
        return py, ""
    PEERS_DIR.mkdir(parents=True, exist_ok=True)
    log(f"[{name}] creating {env.relative_to(ROOT)} and installing {req} (can take minutes)")
    if not py.exists():
        subprocess.run(["python3", "-m", "venv", str(env)], check=True)
    try:
        r = subprocess.run([str(py), "-m", "pip", "install", "-q", req], capture_output=True,
                           text=True, timeout=INSTALL_TIMEOUT)
        ok, out = r.returncode == 0, (r.stdout + r.stderr)
    except subprocess.TimeoutExpired:
        ok, out = False, f"timed out after {INSTALL_TIMEOUT} s"
    if not ok or not version_of(py, dist):
        lines = [ln for ln in out.splitlines() if ln.strip() and not ln.startswith("WARNING")]
        why = next((ln.strip() for ln in lines if "No such file or directory" in ln
                    or "command not found" in ln), None) or next(
            (ln.strip() for ln in lines if "rror" in ln and "subprocess" not in ln),
            lines[-1].strip() if lines else "unknown error")
        reason = f"pip install {req} failed: {why}"
        if "gfortran" in why:
            reason += " (its build compiles AUTO's Fortran; no gfortran here)"
        failed.write_text(reason + "\n")  # not retried until --reinstall
        (env / "install.log").write_text(out)
        return None, reason
    return py, ""


def version_of(py: Path, dist: str) -> str:
    r = subprocess.run([str(py), "-c", "import importlib.metadata as m, sys; "
                        f"print(m.version({dist!r}))"], capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else ""


def run_driver(py: Path, name: str, case: str, mode: str) -> dict:
    """Run a driver in its venv; cwd = the venv (pyHarm writes a .pyHarm/ kernel file there)."""
    script = DRIVERS / f"{name}_{case}.py"
    H = CASES[case]["H"]
    t0 = time.perf_counter()
    try:
        r = subprocess.run([str(py), str(script), str(H), mode], capture_output=True, text=True,
                           timeout=RUN_TIMEOUT, cwd=py.parent.parent)
    except subprocess.TimeoutExpired:
        return {"error": f"driver timed out after {RUN_TIMEOUT} s ({mode})"}
    elapsed = time.perf_counter() - t0
    for line in reversed(r.stdout.splitlines()):
        if line.startswith("{"):
            out = json.loads(line)
            out["process_s"] = elapsed
            return out
    tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["no output"]
    return {"error": f"driver failed (rc {r.returncode}, {mode}): {tail[0][:200]}"}


def fold_errors(folds: list[float], ref) -> list[float] | None:
    """Errors vs the (upper, lower) reference; None unless both folds are there."""
    if len(folds) < 2:
        return None
    f = sorted(folds, reverse=True)[:2]
    return [f[0] - ref[0], f[1] - ref[1]]


def max_error(folds, ref) -> float | None:
    """The larger of the two fold errors (None unless both folds are there)."""
    e = fold_errors(folds, ref)
    return None if e is None else max(map(abs, e))


def accurate(res: dict, ref) -> bool:
    e = fold_errors(res.get("folds", []), ref)
    return e is not None and max(map(abs, e)) <= TOL


def time_anm(case: str, repeats: int, H: int | None = None) -> dict:
    H = H or CASES[case]["H"]
    system = anm.load_system(CASES[case]["system"]).replace(harmonics=H)
    t0 = time.perf_counter()
    anm.continuation(system)
    cold = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        b = anm.continuation(system)
        walls.append(time.perf_counter() - t0)
    folds = [f["param"] for f in b.folds()]
    return {"folds": folds, "wall_s": statistics.median(walls), "cold_s": cold, "H": H,
            "notes": f"{len(b.steps)} ANM steps, folds from Branch.folds() (root finding on the "
                     f"series); warm = median of {repeats} after one compiling call "
                     f"(cold {cold:.2f} s)"}


def fmt_err(e: list[float] | None, folds: list[float]) -> str:
    if e is None:
        return f"{len(folds)} fold(s) found: " + ", ".join(f"{f:.9f}" for f in folds) \
            if folds else "no fold found"
    return f"{e[0]:+.1e} / {e[1]:+.1e}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--peers", nargs="*", default=list(PEERS), choices=list(PEERS))
    ap.add_argument("--repeats", type=int, default=3, help="timed anm calls (median)")
    ap.add_argument("--reinstall", action="store_true", help="recreate the peers' venvs")
    ap.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = ap.parse_args(argv)
    for case in args.cases:
        text = run_case(case, args)
        print("\n" + text)
        if not args.no_write:
            write_section(CASES[case]["section"], text)
        args.reinstall = False


def run_case(case: str, args) -> str:
    """The peers against anm on one case: the RESULTS.md section, as text."""
    c = CASES[case]
    H, ref_folds = c["H"], c["ref"]
    ref = time_anm(case, args.repeats)
    log(f"[{case}] anm {getattr(anm, '__version__', '?')}: H={H} warm "
        f"{ref['wall_s'] * 1e3:.1f} ms, folds {ref['folds']}")
    rows = [("**anm**", getattr(anm, "__version__", "?"), H, "defaults (order 20, tol 1e-8)",
             ref["wall_s"], fmt_err(fold_errors(ref["folds"], ref_folds), ref["folds"]), "1",
             ref["notes"], max_error(ref["folds"], ref_folds))]
    for H2 in c.get("more_H", ()):
        # the recast's auxiliaries are truncated at H harmonics too: more H for the same error
        r2 = time_anm(case, args.repeats, H2)
        rows.append(("**anm**", getattr(anm, "__version__", "?"), H2,
                     "defaults (order 20, tol 1e-8)", r2["wall_s"],
                     fmt_err(fold_errors(r2["folds"], ref_folds), r2["folds"]),
                     f"{r2['wall_s'] / ref['wall_s']:.1f}", r2["notes"],
                     max_error(r2["folds"], ref_folds)))

    for name in args.peers:
        req, dist = PEERS[name]
        py, reason = ensure_venv(name, args.reinstall)
        version = version_of(py, dist) if py else "-"
        if py is not None and name in NO_DRIVER:
            reason = NO_DRIVER[name]
        elif py is not None and not (DRIVERS / f"{name}_{case}.py").exists():
            reason = "no driver script"
        if reason:
            log(f"SKIP {name}: {reason}")
            rows.append((name, version, "-", "skipped", None, "-", "-", f"skipped: {reason}",
                         None))
            continue
        log(f"[{case}] [{name}] {version}: running driver (default settings)")
        res = run_driver(py, name, case, "default")
        first = res
        if "error" not in res and "skip" not in res and not accurate(res, ref_folds):
            e = fold_errors(res.get("folds", []), ref_folds)
            log(f"[{case}] [{name}] default settings: {fmt_err(e, res.get('folds', []))}; "
                f"rerunning with tightened settings")
            res = run_driver(py, name, case, "tight")
        if "error" in res or "skip" in res:
            why = res.get("error") or res.get("skip")
            log(f"SKIP {name}: {why}")
            rows.append((name, version, "-", "failed" if "error" in res else "skipped", None,
                         "-", "-", f"skipped: {why}", None))
            continue
        e = fold_errors(res["folds"], ref_folds)
        settings = res.get("settings", "?")
        note = res.get("notes", "")
        if res is not first:
            fe = fold_errors(first.get("folds", []), ref_folds)
            note = (f"at default settings: {fmt_err(fe, first.get('folds', []))}"
                    + (f" ({first['error']})" if "error" in first else "") + "; " + note)
        log(f"[{case}] [{name}] {settings}: wall {res['wall_s']:.3f} s, folds {res['folds']} -> "
            f"{fmt_err(e, res['folds'])}")
        rows.append((name, version, res.get("H", H), settings, res["wall_s"],
                     fmt_err(e, res["folds"]), f"{res['wall_s'] / ref['wall_s']:.0f}", note,
                     max_error(res["folds"], ref_folds)))

    lines = [f"## {c['title']} (`benchmarks/bench_peers.py`)", "",
             f"Machine: {machine()}.", "",
             f"{c['what']}. Fold errors = (upper, lower) fold minus the shooting reference "
             f"({ref_folds[0]}, {ref_folds[1]}). Each peer runs in its own venv "
             f"(`benchmarks/.peers/`) via `benchmarks/peers/<name>_{case}.py`, first at its "
             "default settings, then with tightened ones if a fold is missing or off by more "
             f"than {TOL:g}. Wall = the computation only, warm (second run) for peers that "
             "compile (pyHarm-os: numba; jaxcont: jax), cold for pure numpy/scipy peers; anm = "
             f"median of {args.repeats} warm calls. Ratio = peer wall / anm wall (anm at "
             f"H = {H}); at equal accuracy = peer wall / the wall of the fastest anm row "
             "whose two fold errors are both no larger than the peer's larger one.", "",
             "| peer | version | H | settings | wall (s) | fold error (upper / lower) | "
             "peer / anm | peer / anm at equal accuracy | notes |",
             "|---|---|---|---|---|---|---|---|---|"]
    ours = [(r[4], r[8]) for r in rows if r[0] == "**anm**" and r[8] is not None]
    for name, version, h, settings, wall, err, ratio, note, emax in rows:
        w = "-" if wall is None else f"{wall:.3f}"
        equal = "-"
        if name != "**anm**" and emax is not None:
            fits = [t for t, e in ours if e <= emax]
            r = wall / min(fits) if fits else None
            equal = ("anm less accurate in these rows" if r is None
                     else f"{r:.1f}" if r < 10 else f"{r:.0f}")
        lines.append(f"| {name} | {version} | {h} | {settings} | {w} | {err} | {ratio} | "
                     f"{equal} | {note.replace('|', '/')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
