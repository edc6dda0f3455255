"""A quasi-periodic gear response against speed: the ANM torus branch against an RK4 sweep.

`systems/trains/table1_pair_ripple.yaml`: the Table 1 pair (16 mesh harmonics) with a 100 Hz
torque ripple on its output, from 1000 to 3000 rpm, two ways, in one process, both warm (after a
run that compiles everything):

- the quasi-periodic branch (`anm.continuation` of the train's system: the balance on the
  torus of the mesh frequency and 100 Hz, H2 = 4), which gives the RMS transmission error at
  every speed of the range;
- an RK4 sweep of the same smoothed equations at K speeds (spaced so that the mesh frequency is
  no simple fraction of 100 Hz), each started from the previous speed's last state, run D
  periods of the ripple to settle and R more to average (the Hann-windowed RMS).

Equal accuracy: the sweep's (D, R) are doubled until its RMS at every one of the K speeds is
within TARGET (relative) of the branch's; the branch agrees with long RK4 runs to better than
that (notebooks/quasi_periodic.ipynb).  Ratio = sweep time / branch time.

    python benchmarks/bench_quasiperiodic.py [--no-write] [--speeds 11]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from _common import machine, write_section

ROOT = Path(__file__).resolve().parents[1]
TARGET = 1e-4
RPM = (1000.0, 3000.0)


def sweep(anm, gm, system, speeds, settle, average, y0):
    from anm import timeint

    o = gm.ode(exact=False)
    nu = system.parameters["omega2"]
    out, y = [], np.asarray(y0, dtype=float)
    for rpm in speeds:
        w = float(gm.omega(rpm))
        per = w / nu                                  # mesh periods per ripple period
        rec = timeint.record(o, w, y0=y, periods=int(np.ceil(average * per)),
                             discard=int(np.ceil(settle * per)))
        out.append(rec.rms("d_g1_g2"))
        y = rec.Y[-1, :len(o.names)]
    return np.array(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--speeds", type=int, default=11, help="speeds of the RK4 sweep")
    args = ap.parse_args(argv)
    import anm
    from anm import gears

    path = ROOT / "systems" / "trains" / "table1_pair_ripple.yaml"
    gm = gears.model(gears.load_train(path))
    system = gm.system.replace(continuation={"end": float(gm.omega(RPM[1]))})
    golden = (np.sqrt(5) - 1) / 2
    speeds = np.linspace(*RPM, args.speeds) + 37.0 * golden   # no simple ratio to 100 Hz
    speeds[-1] = min(speeds[-1], RPM[1] - 1.0)
    branch = anm.continuation(system)                          # compile
    y0 = np.zeros(len(gm.ode(exact=False).names))
    sweep(anm, gm, system, speeds[:2], 1, 1, y0)
    t0 = time.perf_counter()
    branch = anm.continuation(system)
    t_branch = time.perf_counter() - t0
    ref = np.array([branch.rms("d_g1_g2", U=branch.at(float(gm.omega(r)))[0][None])[0]
                    for r in speeds])
    rows, settle, average = [], 2, 4
    while True:
        t0 = time.perf_counter()
        got = sweep(anm, gm, system, speeds, settle, average, y0)
        t = time.perf_counter() - t0
        err = float(np.max(np.abs(got - ref) / ref))
        rows.append((settle, average, t, err))
        if err <= TARGET or settle > 256:
            break
        settle, average = 2 * settle, 2 * average
    table = "\n".join(f"| RK4 sweep, {args.speeds} speeds, settle {d} + average {r} ripple "
                      f"periods each | {t:.2f} | {e:.1e} |" for d, r, t, e in rows)
    d, r, t_sweep, e = rows[-1]
    per_point = t_sweep / args.speeds * len(branch)     # RK4 at every point the branch has
    body = f"""## Quasi-periodic branch against an RK4 sweep (`benchmarks/bench_quasiperiodic.py`)

Machine: {machine()}.

`systems/trains/table1_pair_ripple.yaml`: the Table 1 pair (16 mesh harmonics) with a 10 %
torque ripple at 100 Hz on its output, RMS transmission error from {RPM[0]:g} to {RPM[1]:g} rpm.
The ANM branch on the torus (H2 = {system.quasi_periodic.harmonics}: {len(branch)} points,
{branch.stats.get('solver', '')}) against RK4 sweeps of the same smoothed equations at
{args.speeds} speeds (each from the previous speed's state), their settling and averaging
doubled until every speed's RMS is within {TARGET:g} of the branch's. Both warm, in one run.

| method | wall [s] | largest RMS difference to the branch (relative) |
|---|---|---|
| ANM quasi-periodic branch, every speed of the range | {t_branch:.2f} | |
{table}
| RK4 at the branch's {len(branch)} speeds, at {TARGET:g} | {per_point:.1f} (estimated) | |
| **ratio RK4 sweep of {args.speeds} speeds at {TARGET:g} / branch** | **{t_sweep / t_branch:.1f}** | |
| **ratio RK4 at the branch's {len(branch)} speeds / branch** | **{per_point / t_branch:.1f}** | |

The sweep's time per speed is that of its last row; the estimate at the branch's points
multiplies it by their number (the branch gives every speed in between too, and its folds).
The branch's RMS at a speed is the average over the whole torus; an RK4 record's converges to
it only as the record covers the torus (it never does where the mesh frequency is a simple
fraction of 100 Hz: the sweep's speeds avoid those).
"""
    print(body)
    if not args.no_write:
        write_section("Quasi-periodic branch", body)


if __name__ == "__main__":
    main()
