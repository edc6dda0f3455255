"""Command line: ``anm continue system.yaml [-o out.h5] [--plot out.png]``.

Bad input prints one line (file, line, what to do) and exits with code 2; ``--debug`` shows the
traceback instead.  An interrupted or failed continuation still writes what it computed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .system import SOLVERS

EXIT_INPUT = 2
#: the norms a branch diagram draws (anm.units.NORMS, kept here so that `anm --help` imports
#: nothing heavy)
_NORMS = ("rms", "p2p", "max", "mean")
_NORM_HELP = ("what the diagram draws of the unknown: rms (alternating RMS, the mean removed), "
              "p2p (peak-to-peak), max (max |x(t)|), mean; default rms for a system with units "
              "(geartrains, in um against rpm), max otherwise")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="anm", description="Branches of periodic solutions by "
                                "harmonic balance and the Asymptotic Numerical Method.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("continue", help="continue a branch of periodic solutions")
    c.add_argument("system", nargs="?", help="system YAML file (not needed with --from; a "
                   "branch file here is taken as --from)")
    c.add_argument("--from", dest="from_", metavar="BRANCH.h5",
                   help="switch branches: start from a special point of this branch")
    c.add_argument("--point", type=int, metavar="K",
                   help="with --from: the special point [K] listed by `anm continue`")
    c.add_argument("--free", metavar="P",
                   help="with --from and a fold, period-doubling or Neimark-Sacker --point: "
                        "continue it in this second parameter (a fold curve: where the "
                        "branches jump, against P)")
    c.add_argument("--to", type=float, metavar="VALUE",
                   help="with --free: the value of P to continue the fold towards")
    c.add_argument("--harmonics2", type=int, metavar="H2", default=8,
                   help="with --from and a Neimark-Sacker --point: the harmonics of the "
                        "torus' second frequency (default 8; the torus is continued over the "
                        "branch's range)")
    c.add_argument("-o", "--output", help="HDF5 result (default: `output` in the file, else "
                   "<system>.h5)")
    c.add_argument("--plot", help="branch diagram PNG (default: beside the HDF5 file)")
    c.add_argument("--no-plot", action="store_true", help="do not draw the branch diagram")
    c.add_argument("--var", help="unknown whose amplitude the diagram shows (default: a "
                   "train's first transmission error, else the first unknown)")
    c.add_argument("--norm", choices=list(_NORMS), help=_NORM_HELP)
    c.add_argument("--markers", action="store_true",
                   help="mark the step end points on the branch diagram")
    c.add_argument("--harmonics", type=int, help="override `harmonics`")
    c.add_argument("--auxiliary-harmonics", metavar="auto|N",
                   help="override `auxiliary_harmonics` (the recast's auxiliaries' harmonics; "
                        "auto: 3 x harmonics; N >= harmonics)")
    c.add_argument("--order", type=int, help="override the series order")
    c.add_argument("--max-steps", type=int, help="override `max_steps`")
    c.add_argument("--solver", choices=list(SOLVERS),
                   help="override `solver`: auto (default) solves only the harmonic lattice of "
                        "the excitation where it applies, and takes a sparse LU for large "
                        "block-sparse systems; full every harmonic (dense LU); sparse every "
                        "harmonic with a sparse LU")
    c.add_argument("--lattice", choices=["auto", "full"],
                   help="override `lattice`: auto (default) solves only the harmonic lattice of "
                        "the excitation where it applies; full every harmonic")
    c.add_argument("--linear-solver", choices=["auto", "dense", "sparse"],
                   help="override `linear_solver`: auto (default: the sparse LU where it "
                        "pays), dense, sparse")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument("--no-stability", action="store_true",
                   help="skip the Floquet multipliers (monodromy of the orbit) at the points "
                        "(with --free: the codimension-two points on the curve)")
    c.add_argument("--no-estimate", action="store_true",
                   help="skip the error estimates of the points (the natural equations' "
                   "Newton correction, anm.accuracy)")
    c.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    r = sub.add_parser("recast", help="print the quadratic form of a system and optionally "
                       "write it as a system file")
    r.add_argument("system", help="system YAML file")
    r.add_argument("-o", "--output", help="write the quadratic form as YAML (accepted by "
                   "`anm continue` unchanged)")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    m = sub.add_parser("simulate", help="RK4 time integration: steady states, sweeps, ramps")
    m.add_argument("system", help="system YAML file")
    what = m.add_mutually_exclusive_group(required=True)
    what.add_argument("--at", nargs="+", metavar="VALUE",
                      help="steady state(s) at these values of the continuation parameter; "
                      "a speed with its unit (3000rpm) where the system has a speed scale "
                      "(geartrains)")
    what.add_argument("--sweep", choices=["up", "down", "both"],
                      help="quasi-static run-up/run-down over the continuation range")
    what.add_argument("--ramp", nargs=3, metavar=("START", "END", "DURATION"),
                      help="parameter ramped from START to END in DURATION (model time units), "
                      "with order tracking; a train's speeds and time with units: "
                      "--ramp 1000rpm 5000rpm 0.5s")
    m.add_argument("--range", nargs=2, metavar=("FROM", "TO"),
                   help="sweep range (default: the continuation start and end); in rpm with "
                   "the unit: --range 1000rpm 5000rpm")
    m.add_argument("--points", type=int, default=41, help="sweep points (default 41)")
    m.add_argument("--orders", type=int, nargs="+",
                   help="orders tracked in a ramp, in harmonics of the fundamental (default: a "
                   "geartrain's first three harmonics of each mesh frequency, else 1 2 3)")
    m.add_argument("--max-order", type=float, metavar="K",
                   help="with --ramp: the highest order of the order map and waterfall "
                   "(default: the highest of --orders, plus 1)")
    m.add_argument("--spectrum", action="store_true",
                   help="with --at: the amplitude of every harmonic of the steady state(s), "
                   "printed and drawn (<plot>_spectrum.png); a geartrain's transmission errors "
                   "[um], mesh and bearing forces [N], another system's unknowns (--var, "
                   "default all)")
    m.add_argument("--steps-per-period", type=int, default=256, help="RK4 steps per period")
    m.add_argument("--exact", action="store_true",
                   help="exact non-smooth forms instead of the smoothed ones")
    m.add_argument("--branch", help="an HDF5 branch to compare the sweep with")
    m.add_argument("-o", "--output", help="HDF5 result (default <system>_<kind>.h5)")
    m.add_argument("--plot", help="plot PNG (default beside the HDF5 file)")
    m.add_argument("--no-plot", action="store_true")
    m.add_argument("--var", help="unknown to plot (default: first)")
    m.add_argument("--no-progress", action="store_true")
    m.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    pl = sub.add_parser("plot", help="branch diagram of an HDF5 branch, with simulations overlaid")
    pl.add_argument("branch", help="HDF5 branch file")
    pl.add_argument("--overlay", nargs="+", default=[], help="simulation HDF5 files to overlay")
    pl.add_argument("-o", "--output", help="PNG (default <branch>.png)")
    pl.add_argument("--var", help="unknown (default: a train's first transmission error, "
                    "else the first unknown)")
    pl.add_argument("--norm", choices=list(_NORMS), help=_NORM_HELP)
    pl.add_argument("--harmonic", type=int, help="plot this harmonic's magnitude instead")
    pl.add_argument("--markers", action="store_true", help="mark the step end points")
    pl.add_argument("--dynamic-factor", action="store_true",
                    help="a geartrain's branch: the dynamic factor (largest mesh force / static "
                    "mesh force) of every mesh against rpm instead (default PNG "
                    "<branch>_dynamic_factor.png)")
    pl.add_argument("--train", help="with --dynamic-factor: the train file the branch was "
                    "computed from (default: the one stored in the branch file)")
    pl.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    cb = sub.add_parser("campbell", help="Campbell diagram of a geartrain: its modes against the "
                        "mesh orders, critical speeds in rpm, mode shapes")
    cb.add_argument("train", help="geartrain YAML file (docs/gears.md)")
    cb.add_argument("--model", choices=["torsional", "lateral", "planar"],
                    help="model level (default: the file's)")
    cb.add_argument("--rpm", type=float, nargs=2, metavar=("FROM", "TO"),
                    help="speed range of the reference gear [rpm] (default: the file's speed.rpm)")
    cb.add_argument("--mesh-harmonics", type=int, default=3,
                    help="harmonics of each mesh frequency drawn as orders (default 3)")
    cb.add_argument("--shaft-orders", action="store_true",
                    help="also draw once per revolution of every shaft")
    cb.add_argument("--plot", help="the diagram (PNG, PDF, ...); the mode shapes go beside it as "
                    "<name>_modes.<ext> unless --modes-plot is given")
    cb.add_argument("--modes-plot", help="the mode shapes figure")
    cb.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    ra = sub.add_parser("rattle", help="rattle index of every mesh of a geartrain (RK4 of the "
                        "exact model)")
    ra.add_argument("train", help="geartrain YAML file (docs/gears.md)")
    ra.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (default 1)")
    ra.add_argument("--dt", type=float, default=1e-6, help="RK4 step [s] (default 1e-6)")
    ra.add_argument("--every", type=int, default=10, help="keep every n-th step (default 10)")
    ra.add_argument("--threshold", type=float, default=0.05,
                    help="authenticity threshold on |F_D| as a fraction of its maximum (eq. 62; "
                    "default 0.05, 0 to switch off)")
    ra.add_argument("--from", dest="t_from", type=float, default=0.0,
                    help="RMS and plot from this time [s] on (skip the start transient)")
    ra.add_argument("--model", choices=["torsional", "lateral", "planar"],
                    help="model level (default: the file's)")
    ra.add_argument("-o", "--output", help="HDF5 result (default <train>_rattle.h5)")
    ra.add_argument("--plot", help="PNG (default beside the HDF5 file)")
    ra.add_argument("--no-plot", action="store_true")
    ra.add_argument("--no-progress", action="store_true")
    ra.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    sw = sub.add_parser("sweep", help="parameter study: one continuation per parameter set, "
                        "on Dask distributed (docs/sweep.md)")
    sw.add_argument("study", help="study YAML file")
    sw.add_argument("--scheduler", help="address of a running Dask scheduler (default: a "
                    "LocalCluster on this machine)")
    sw.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    sw.add_argument("--no-progress", action="store_true")
    sw.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    ex = sub.add_parser("export", help="write a result file (branch, simulation or study) as "
                        "a CSV table with units in the header")
    ex.add_argument("file", help="HDF5 file of anm continue, anm simulate or anm sweep")
    ex.add_argument("--csv", nargs="?", const="", required=True, metavar="OUT.csv",
                    help="write CSV (default <file>.csv beside it)")
    ex.add_argument("--run", help="a study's run (run_0003) to export as a branch (default: the "
                    "study's summary table)")
    ex.add_argument("--debug", action="store_true", default=argparse.SUPPRESS)
    k = sub.add_parser("check", help="validate a system file and print its quadratic form")
    k.add_argument("system", help="system YAML file")
    k.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    return p


def main(argv=None) -> int:
    from . import interrupt

    try:
        args = _parser().parse_args(argv)
    except KeyboardInterrupt:
        return 130
    # SIGINT, SIGTERM, SIGHUP: a continuation stops at its next step boundary and writes what is
    # done; the other commands stop at once (both: a second signal stops at once)
    try:
        with interrupt.stop_on_signals(at_boundary=args.command == "continue"):
            return _run(args)
    except KeyboardInterrupt:
        print("anm: interrupted", file=sys.stderr)
        return interrupt.exit_code()


def _run(args) -> int:
    try:
        if args.command == "continue":
            return _continue(args)
        if args.command in ("check", "recast"):
            return _check(args)
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "plot":
            return _plot(args)
        if args.command == "rattle":
            return _rattle(args)
        if args.command == "campbell":
            return _campbell(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "export":
            return _export(args)
    except Exception as exc:  # noqa: BLE001 - the CLI's job is a one-line message
        from .errors import AnmError

        if args.debug:
            raise
        if isinstance(exc, AnmError):
            print(f"anm: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_INPUT
        print(f"anm: internal error ({type(exc).__name__}): {_one_line(exc)} -- rerun with "
              "--debug for the traceback and report it", file=sys.stderr)
        return 1
    return 0


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def _simulate(args) -> int:
    import time
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from . import timeint
    from .errors import InputError
    from .io import load, save_simulation
    from .system import load_system

    gm = _gear_model(args.system)
    if gm is not None and gm.hbm_issues:     # e.g. torques in Hz: time integration only
        if not args.ramp:
            raise InputError("; ".join(gm.hbm_issues) + ". Steady states and sweeps need "
                             "excitations periodic in the speed: run a --ramp of the exact "
                             "model (--exact), or `anm rattle`", source=args.system)
        if not args.exact:
            raise InputError("; ".join(gm.hbm_issues) + ". Integrate this train's exact "
                             "model instead: add --exact", source=args.system)
    quasi = (gm.equations if gm is not None else load_system(args.system)).quasi_periodic
    if quasi is not None and not args.ramp:
        raise InputError(f"the response is quasi-periodic (a second frequency, "
                         f"{quasi.frequency}, unrelated to the speed: an excitation in Hz): no "
                         "steady state is periodic, so --at and --sweep do not apply. Continue "
                         "its torus (`anm continue`), or run a --ramp of the exact model "
                         "(--exact)", source=args.system)
    # a train integrates GearModel.ode: its step bounded by the fastest mode, and with --exact
    # its exact model (thesis ch. 2: the squeeze film, load-dependent stiffness tables and
    # excitations in Hz included), over its smoothed system's unknowns, units and settings
    system = gm.equations if gm is not None else load_system(args.system)
    model = gm.ode(exact=args.exact) if gm is not None else system
    _simulate_values(args, system)                  # rpm and s converted to model units
    _check_simulate_arguments(args, system)
    units = system.units
    var = args.var or (units.show[0] if units is not None and units.show else
                       next(iter(system.equations)))
    kind = "steady" if args.at else ("ramp" if args.ramp else f"sweep-{args.sweep}")
    stem = Path(args.system).stem
    out = Path(args.output or f"{stem}_{kind.replace('-both', '')}.h5")
    png = _plot_path(args, out)
    t0 = time.perf_counter()
    kw = dict(steps_per_period=args.steps_per_period, exact=args.exact)
    settings = {"command": "anm simulate", "kind": kind, **kw}
    lines = []
    if args.ramp:
        start, end, duration = args.ramp
        if args.orders is None:      # a train's mesh orders (harmonics of its fundamental)
            meshes = set(gm.orders.values()) if gm is not None else {1}
            args.orders = sorted({k * h for h in meshes for k in (1, 2, 3)})
        # at least 8 samples per period of the highest order tracked or mapped
        top = max(max(args.orders), args.max_order or 0)
        samples = max(32, 8 * int(np.ceil(top)))
        r = timeint.ramp(model, start, end, duration, orders=args.orders, exact=args.exact,
                         samples_per_period=samples,
                         steps_per_sample=max(1, -(-args.steps_per_period // samples)),
                         progress=not args.no_progress)
        save_simulation(out, system, "ramp", r, settings | {"ramp": args.ramp})
        results = {"ramp": out}
        lines.append(f"{system.name}: ramp {r.parameter} {start:g} -> {end:g} in {duration:g}"
                     f"{_ramp_units(system, start, end, duration)}, "
                     f"{len(r.t)} samples, orders {args.orders} tracked")
    else:
        if args.at:
            values = {"steady": np.array(args.at)}
        else:
            if args.range:
                lo, hi = args.range
            elif system.continuation is not None:
                lo, hi = system.continuation.start, system.continuation.end
            else:
                raise InputError("give --range FROM TO (the system has no continuation range)")
            grid = np.linspace(min(lo, hi), max(lo, hi), args.points)
            values = {}
            if args.sweep in ("up", "both"):
                values["sweep-up"] = grid
            if args.sweep in ("down", "both"):
                values["sweep-down"] = grid[::-1]

        def run(item):
            k, v = item
            return k, timeint.sweep(model, v, progress=not args.no_progress and len(values) == 1,
                                    **kw)

        if "steady" in values:       # independent points: spread over the cores
            import os

            vals = values["steady"]
            with ThreadPoolExecutor(max_workers=min(len(vals), os.cpu_count() or 1)) as pool:
                done = {"steady": list(pool.map(lambda x: timeint.steady_state(model, x, **kw),
                                                vals))}
        else:
            with ThreadPoolExecutor(max_workers=len(values)) as pool:   # up and down side by side
                done = dict(pool.map(run, values.items()))
        results, found = {}, {}
        branch = load(args.branch) if args.branch else None
        for k, states in done.items():
            path = out if len(done) == 1 else out.with_name(f"{out.stem}_{k.split('-')[-1]}.h5")
            save_simulation(path, system, k, states, settings)
            results[k] = path
            lines.append(f"{system.name}: {k}, {len(states)} points"
                         f"{_sweep_range(system, states, k)}, "
                         f"{sum(not s.periodic for s in states)} not periodic")
            for s in states if k == "steady" else []:
                lines.append(_steady_line(system, s, var))
            if k != "steady":
                other = done.get("sweep-down" if k == "sweep-up" else "sweep-up")
                found[k] = _sweep_lines(lines, states, other, var, gm, system, branch)
    if args.spectrum:
        spectra = _spectrum_lines(lines, done["steady"], gm, system, args)
    lines.append(f"  wall time {time.perf_counter() - t0:.2f} s")
    if png is not None:
        if args.ramp:
            lines += _ramp_plots(r, var, gm, args, png)
        else:
            lines += _sweep_plots(results, var, gm, branch, found, png)
            if args.spectrum:
                lines += _spectrum_plot(spectra, gm, system, png)
    lines += [f"  wrote {p}" for p in results.values()]
    print("\n".join(lines))
    return 0


# -- units on the command line (anm.units): values in rpm and s, results in the system's units


def _speed_of(system) -> bool:
    """Whether values of the continuation parameter convert to a speed (the system has a
    speed scale and is continued in omega)."""
    u = getattr(system, "units", None)
    parameter = system.continuation.parameter if system.continuation else "omega"
    return u is not None and u.speed is not None and parameter == "omega"


def _value(system, v, digits: int = 10) -> str:
    """A value of the continuation parameter as the summaries say it: "4246.62 rpm" where it
    is a speed, else the number."""
    if _speed_of(system):
        return f"{system.units.rpm(v):.7g} {system.units.speed.unit}"
    return f"{v:.{digits}g}"


def _at(branch, v, digits: int = 10) -> str:
    """ "omega = 0.443569855", or for a system with a speed "4246.62 rpm (omega =
    0.443569855)"."""
    text = f"{branch.parameter} = {v:.{digits}g}"
    if _speed_of(branch.system) and branch.parameter == "omega":
        return f"{_value(branch.system, v)} ({text})"
    return text


def _simulate_values(args, system) -> None:
    """`anm simulate`'s --at, --range and --ramp converted to model units in `args` (a speed
    with its unit, 3000rpm, by the system's speed scale; a duration in s by its time scale;
    a bare number is in model units).  A unit on a system without that scale, or on a
    parameter that is not the speed, is an InputError naming the option."""
    from .errors import InputError
    from .units import parse_duration, parse_speed

    parameter = system.continuation.parameter if system.continuation else "omega"

    def speeds(values, option):
        out = [parse_speed(v, system, option) for v in values]
        if any(g for _, g in out) and parameter != "omega":
            raise InputError(f"{option} {' '.join(values)}: the continuation parameter of "
                             f"{system.name} is {parameter}, not the speed: give values of "
                             f"{parameter} (bare numbers)", source=system.source)
        return out

    if args.at:
        args.at = [v for v, _ in speeds(args.at, "--at")]
    for option in ("range", "ramp"):
        raw = getattr(args, option)
        if not raw:
            continue
        (a, ga), (b, gb) = speeds(raw[:2], f"--{option}")
        if ga != gb:
            raise InputError(f"--{option} {' '.join(raw)}: give both speeds with their unit "
                             f"({system.units.speed.unit}) or both as omega (bare numbers)",
                             source=system.source)
        if option == "range":
            args.range = [a, b]
            continue
        d, gd = parse_duration(raw[2], system, "--ramp")
        if ga and not gd:
            raise InputError(f"--ramp {' '.join(raw)}: with speeds in "
                             f"{system.units.speed.unit} give the duration in "
                             f"{system.units.time.unit if system.units.time else 's'} (e.g. "
                             "0.5s); a bare number is in model time units",
                             source=system.source)
        args.ramp = [a, b, d]


def _ramp_units(system, start, end, duration) -> str:
    """ " (1000 -> 5000 rpm in 0.5 s)" for a system with units, else ""."""
    u = system.units
    if not _speed_of(system):
        return ""
    t = f" in {duration * u.time.scale:.4g} {u.time.unit}" if u.time is not None else ""
    return f" ({_value(system, start)} -> {_value(system, end)}{t})"


def _sweep_range(system, states, kind: str) -> str:
    if not (_speed_of(system) and kind != "steady" and states):
        return ""
    return f" over {_value(system, states[0].value)} .. {_value(system, states[-1].value)}"


def _steady_line(system, state, var: str) -> str:
    """The summary of one steady state: in model units (peak and RMS of `var`), or for a
    system with units the speed and the mean, alternating RMS and peak-to-peak of each shown
    quantity (and of `var`) in their units."""
    u = system.units
    if u is None:
        return (f"  {state.value:.8g}: peak {var} {state.peak[var]:.8g}, rms "
                f"{state.rms[var]:.8g}; {state.message}")
    head = (f"  {_value(system, state.value)} ({system.continuation.parameter} = "
            f"{state.value:.8g})" if _speed_of(system) else f"  {state.value:.8g}")
    lines = [f"{head}: {state.message}"]
    for name in dict.fromkeys([*u.show, var]):
        s = u.unknowns.get(name)
        if s is None or name not in state.coefficients:
            continue
        mean = state.coefficients[name][0] * s.scale
        ac = state.ac_rms.get(name, float("nan")) * s.scale
        p2p = state.p2p.get(name, float("nan")) * s.scale
        lines.append(f"    {u.label(name)} ({name}): mean {mean:.5g} {s.unit}, alternating RMS "
                     f"{ac:.5g} {s.unit}, peak-to-peak {p2p:.5g} {s.unit}")
    return "\n".join(lines)


def _quantity_lines(branch) -> list[str]:
    """The summary's lines on the quantities a system with units shows (a train: its
    transmission errors): the range of the static mean, and the largest alternating RMS and
    peak-to-peak at the points, with where they are."""
    import numpy as np

    from .units import column, table

    u = getattr(branch.system, "units", None)
    t = getattr(branch, "physical", None) or table(branch)
    if u is None or t is None or not len(t):
        return []
    out = []
    derived = [c[:-4] for c in t.columns if c.endswith(".rms") and c[:-4] not in u.unknowns]
    for name in (*u.show, *derived):            # and the quantities that are not unknowns
        if column(name, "rms") not in t:
            continue
        unit = t.units[column(name, "rms")]
        label = u.label(name) if name in u.unknowns else \
            t.meanings[column(name, "rms")].split(":")[0]
        mean = t[column(name, "mean")]
        parts = [f"static mean {np.min(mean):.4g} .. {np.max(mean):.4g} {unit}"]
        for which, what in (("rms", "alternating RMS"), ("p2p", "peak-to-peak")):
            v = t[column(name, which)]
            k = int(np.nanargmax(v))
            parts.append(f"{what} up to {v[k]:.4g} {unit} at {_at(branch, branch.param[k], 8)}")
        out.append(f"  {label} ({name}): " + "; ".join(parts))
    return out


#: the largest omega `anm simulate` integrates (above, a period is below 1e-5 time units)
MAX_OMEGA = 1e6


def _check_simulate_arguments(args, system) -> None:
    """`anm simulate`'s numbers, checked before anything runs (InputError naming the option)."""
    import math

    from .errors import InputError
    from .system import suggest

    parameter = system.continuation.parameter if system.continuation else "omega"

    def error(message):
        return InputError(message, source=system.source)

    def value(v, option):
        if not math.isfinite(v):
            raise error(f"{option} {v}: give a finite value of {parameter}")
        if parameter == "omega" and not 0 < v <= MAX_OMEGA:
            raise error(f"{option} {v:g}: omega, the angular frequency, must be positive "
                        f"and at most {MAX_OMEGA:g}")

    for v in args.at or ():
        value(v, "--at")
    for v in args.range or ():
        value(v, "--range")
    if args.ramp:
        start, end, duration = args.ramp
        value(start, "--ramp")
        value(end, "--ramp")
        if not (math.isfinite(duration) and 0 < duration <= 1e7):
            raise error(f"--ramp {start:g} {end:g} {duration:g}: the duration must be "
                        "positive and at most 1e7 time units")
    if args.steps_per_period < 1:
        raise error(f"--steps-per-period {args.steps_per_period}: give at least 1 (default "
                    "256)")
    if args.points < 2:
        raise error(f"--points {args.points}: a sweep needs at least 2 points")
    if args.spectrum and not args.at:
        raise error("--spectrum is for steady states: give --at VALUE [VALUE ...]")
    if args.max_order is not None:
        if not args.ramp:
            raise error("--max-order is for the order map of a ramp: give --ramp START END "
                        "DURATION")
        if not (math.isfinite(args.max_order) and 0 < args.max_order <= 1000):
            raise error(f"--max-order {args.max_order:g}: give a positive order, at most "
                        "1000")
    if args.var is not None and args.var not in system.equations:
        raise error(f"--var {args.var!r} is not an unknown ({', '.join(system.equations)})"
                    f"{suggest(args.var, system.equations)}")


def _gear_model(path):
    """The geartrain model of a train file (top-level ``gears:``), else None: `anm simulate`
    then draws against the reference gear's speed in rpm (GearModel.rpm) and in physical
    units."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(data, dict) or "gears" not in data or "equations" in data:
        return None
    from .gears import load_train, model

    return model(load_train(path))


def _speed_text(gm, value) -> str:
    """" (3000 rpm)" for a geartrain, else ""."""
    return "" if gm is None else f" ({float(gm.rpm(value)):.6g} rpm)"


def _sweep_lines(lines, states, other, var, gm, system, branch):
    """The jumps of a sweep (against the opposite sweep `other`, where run), and with a
    `branch` its folds and the sweep's distance to it, appended to the summary `lines`.
    Returns the jumps."""
    import numpy as np

    from . import timeint
    from .plot import train_units

    found = timeint.sweep_jumps(states, var, other)
    scale, unit = train_units(gm, var) if gm is not None else (1.0, "")
    parameter = system.continuation.parameter if system.continuation else "omega"
    for j in found:
        lines.append("  " + j.describe(f"max |{var}(t)|", unit, scale,
                                       x=None if gm is None else gm.rpm, xunit="rpm"))
    if not found:
        lines.append(f"  no jump of max |{var}(t)| (no change between neighbouring points "
                     f"stands out of the trend: anm.timeint.jumps)")
    if branch is not None:
        c = timeint.compare(branch, states, var)
        folds = ", ".join(f"{f:.6g}{_speed_text(gm, f)}" for f in c["folds"]) or "none"
        d = np.array([r["distance"] for r in c["points"]], dtype=float)
        lines.append(f"  branch folds at {parameter} = {folds}")
        if d.size and not np.all(np.isnan(d)):
            k = int(np.nanargmax(d))
            at = c["points"][k]["value"]
            lines.append(f"  largest relative distance of the alternating RMS of {var} to the "
                         f"branch's stable points {d[k]:.2g}, at {parameter} = {at:.6g}"
                         f"{_speed_text(gm, at)}")
    return found


def _sweep_plots(results, var, gm, branch, found, png) -> list:
    """The sweeps (or steady states) over the branch, jumps marked, in rpm for a train."""
    from .io import load_simulation
    from .plot import speed_axis, sweep_plot, train_units

    sims = [load_simulation(p) for p in results.values()]
    parameter = str(sims[0]["parameter"])
    x, xlabel = speed_axis(gm, parameter)
    scale, unit = train_units(gm, var) if gm is not None else (1.0, "")
    jumps = [j for js in found.values() for j in js]
    sweep_plot(sims, var=var, branch=branch, jumps=jumps, x=x, xlabel=xlabel, yscale=scale,
               unit=unit, path=png)
    return [f"  wrote {png}"]


def _order_axis(gm, system):
    """(factor, what) of the orders: a train's harmonics of the fundamental as orders of the
    reference gear's speed, else multiples of omega."""
    if gm is None:
        return 1.0, "omega"
    return float(gm.fundamental_order), f"{gm.train.speed_gear} speed"


def _ramp_plots(r, var, gm, args, png) -> list:
    """A ramp's tracked orders (`png`), its order map and waterfall (beside it:
    <png>_order_map, <png>_waterfall)."""
    from . import timeint
    from .plot import order_map, ramp_plot, speed_axis, train_units, waterfall

    x, xlabel = speed_axis(gm, r.parameter)
    scale, unit = train_units(gm, var) if gm is not None else (1.0, "")
    factor, what = _order_axis(gm, None)
    kw = dict(x=x, xlabel=xlabel, yscale=scale, unit=unit, order_scale=factor, order_of=what)
    ramp_plot(r, var, path=png, **kw)
    top = args.max_order if args.max_order is not None else max(args.orders) + 1
    sp = timeint.order_spectra(r, var, max_order=top)
    omap = png.with_name(png.stem + "_order_map" + png.suffix)
    wf = png.with_name(png.stem + "_waterfall" + png.suffix)
    order_map(sp, path=omap, **kw)
    waterfall(sp, path=wf, **kw)
    return [f"  wrote {png}", f"  wrote {omap}", f"  wrote {wf}"]


def _spectrum_lines(lines, states, gm, system, args) -> list:
    """The spectrum of each steady state (a train's transmission errors and forces, else the
    unknowns), as a table in the summary `lines`.  Returns the spectra."""
    import numpy as np

    from . import timeint

    factor, what = _order_axis(gm, system)
    spectra = []
    for st in states:
        parameter = system.continuation.parameter if system.continuation else "omega"
        label = (f"{float(gm.rpm(st.value)):.6g} rpm" if gm is not None
                 else f"{parameter} = {st.value:.6g}")
        if gm is not None:
            from .gears.forces import train_spectrum

            sp = train_spectrum(gm, st, exact=args.exact, label=label)
        else:
            sp = timeint.spectrum(st, [args.var] if args.var else None, label=label)
        spectra.append(sp)
        names = list(sp.amplitude)
        head = [f"{n} [{sp.units[n]}]" if sp.units.get(n) else n for n in names]
        lines.append(f"  spectrum at {st.value:.8g}{_speed_text(gm, st.value)}: amplitude per "
                     f"harmonic of the fundamental"
                     + (f" (order: multiples of the {what})" if gm is not None else ""))
        cols = ["harmonic"] + (["order", "f [Hz]"] if gm is not None else []) + head
        width = [max(12, len(c) + 2) for c in cols]
        lines.append("   " + "".join(c.rjust(w) for c, w in zip(cols, width)))
        mean = ["mean"] + (["0", "0"] if gm is not None else []) + \
            [f"{sp.mean[n]:.5g}" for n in names]
        lines.append("   " + "".join(c.rjust(w) for c, w in zip(mean, width)))
        top = {n: float(np.max(sp.amplitude[n])) if sp.amplitude[n].size else 0.0
               for n in names}
        for i, k in enumerate(sp.harmonics):
            amps = [sp.amplitude[n][i] for n in names]
            # the harmonics that matter: those of any signal at 1e-3 of its own largest
            if not any(top[n] > 0 and a >= 1e-3 * top[n] for a, n in zip(amps, names)):
                continue
            row = [str(int(k))]
            if gm is not None:
                order = k * factor
                row += [f"{order:.6g}", f"{order * float(gm.rpm(st.value)) / 60:.6g}"]
            row += [f"{a:.5g}" for a in amps]
            lines.append("   " + "".join(c.rjust(w) for c, w in zip(row, width)))
        if gm is not None and gm.level == "torsional":
            lines.append("   (torsional model: rigid bearings, which carry the mesh forces F_)")
    return spectra


def _spectrum_plot(spectra, gm, system, png) -> list:
    from .plot import spectrum_plot

    factor, what = _order_axis(gm, system)
    path = png.with_name(png.stem + "_spectrum" + png.suffix)
    title = (f"{system.name}: amplitude per harmonic of the steady state (RK4)"
             + (", orders of the " + what if gm is not None else ""))
    spectrum_plot(spectra, order_scale=factor, order_of=what, path=path, title=title)
    return [f"  wrote {path}"]


def _plot(args) -> int:
    from .io import load, load_simulation
    from .plot import check_arguments, check_overlay

    if args.dynamic_factor or args.train:
        return _dynamic_factor(args)
    sims = [load_simulation(p) for p in args.overlay]       # (quicker to read than a branch)
    branch = load(args.branch)
    if not hasattr(branch, "steps"):                        # a fold curve (anm.twoparam)
        from .plot import fold_curve_plot

        png = Path(args.output) if args.output else Path(args.branch).with_suffix(".png")
        _check_image_path(png, "-o")
        fold_curve_plot(branch, path=png)
        print(f"wrote {png}")
        return 0
    units = branch.system.units
    var = check_arguments(branch, args.var or (units.show[0] if units is not None and units.show
                                               else None),
                          args.harmonic, source=args.branch, option="--")
    for p, sim in zip(args.overlay, sims):
        check_overlay(sim, var, source=p)
    png = Path(args.output) if args.output else Path(args.branch).with_suffix(".png")
    _check_image_path(png, "-o")
    try:
        png.parent.mkdir(parents=True, exist_ok=True)   # as the HDF5 outputs' folders are
        _diagram(branch, var, args.norm, args.harmonic, png, sims, markers=args.markers)
    except OSError as exc:                              # a full disk, a read-only place...
        from .errors import InputError

        raise InputError(f"cannot write the plot file {png}: "
                         f"{exc.strerror or _one_line(exc)}") from None
    print(f"wrote {png}")
    return 0


def _diagram(branch, var, norm, harmonic, png, overlays=(), markers: bool = False) -> None:
    """The branch diagram of `anm continue` and `anm plot`: as before for a system without
    units and no --norm (max |var(t)| against the parameter), else in the system's units
    (anm.plot.physical_diagram: a train's transmission error, alternating RMS in um, against
    rpm)."""
    from .plot import branch_diagram, physical_diagram

    if getattr(branch.system, "units", None) is None and norm is None:
        branch_diagram(branch, var=var, harmonic=harmonic, path=png, overlays=overlays,
                       markers=markers)
    else:
        physical_diagram(branch, var=var, norm=norm, harmonic=harmonic, path=png,
                         overlays=overlays, markers=markers)


def _check_image_path(png: Path, option: str) -> None:
    """Before drawing: an image type matplotlib writes, and a writable place (a missing folder
    is created when it is written)."""
    import matplotlib

    from .errors import InputError

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    _check_writable(png, "plot")
    kinds = Figure().canvas.get_supported_filetypes()
    suffix = png.suffix.lstrip(".").lower()
    if suffix not in kinds:
        what = f"unknown image type {png.suffix!r}" if suffix else "no image type (extension)"
        raise InputError(f"{option} {png}: {what}; end the name with one of "
                         f"{', '.join('.' + k for k in sorted(kinds))}")


def _plot_path(args, out: Path) -> Path | None:
    """The plot beside the HDF5 output (or --plot, none with --no-plot); both paths are checked
    writable, and the plot's image type known, before any computation."""
    png = None if args.no_plot else (Path(args.plot) if args.plot else out.with_suffix(".png"))
    _check_writable(out, "output")
    if png is not None:
        _check_image_path(png, "--plot")
    return png


def _check_writable(path: Path, what: str) -> None:
    """Fail before the computation, not after it, on a path that cannot be written."""
    from .writer import check_target

    check_target(path, what)


def _branch_target(out: Path, interrupted: bool) -> Path:
    """Where a branch is written: `out`, except that an interrupted run never replaces a
    complete earlier result (or a file that is not an anm branch): it goes beside it, to
    ``<stem>.partial<suffix>``."""
    if not interrupted or not out.exists():
        return out
    from .io import open_hdf5

    try:
        with open_hdf5(out, "an anm branch file")[1] as f:
            if f.attrs.get("status") == "interrupted":    # an earlier partial result
                return out
    except (OSError, ValueError):                        # InputError: not an HDF5 file
        pass
    return out.with_name(f"{out.stem}.partial{out.suffix}")


def _save_branch(branch, out: Path, settings: dict) -> tuple[Path, str | None]:
    """Write `branch` to `out`; if that fails, to a temporary file.  Returns (the path
    written, a line saying what went wrong, or None)."""
    import tempfile

    from .errors import AnmError

    try:
        branch.save(out, settings=settings)
        return out, None
    except (OSError, AnmError) as exc:
        reason = _one_line(exc)
    fd, spare = tempfile.mkstemp(prefix=f"anm-{out.stem}-", suffix=out.suffix or ".h5")
    os.close(fd)
    branch.save(spare, settings=settings)
    return Path(spare), (f"  could not write {out} ({reason}): the branch is saved in {spare} "
                         "instead")


class _Neutral(Exception):
    """Carries the stability line of a conservative branch."""


def _unstable_ranges(branch, stable, special, speed=None) -> str:
    """The parameter intervals where the branch is unstable, each bounded by the located special
    point where stability changes (numbered as in the summary: "1.1034 [1] .. 1.1002 [2]"); a
    change with no special point located between its two points is bounded by the unstable
    point next to it ("~1.1022"); the ends of the branch bound the first and last intervals.
    `speed`: the conversion of the parameter to a speed, in which the bounds are then said."""
    s, param = branch.s, branch.param
    if speed is not None:
        param = speed(param)

    def said(v, digits):
        return f"{speed(v):.7g}" if speed is not None else f"{v:.{digits}g}"

    def bound(k):
        """The bound of a change of stability between points k and k + 1."""
        inside = [(i, r) for i, r in enumerate(special, 1) if s[k] <= r["s"] <= s[k + 1]]
        if inside:
            i, r = min(inside, key=lambda ir: abs(ir[1]["s"] - 0.5 * (s[k] + s[k + 1])))
            return f"{said(r['param'], 10)} [{i}]"
        return f"~{param[k if not stable[k] else k + 1]:.{7 if speed else 6}g}"

    out, begin = [], None
    for k, ok in enumerate(stable):
        if not ok and begin is None:
            begin = f"{param[0]:.{7 if speed else 8}g} (start)" if k == 0 else bound(k - 1)
        if ok and begin is not None:
            out.append(f"{begin} .. {bound(k - 1)}")
            begin = None
    if begin is not None:
        out.append(f"{begin} .. {param[-1]:.{7 if speed else 8}g} (end)")
    return "; ".join(out)


def _accuracy_note(branch) -> str:
    """The summary's line on the error estimates (computed and kept in the branch)."""
    import numpy as np

    from .accuracy import TARGET, error_estimates

    try:
        est = error_estimates(branch)
    except KeyboardInterrupt:
        return "  error estimate interrupted: the branch is written without it"
    except Exception as exc:  # noqa: BLE001 - the branch must still be written
        return f"  no error estimate: {_one_line(exc)}"
    k = est.worst()
    if k < 0:
        return "  no error estimate (no point could be judged)"
    e = est.error[k]
    line = (f"  largest estimated error {e:.1e} ({est.unknown[k]}) at "
            f"{_at(branch, branch.param[k], 8)}")
    if e > TARGET:
        over = int(np.sum(est.error > TARGET))
        line += (f"; above {TARGET:g} at {over} of {len(branch)} points: raise `harmonics` "
                 f"(now {branch.harmonics})")
    return line


def _resolution_flag(branch, point) -> str:
    """" -- under-resolved: ..." where the error estimates at the ends of the special point's
    step exceed UNDER_RESOLVED (its place and its very existence are then in doubt)."""
    import numpy as np

    from .accuracy import UNDER_RESOLVED

    acc = getattr(branch, "accuracy", None)
    if acc is None or len(acc.error) != len(branch):
        return ""
    k = int(point["step"])
    e = np.nanmax(acc.error[k:k + 2]) if 0 <= k < len(branch) - 1 else np.nan
    if not e > UNDER_RESOLVED:
        return ""
    return (f" -- under-resolved: estimated error {e:.1e} there, raise `harmonics` (now "
            f"{branch.harmonics})")


def _check(args) -> int:
    from .quadratic import build
    from .system import load_system

    system = load_system(args.system)
    qs = build(system)
    print(f"{system.name}: {qs.n} unknowns ({len(qs.auxiliaries)} auxiliaries from the recast), "
          f"{len(qs.terms)} terms, harmonics {system.harmonics}")
    print(qs.describe())
    if getattr(args, "output", None):
        from .writer import check_target, replacing

        text = qs.to_yaml(system)
        with replacing(check_target(args.output, "output")) as tmp:
            tmp.write_text(text)
        print(f"wrote {args.output}")
    return 0


def _special_point(source, k: int):
    """(the special point [k] of `source`, numbered from 1 as `anm continue` lists them, all
    of them), or InputError for a number out of range."""
    from .errors import InputError

    special = source.special_points()
    if not 1 <= k <= len(special):
        raise InputError(f"--point {k}: the branch has {len(special)} special points "
                         "(numbered from 1 in the summary of `anm continue`)")
    return special[k - 1], special


def _fold_curve(args, source) -> int:
    """`anm continue --from B.h5 --point K --free P --to V`: the fold [K] of the branch
    continued in P (anm.twoparam), written with its two-parameter diagram."""
    import time

    from .errors import InputError
    from .twoparam import KINDS, fold_curve, save_curve
    from .writer import check_target

    fold, special = _special_point(source, args.point)
    if str(fold["kind"]) not in KINDS:
        folds = [str(k) for k, p in enumerate(special, 1) if str(p["kind"]) in KINDS]
        raise InputError(f"--point {args.point} is a {str(fold['kind']).replace('_', ' ')}: "
                         "--free continues a fold, a period doubling or a Neimark-Sacker point"
                         + (f" (this branch's: {', '.join(folds)})" if folds else
                            " (this branch has none)"))
    stem = Path(args.from_).stem + f"_point{args.point}_{args.free}"
    out = check_target(Path(args.output or f"{stem}.h5"))
    png = _plot_path(args, out)
    t0 = time.perf_counter()
    ignored = [o for o in ("harmonics", "lattice", "solver", "auxiliary_harmonics")
               if getattr(args, o) is not None]
    if ignored:
        raise InputError(f"--{ignored[0].replace('_', '-')} does not apply with --free: a curve "
                         "keeps the branch's harmonics and lattice (continue the branch with "
                         "them first)")
    curve = fold_curve(source, fold, args.free, args.to, progress=not args.no_progress,
                       linear_solver=args.linear_solver,
                       **({"max_steps": args.max_steps} if args.max_steps else {}),
                       **({"order": args.order} if args.order else {}))
    save_curve(curve, out, {"command": "anm continue --free", "point": args.point})
    b = curve.branch
    lam, mu = curve.dense() if b.steps else (curve.lam, curve.mu)
    what = str(fold["kind"]).replace("_", " ")
    lines = [f"{source.system.name}: the {what} at {_at(source, fold['param'])} "
             f"continued in {args.free}: {curve.message}",
             f"  steps {len(b.steps)}, points {len(b)}, harmonics {b.harmonics}",
             f"  {args.free} reached [{mu.min():.8g}, {mu.max():.8g}]; the {what}'s "
             f"{source.parameter} [{lam.min():.8g}, {lam.max():.8g}]"
             + (f" = {_value(source.system, lam.min())} .. {_value(source.system, lam.max())}"
                if _speed_of(source.system) and source.parameter == "omega" else "")]
    for p in curve.limit_points():
        turn = "cusp (the two folds meet and vanish)" if p.cusp else \
            f"{args.free} turns back (the curve folds)"
        lines.append(f"  {turn} at {_at(source, p.lam)}, {args.free} = {p.mu:.10g}")
    crossings = []
    if not args.no_stability and len(b.steps):
        try:             # where another multiplier reaches the unit circle (codimension two)
            crossings = curve.crossings()
            for p in crossings:
                lines.append(f"  {p.name} at {_at(source, p.lam)}, {args.free} = {p.mu:.10g}")
        except Exception as exc:  # noqa: BLE001 - the curve is written without them
            lines.append(f"  codimension-two points not computed: {_one_line(exc)}")
    lines += [f"  wall time {time.perf_counter() - t0:.2f} s", f"  wrote {out}"]
    if png is not None:
        from .plot import fold_curve_plot

        axes = {}
        if _speed_of(source.system) and source.parameter == "omega":   # a train: in rpm, N m
            from .gears.model import parameter_label

            u = source.system.units
            axes = dict(x=u.rpm, xlabel=f"{u.speed.label or 'speed'} [{u.speed.unit}]",
                        ylabel=parameter_label(args.free) or f"{args.free} [model]",
                        title=f"{source.system.name}: its {curve.label} against the speed and "
                              f"{args.free}")
        fold_curve_plot(curve, path=png, crossings=crossings, **axes)
        lines.append(f"  wrote {png}")
    print("\n".join(lines))
    return 0 if curve.status.success else 1


#: the most points at which `anm continue` computes a torus' Lyapunov exponents
TORUS_STABILITY_POINTS = 40


def _torus_lines(branch) -> list[str]:
    """The summary's line on a quasi-periodic branch: its second frequency and truncation."""
    t = branch.torus
    if t is None:
        return []
    w2 = branch.omega2
    how = (f"free, from {w2[0]:.8g} to {w2[-1]:.8g}" if t.free else
           f"forced, {w2.min():.8g}" + (f" .. {w2.max():.8g}" if w2.max() > w2.min() else ""))
    return [f"  quasi-periodic: second frequency {t.frequency} ({how}); harmonics in the box "
            f"|k1| <= {branch.harmonics}, |k2| <= {t.H2}"]


def _torus_note(branch, progress: bool) -> str:
    """The stability line of a torus: its Lyapunov exponents at the points."""
    import numpy as np

    from .quasiperiodic import torus_stability, transversal

    every = max(1, -(-len(branch) // TORUS_STABILITY_POINTS))
    idx = np.arange(0, len(branch), every)
    try:
        exps, stable = torus_stability(branch, branch.points[idx], progress=progress)
        if every == 1:
            branch.torus_stability = (exps, stable)         # written with the branch
    except KeyboardInterrupt:
        return "  stability interrupted: the branch is written without it"
    except Exception as exc:  # noqa: BLE001 - the branch is written already
        return f"  stability not computed: {_one_line(exc)}"
    n_u = int(np.sum(~stable))
    where = ""
    if n_u:
        bad = branch.param[idx][~stable]
        where = f"; unstable on {branch.parameter} in [{bad.min():.8g}, {bad.max():.8g}]"
    at = "" if every == 1 else f" at every {every}th point"
    return (f"  stability (Lyapunov exponents along the torus, RK4{at}): {len(stable) - n_u} "
            f"stable, {n_u} unstable points{where}; largest transversal exponent "
            f"{max(float(np.max(transversal(branch, e))) for e in exps):.3g}")


def _continue(args) -> int:
    import time

    import numpy as np

    from .continuation import continuation
    from .system import load_system

    from .errors import InputError

    source = None
    if args.system and not args.from_ and Path(args.system).suffix.lower() in (".h5", ".hdf5"):
        args.from_, args.system = args.system, None       # `anm continue b.h5 --point K`
    if (args.free is None) != (args.to is None):
        raise InputError("--free P and --to VALUE go together: the second parameter of a fold "
                         "curve and the value to continue it towards")
    if args.free is not None and not args.from_:
        raise InputError("--free continues a fold of a computed branch: give --from BRANCH.h5 "
                         "--point K (K: a fold listed by `anm continue`)")
    if args.from_:
        from .io import load

        if args.point is None:
            raise InputError("--from needs --point K (a special point of that branch)")
        source = load(args.from_)
        if not hasattr(source, "steps"):
            raise InputError(f"--from {args.from_}: a fold curve's file, not a branch of "
                             "periodic solutions")
        system = source.system
        if args.free is not None:
            return _fold_curve(args, source)
    elif args.system is None:
        raise InputError("give a system file (or --from BRANCH.h5 --point K)")
    else:
        system = load_system(args.system)
    overrides = {}
    if args.harmonics is not None:
        overrides["harmonics"] = args.harmonics
    if args.auxiliary_harmonics is not None:
        aux = args.auxiliary_harmonics.strip()
        if aux != "auto" and not aux.isdigit():
            raise InputError(f"--auxiliary-harmonics must be auto or a whole number, got "
                             f"{args.auxiliary_harmonics!r}")
        overrides["auxiliary_harmonics"] = aux if aux == "auto" else int(aux)
    if args.order is not None:
        overrides["order"] = args.order
    if args.max_steps is not None:
        overrides["max_steps"] = args.max_steps
    if args.solver is not None:
        overrides["solver"] = args.solver
    if args.lattice is not None:
        overrides["lattice"] = args.lattice
    if args.linear_solver is not None:
        overrides["linear_solver"] = args.linear_solver
    if args.var is not None and args.var not in system.equations:
        from .errors import InputError

        raise InputError(f"--var {args.var!r} is not an unknown ({', '.join(system.equations)})")
    stem = Path(args.system).stem if args.system else Path(args.from_).stem + f"_point{args.point}"
    out = Path(args.output or (None if source else system.output) or f"{stem}.h5")
    png = _plot_path(args, out)
    t0 = time.perf_counter()
    if source is not None:
        from .switching import switch

        overrides.pop("harmonics", None)
        point = _special_point(source, args.point)[0]
        if str(point["kind"]) == "neimark_sacker":      # the torus born there
            from .quasiperiodic import torus_branch

            overrides.pop("solver", None)
            branch = torus_branch(source, point, harmonics2=args.harmonics2,
                                  progress=not args.no_progress, **overrides)
        else:
            branch = switch(source, point, progress=not args.no_progress, **overrides)
        system = branch.system
    else:
        # stability while continuing (the points and special points as they come)
        parameter = overrides.get("parameter") or getattr(system.continuation, "parameter",
                                                          None)
        live = not args.no_stability and parameter in system.parameters and \
            system.quasi_periodic is None
        branch = continuation(system, progress=not args.no_progress, stability=live,
                              **overrides)
    settings = {"command": "anm continue", "overrides": overrides}
    if len(branch):
        try:                            # a train's mesh forces [N], beside its units
            from .gears.forces import physical_of_branch

            branch.physical = physical_of_branch(branch)
        except Exception:  # noqa: BLE001 - the branch must still be written (without them)
            branch.physical = None
    interrupted = branch.status == "interrupted"
    target = _branch_target(out, interrupted)
    written, write_note = _save_branch(branch, target, settings)   # before the stability pass
    accuracy_note = None
    if not args.no_estimate and not interrupted and len(branch) and branch.torus is None:
        accuracy_note = _accuracy_note(branch)
    stability_note, stability_interrupted, listed = None, False, False
    if branch.status == "interrupted" and not args.no_stability:
        stability_note = ("  stability not computed (interrupted): `anm.load(file).stability()` "
                          "computes it from the file")
    elif not args.no_stability and len(branch) and branch.torus is not None:
        stability_note = _torus_note(branch, not args.no_progress)
    elif not args.no_stability and len(branch) and branch.parameter in branch.system.parameters:
        try:
            stable = branch.stable
            if system.free:
                dev = float(np.max(np.abs(np.abs(branch.multipliers) - 1)))
                raise _Neutral(f"  Floquet multipliers (conservative system with the unfolding "
                               f"{system.free!r}): on the unit circle to {dev:.1e}, neutral")
            n_u = int(np.sum(~stable))
            special = branch.special_points()
            speed = _speed_of(branch.system) and branch.parameter == "omega"
            ranges = _unstable_ranges(branch, stable, special,
                                      branch.system.units.rpm if speed else None)
            methods = [f.method for f in branch.floquet]
            how = "monodromy" if "hill" not in methods else "Hill" if "monodromy" not in \
                methods else f"monodromy, Hill at {methods.count('hill')} points"
            where = "" if speed else f"{branch.parameter} = "
            unit = f" {branch.system.units.speed.unit}" if speed else ""
            stability_note = (f"  stability ({how}): {len(stable) - n_u} stable, {n_u} unstable "
                              "points" + (f"; unstable on {where}{ranges}{unit}"
                                          if ranges else ""))
            listed = True               # the special points, folds included, listed below
            for k, r in enumerate(special, 1):
                mult = ", ".join(f"{m:.6g}" if abs(m.imag) < 1e-12 else f"{m:.4g}"
                                 for m in np.asarray(r["multipliers"]))
                stability_note += (f"\n  [{k}] {r['kind']} at {_at(branch, r['param'])} "
                                   f"(multipliers {mult})"
                                   + _resolution_flag(branch, r))
        except _Neutral as note:
            stability_note = str(note)
        except Exception as exc:  # noqa: BLE001 - the branch must still be written
            stability_note = f"  stability not computed: {_one_line(exc)}"
        except KeyboardInterrupt:
            stability_note = "  stability interrupted: the branch is written without it"
            branch.floquet = branch.special = None
            stability_interrupted = True
    if write_note is None:
        written, write_note = _save_branch(branch, target, settings)
    wall = time.perf_counter() - t0
    s = branch.stats
    folds = branch.folds()
    lines = [
        f"{system.name}: {branch.message}",
        f"  steps {s['steps']}, points {len(branch)}, Newton corrections {s['newton_corrections']}"
        f" ({s['newton_iterations']} iterations)"
        + (f", {s['branch_points_crossed']} taken across a branch point"
           if s.get("branch_points_crossed") else "")
        + f", harmonics {branch.harmonics}"
        f"{f' (auxiliaries {branch.H})' if branch.H != branch.harmonics else ''}, order "
        f"{system.continuation.order if not args.order else args.order}",
        *([f"  solver: {s['solver']}"] if s.get("solver") else []),
        f"  {branch.parameter} reached [{branch.param.min():.8g}, {branch.param.max():.8g}]"
        + (f" = {_value(system, branch.param.min())} .. {_value(system, branch.param.max())}"
           if _speed_of(system) and branch.parameter == "omega" else ""),
        *([] if listed else [
            "  folds at " + (", ".join(_at(branch, f["param"])
                                       + _resolution_flag(branch, f) for f in folds)
                             if folds else "none")]),
        *_quantity_lines(branch),
        *_torus_lines(branch),
        *([stability_note] if stability_note else []),
        *([accuracy_note] if accuracy_note else []),
        f"  wall time {wall:.2f} s (continuation {s['wall_time']:.3f} s)",
        write_note or f"  wrote {written}" + (f" (interrupted: {out} is left as it was)"
                                              if written != out else ""),
    ]
    if png is not None:
        from .plot import multipliers_plot

        _diagram(branch, args.var, args.norm, None, png, markers=args.markers)
        lines.append(f"  wrote {png}")
        if branch.torus is not None and len(branch):
            from .plot import torus_plot

            tpng = png.with_name(png.stem + "_torus" + png.suffix)
            torus_plot(branch, -1, path=tpng)
            lines.append(f"  wrote {tpng} (the torus at the last point)")
        if branch.torus is None and branch.has_stability():
            mpng = png.with_name(png.stem + "_multipliers" + png.suffix)
            multipliers_plot(branch, path=mpng)
            lines.append(f"  wrote {mpng}")
    print("\n".join(lines))
    if write_note is not None:
        return EXIT_INPUT
    if branch.status == "interrupted" or stability_interrupted:
        from . import interrupt

        return interrupt.exit_code()
    from .status import Status

    return 0 if Status.parse(branch.status).success else 1


if __name__ == "__main__":
    sys.exit(main())


def _rattle(args) -> int:
    import time

    import numpy as np

    from .errors import InputError
    from .gears import load_train, model
    from .gears import rattle

    train = load_train(args.train)
    if args.duration <= 0 or args.dt <= 0 or args.every < 1:
        raise InputError("--duration and --dt must be positive and --every at least 1")
    gm = model(train, args.model)
    out = Path(args.output or f"{Path(args.train).stem}_rattle.h5")
    png = _plot_path(args, out)
    t0 = time.perf_counter()
    o, t, Y = rattle.simulate(gm, args.duration, args.dt, args.every,
                              progress=not args.no_progress)
    sel = t / gm.omega_r >= args.t_from
    ri = rattle.from_states(gm, o, t[sel], Y[sel], threshold=args.threshold)
    from .timeint import vmapped

    te = {k: np.asarray(vmapped(o.eliminated["d_" + k])(t[sel], Y[sel], o.p()))[:, 0] * gm.L
          for k in ri.ri}
    settings = {"command": "anm rattle", "duration": args.duration, "dt": args.dt,
                "every": args.every, "threshold": args.threshold, "from": args.t_from,
                "model": gm.level}
    rattle.save(out, gm, ri, te, settings)
    print(f"{train.name}: {gm.level} model, {args.duration:g} s of RK4 (dt {args.dt:g} s) in "
          f"{time.perf_counter() - t0:.1f} s; rattle index from t = {args.t_from:g} s")
    for k in ri.ri:
        print(f"  {k}: RMS {ri.rms[k]:.4g} ({ri.db[k]:.1f} dB), max {np.max(ri.ri[k]):.4g}, "
              f"threshold |F_D| {ri.threshold[k]:.3g} N")
    print(f"  wrote {out}")
    if png is not None:
        from .plot import rattle_plot

        rattle_plot(ri, te, {m.name: m.backlash for m in train.meshes}, png)
        print(f"  wrote {png}")
    return 0


def _campbell(args) -> int:
    from .errors import InputError
    from .gears import campbell, campbell_plot, mode_shapes_plot, model, train_from_dict
    from .system import read_yaml

    data, lines, text = read_yaml(args.train, "train")
    if not (isinstance(data, dict) and "gears" in data):
        raise InputError("not a geartrain description (no `gears:`): anm campbell takes a "
                         "train file (docs/gears.md), e.g. systems/trains/table1_pair.yaml",
                         source=args.train)
    train = train_from_dict(data, source=args.train, text=text, lines=lines)
    if args.mesh_harmonics < 1:
        raise InputError(f"--mesh-harmonics {args.mesh_harmonics}: give 1 or more")
    if args.rpm is not None and not 0 <= args.rpm[0] < args.rpm[1] < float("inf"):
        raise InputError(f"--rpm {args.rpm[0]:g} {args.rpm[1]:g}: give the lowest and the "
                         "highest speed [rpm], 0 <= FROM < TO")
    png = Path(args.plot) if args.plot else None
    modes_png = Path(args.modes_plot) if args.modes_plot else (
        png.with_name(f"{png.stem}_modes{png.suffix}") if png else None)
    for path, option in ((png, "--plot"), (modes_png, "--modes-plot")):
        if path is not None:
            _check_image_path(path, option)
    c = campbell(model(train, args.model), args.rpm, mesh_harmonics=args.mesh_harmonics,
                 shaft_orders=args.shaft_orders)
    print(c.table())
    try:
        if png is not None:
            png.parent.mkdir(parents=True, exist_ok=True)
            campbell_plot(c, path=png)
            print(f"wrote {png}")
        if modes_png is not None:
            modes_png.parent.mkdir(parents=True, exist_ok=True)
            if c.shown_modes():
                mode_shapes_plot(c, path=modes_png)
                print(f"wrote {modes_png}")
            else:
                print(f"no mode below {c.f_max:.4g} Hz: no mode shapes to draw")
    except OSError as exc:
        raise InputError(f"cannot write the plot: {exc.strerror or _one_line(exc)}") from None
    return 0


def _dynamic_factor(args) -> int:
    from .errors import InputError
    from .gears import dynamic_factor, dynamic_factor_plot, model_of_branch
    from .io import load

    if not args.dynamic_factor:
        raise InputError("--train goes with --dynamic-factor (the train of the branch)")
    extra = [o for o, v in (("--var", args.var), ("--harmonic", args.harmonic),
                            ("--overlay", args.overlay)) if v]
    if extra:
        raise InputError(f"--dynamic-factor draws every mesh against rpm: {', '.join(extra)} "
                         "does not apply (leave it out)")
    stem = Path(args.branch)
    png = Path(args.output) if args.output else stem.with_name(f"{stem.stem}_dynamic_factor.png")
    _check_image_path(png, "-o")
    branch = load(args.branch)
    if args.train is None:
        try:
            gm = model_of_branch(branch)
        except InputError:
            if branch.system.subsystem_text:    # the stored train is not this branch's: say so
                raise
            raise InputError("--dynamic-factor needs the train the branch was computed from: "
                             "add --train TRAIN.yaml (this branch file holds its generated "
                             "equations only, not the train file)", source=args.branch) from None
    else:
        gm = model_of_branch(branch, args.train)
    df = dynamic_factor(gm, branch)
    print(df.table())
    try:
        png.parent.mkdir(parents=True, exist_ok=True)
        dynamic_factor_plot(df, path=png)
    except OSError as exc:
        raise InputError(f"cannot write the plot file {png}: "
                         f"{exc.strerror or _one_line(exc)}") from None
    print(f"wrote {png}")
    return 0


def _export(args) -> int:
    from .export import export_csv

    out, rows, cols = export_csv(args.file, args.csv or None, run=args.run)
    print(f"wrote {out} ({rows} rows, {cols} columns)")
    return 0


def _sweep(args) -> int:
    import time

    from .sweep import counts, failures, load_study, problems, run_study

    study = load_study(args.study)
    t0 = time.perf_counter()
    r = run_study(study, scheduler=args.scheduler, workers=args.workers,
                  progress=not args.no_progress)
    print(f"{study.name}: {counts(study, r)} in {time.perf_counter() - t0:.1f} s")
    for line in problems(study):        # failed or stopped early: which member, and why
        print(f"  {line.splitlines()[0] if line else line}")
    print(f"  wrote {study.output}")
    # exit 1 when a member failed with an error (raised, or its branch stopped by one)
    return 1 if failures(r) else 0
