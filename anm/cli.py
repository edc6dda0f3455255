"""Command line: ``anm continue system.yaml [-o out.h5] [--plot out.png]``.

Bad input prints one line (file, line, what to do) and exits with code 2; ``--debug`` shows the
traceback instead.  An interrupted or failed continuation still writes what it computed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="anm", description="Branches of periodic solutions by "
                                "harmonic balance and the Asymptotic Numerical Method.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("continue", help="continue a branch of periodic solutions")
    c.add_argument("system", help="system YAML file")
    c.add_argument("-o", "--output", help="HDF5 result (default: `output` in the file, else "
                   "<system>.h5)")
    c.add_argument("--plot", help="branch diagram PNG (default: beside the HDF5 file)")
    c.add_argument("--no-plot", action="store_true", help="do not draw the branch diagram")
    c.add_argument("--var", help="unknown whose amplitude the diagram shows (default: first)")
    c.add_argument("--harmonics", type=int, help="override `harmonics`")
    c.add_argument("--order", type=int, help="override the series order")
    c.add_argument("--max-steps", type=int, help="override `max_steps`")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    r = sub.add_parser("recast", help="print the quadratic form of a system and optionally "
                       "write it as a system file")
    r.add_argument("system", help="system YAML file")
    r.add_argument("-o", "--output", help="write the quadratic form as YAML (accepted by "
                   "`anm continue` unchanged)")
    r.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    k = sub.add_parser("check", help="validate a system file and print its quadratic form")
    k.add_argument("system", help="system YAML file")
    k.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "continue":
            return _continue(args)
        if args.command in ("check", "recast"):
            return _check(args)
    except KeyboardInterrupt:
        print("anm: interrupted", file=sys.stderr)
        return 130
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


def _check_writable(path: Path, what: str) -> None:
    """Fail before the computation, not after it, on a path that cannot be written."""
    import os

    from .errors import InputError

    if path.is_dir():
        raise InputError(f"the {what} path {path} is a directory: give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK):
        raise InputError(f"cannot write the {what} file {path}: {probe} is not a writable "
                         "directory")


def _check(args) -> int:
    from .quadratic import build
    from .system import load_system

    system = load_system(args.system)
    qs = build(system)
    print(f"{system.name}: {qs.n} unknowns ({len(qs.auxiliaries)} auxiliaries from the recast), "
          f"{len(qs.terms)} terms, harmonics {system.harmonics}")
    print(qs.describe())
    if getattr(args, "output", None):
        Path(args.output).write_text(qs.to_yaml(system))
        print(f"wrote {args.output}")
    return 0


def _continue(args) -> int:
    import time

    from .continuation import continuation
    from .system import load_system

    system = load_system(args.system)
    overrides = {}
    if args.harmonics is not None:
        overrides["harmonics"] = args.harmonics
    if args.order is not None:
        overrides["order"] = args.order
    if args.max_steps is not None:
        overrides["max_steps"] = args.max_steps
    if args.var is not None and args.var not in system.equations:
        from .errors import InputError

        raise InputError(f"--var {args.var!r} is not an unknown ({', '.join(system.equations)})")
    out = Path(args.output or system.output or Path(args.system).with_suffix(".h5").name)
    png = None if args.no_plot else (Path(args.plot) if args.plot else out.with_suffix(".png"))
    _check_writable(out, "output")
    if png is not None:
        _check_writable(png, "plot")
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure

        kinds = Figure().canvas.get_supported_filetypes()
        if png.suffix.lstrip(".").lower() not in kinds:
            from .errors import InputError

            raise InputError(f"--plot {png}: unknown image type {png.suffix!r}; use one of "
                             f"{', '.join('.' + k for k in sorted(kinds))}")
    t0 = time.perf_counter()
    branch = continuation(system, progress=not args.no_progress, **overrides)
    branch.save(out, settings={"command": "anm continue", "overrides": overrides})
    wall = time.perf_counter() - t0
    s = branch.stats
    folds = branch.folds()
    lines = [
        f"{system.name}: {branch.message}",
        f"  steps {s['steps']}, points {len(branch)}, Newton corrections {s['newton_corrections']}"
        f" ({s['newton_iterations']} iterations), harmonics {branch.H}, order "
        f"{system.continuation.order if not args.order else args.order}",
        f"  {branch.parameter} reached [{branch.param.min():.8g}, {branch.param.max():.8g}]",
        "  folds at " + (", ".join(f"{branch.parameter} = {f['param']:.10g}" for f in folds)
                         if folds else "none"),
        f"  wall time {wall:.2f} s (continuation {s['wall_time']:.3f} s)",
        f"  wrote {out}",
    ]
    if png is not None:
        from .plot import branch_diagram

        branch_diagram(branch, var=args.var, path=png)
        lines.append(f"  wrote {png}")
    print("\n".join(lines))
    if branch.status == "interrupted":
        return 130
    return 0 if branch.status in ("end", "start", "max_steps") else 1


if __name__ == "__main__":
    sys.exit(main())
