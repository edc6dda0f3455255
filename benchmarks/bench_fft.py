"""Products by FFT against products by the DFT matrices, against H (anm.hbm.FFT_MIN_HARMONICS).

The harmonic balance moves between coefficients and time samples: `to_samples` (E, Ed) and
`to_coefficients` (A).  From `anm.hbm.FFT_MIN_HARMONICS` harmonics on they are FFTs instead
of matrix products.  Timed side by side, compiled, in one process, on the Duffing system
(3 unknowns) and on the 4-DOF gear pair (11 unknowns, 2 quadratic terms per mesh): the
residual (synthesis of every unknown, the products, the projection) and one Taylor order's
right side of the ANM recursion (`continuation._order_rhs`, the products of the orders).

    python benchmarks/bench_fft.py [--no-write]
"""

from __future__ import annotations

import argparse
import importlib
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
from anm import gears, hbm  # noqa: E402
from anm.hbm import HarmonicBalance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
cont = importlib.import_module("anm.series")
ORDER = 20


def timed(fn, *args, repeat=300):
    jax.block_until_ready(fn(*args))
    out = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat // 5):
            y = fn(*args)
        jax.block_until_ready(y)
        out.append((time.perf_counter() - t0) / (repeat // 5))
    return statistics.median(out)


def measure(qs, H):
    hb = HarmonicBalance.build(qs, H)
    ops = hb.ops
    rng = np.random.default_rng(0)
    U0, U1 = (jnp.asarray(rng.normal(size=hb.size)) for _ in range(2))
    times = {}
    for fft in (False, True):
        hbm.FFT_MIN_HARMONICS = 0 if fft else 10**9          # the transforms' switch
        res = jax.jit(lambda o, U: hbm.residual.__wrapped__(o, U))
        rhs = jax.jit(lambda o, st: cont._order_rhs(o, st, ORDER, ORDER)[0])
        state = jax.jit(cont._recursion_start, static_argnames="order")(ops, U0, U1,
                                                                        order=ORDER)
        times[fft] = (timed(res, ops, U0), timed(rhs, ops, state))
    return hb.size, hb.M, times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    default = hbm.FFT_MIN_HARMONICS
    duffing = anm.build(anm.load_system(ROOT / "systems/duffing.yaml"))
    pair = gears.model(gears.load_train(ROOT / "systems/trains/table1_pair.yaml"),
                       level="lateral", harmonics=16).system
    pair = anm.build(pair, pair.continuation.parameter)
    rows = []
    try:
        for name, qs, Hs in (("Duffing", duffing, (16, 32, 64, 128, 256, 400)),
                             ("4-DOF gear pair", pair, (16, 32, 64, 128, 256, 400))):
            for H in Hs:
                size, M, t = measure(qs, H)
                rows.append((name, H, size, M, t))
                print(name, H, size, M, t, flush=True)
    finally:
        hbm.FFT_MIN_HARMONICS = default
    lines = ["| system | H | unknowns | samples M | residual: matrices [us] | FFT [us] | "
             "matrices / FFT | order's right side: matrices [us] | FFT [us] | matrices / FFT |",
             "|" + "---|" * 10]
    for name, H, size, M, t in rows:
        (rm, om), (rf, of) = t[False], t[True]
        lines.append(f"| {name} | {H} | {size} | {M} | {1e6 * rm:.0f} | {1e6 * rf:.0f} | "
                     f"**{rm / rf:.2f}** | {1e6 * om:.0f} | {1e6 * of:.0f} | **{om / of:.2f}** |")
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        write_section("FFT products", f"""## Products by FFT against the DFT matrices (`benchmarks/bench_fft.py`)

Compiled, side by side in one process (medians): the residual and one Taylor order's right side
(order {ORDER} of the ANM recursion), with the transforms between coefficients and time samples
done by the DFT matrices E, Ed, A or by FFTs. anm uses FFTs from `anm.hbm.FFT_MIN_HARMONICS` =
{default} harmonics on. Machine: {machine()}.

{table}
""")


if __name__ == "__main__":
    main()
