"""A/B: this checkout against another one (e.g. the commit before a change), side by side.

The cases of bench_core (the Duffing branch at H = 5, 25, 100), bench_gear_pair (the Table 1
pair at 400 shaft harmonics: the lattice branch, torsional and lateral, and steps of the full
balance on the sparse LU) and bench_stability (a branch's Floquet stability and special
points), each timed warm (compiled by a first run) in a fresh process per checkout, the two
checkouts alternated `--rounds` times; the table gives the medians and the ratio this/other
(above 1: this checkout is slower).  Only public API that both versions have is used.

    git worktree add ../base HEAD~3
    python benchmarks/bench_ab.py ../base [--rounds 2] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, write_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, statistics, sys, time, warnings
warnings.simplefilter("ignore")
import anm
from anm import gears
case, repeats = sys.argv[1], int(sys.argv[2])
root = sys.argv[3]

def system():
    if case.startswith("duffing_H"):
        return anm.load_system(f"{root}/systems/duffing.yaml"), {"harmonics": int(case[9:])}
    if case.startswith("pair_"):
        level = "lateral" if "lateral" in case else "torsional"
        tr = gears.load_train(f"{root}/systems/trains/table1_pair.yaml")
        s = gears.model(tr, level=level, harmonics=400, fundamental="shaft").system
        return s, ({"solver": "sparse", "max_steps": 4} if "sparse" in case else {})
    if case.startswith("stability_"):
        name = case[len("stability_"):]
        s = anm.load_system(f"{root}/systems/{name}.yaml")
        return s, ({"harmonics": 25} if name == "duffing" else {})
    raise SystemExit(f"unknown case {case}")

s, kw = system()

def run():
    b = anm.continuation(s, **kw)
    if case.startswith("stability_"):
        for a in ("_anm_floquet", "_anm_special", "floquet", "special"):
            if hasattr(b, a):
                setattr(b, a, None)
        b.stable
        b.special_points()
    return b

b = run()
times = []
for _ in range(repeats):
    t0 = time.perf_counter()
    b = run()
    times.append(time.perf_counter() - t0)
print(json.dumps({"median": statistics.median(times), "min": min(times), "steps": len(b.steps)}))
'''

CASES = ("duffing_H5", "duffing_H25", "duffing_H100", "pair_torsional", "pair_lateral",
         "pair_torsional_sparse", "stability_duffing", "stability_nlvib_2dof")


def measure(tree: Path, case: str, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-c", WORKER, case, str(repeats), str(tree)],
                         env=env, capture_output=True, text=True, cwd=tree)
    if out.returncode:
        raise RuntimeError(f"{case} in {tree}: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other checkout (its root)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    other = args.other.resolve()
    rows = []
    for case in args.cases:
        mine, theirs = [], []
        for _ in range(args.rounds):                 # alternated: A B A B
            theirs.append(measure(other, case, args.repeats))
            mine.append(measure(ROOT, case, args.repeats))
        a = statistics.median(m["median"] for m in mine)
        b = statistics.median(m["median"] for m in theirs)
        rows.append((case, a, b, a / b, mine[0]["steps"], theirs[0]["steps"]))
        print(f"{case:24s} this {a:8.3f} s  other {b:8.3f} s  ratio {a / b:5.2f}  "
              f"steps {mine[0]['steps']}/{theirs[0]['steps']}", flush=True)
    rev = subprocess.run(["git", "-C", str(other), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True).stdout.strip()
    here = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    body = [f"### A/B against {rev} (this: {here}{'' if not dirty() else ' + changes'})", "",
            f"Machine: {machine()}. Warm wall time of each case, medians of {args.repeats} "
            f"runs in a fresh process per checkout, the checkouts alternated {args.rounds} "
            "times. Ratio: this / other.", "",
            "| case | this [s] | other [s] | ratio | steps (this/other) |", "|---|---|---|---|---|"]
    body += [f"| {c} | {a:.3f} | {b:.3f} | {r:.2f} | {s1}/{s2} |" for c, a, b, r, s1, s2 in rows]
    if not args.no_write:
        write_section("ab", "\n".join(body))
    print("\n".join(body))


def dirty() -> bool:
    return bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "anm"],
                               capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
