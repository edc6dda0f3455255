"""CSV tables of anm's result files, with units in the header (``anm export FILE --csv``).

One row per point, one column per quantity, the header ``name [unit]``:

* a branch (``anm continue``): the point, its arclength, the parameter (and omega), the speed
  and the norms of the unknowns in their units where the system has units (a train: speed
  [rpm], transmission error mean / alternating RMS / peak-to-peak / max [um]; the values stored
  in the file's ``points/physical``), else each unknown's norms in model units; stability
  (``stable`` 1/0, ``n_unstable``) and the error estimate where computed;
* a simulation (``anm simulate``): steady states and sweeps as a branch's points (the RK4
  norms: mean c0, alternating RMS and peak-to-peak of the sampled period, max |x|; periodic,
  periods, mismatch); a ramp: its order tracking (window, parameter, speed, the amplitude of
  each tracked order);
* a study (``anm sweep``): its summary table (one row per run; folds and the peak's place also
  in rpm where the run's system has a speed), or with ``run`` one run's branch;
* a curve of special points (``anm continue --free``): as a branch, its points along the curve
  (the second parameter, the first, omega and the speed at the special point, the unknowns'
  norms there);
* a rattle simulation (``anm rattle``): time [s], each mesh's transmission error [um], rattle
  index and mesh force parts [N].

Units in the header: a physical unit (``[rpm]``, ``[um]``, ``[bar]``, ``[s]``, ``[N]``);
``[-]`` a number of a dimensionless system; ``[model]`` a number in the model units of a
system that has units (e.g. a train's dimensionless omega, the pump's rad/ms); no bracket: a
count or a flag.  Numbers are written with Python's ``repr`` (they read back bit for bit).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .errors import InputError
from .units import NORMS, norm, table

#: the formats of the files exported, by their attribute `format`
FORMATS = ("anm-branch", "anm-simulation", "anm-study", "anm-rattle-1")


def _num(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def header(name: str, unit: str | None) -> str:
    """The header of a column: ``name [unit]``, or the name alone where `unit` is None."""
    return name if unit is None else f"{name} [{unit}]"


def _model(system) -> str:
    """The unit said of a model number: ``model`` where the system has units, else ``-``."""
    return "model" if getattr(system, "units", None) is not None else "-"


def write_csv(path, columns: list) -> Path:
    """Write `columns`, a list of (header, values), as CSV to `path` (through
    anm.writer.replacing: a temporary file moved over the target)."""
    from .writer import replacing

    n = max((len(v) for _, v in columns), default=0)
    for h, v in columns:
        if len(v) != n:
            raise ValueError(f"column {h!r} has {len(v)} rows, not {n}")
    with replacing(path, "CSV") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow([h for h, _ in columns])
            for i in range(n):
                w.writerow([_num(v[i]) for _, v in columns])
    return Path(path)


def read_csv(path) -> dict:
    """A CSV of :func:`write_csv` as {header: list of strings} (for tests and readers)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    return {h: [r[j] for r in body] for j, h in enumerate(head)}


# -- branches ------------------------------------------------------------------------------------


def branch_columns(branch) -> list:
    """The columns of a branch's CSV (module docstring): (header, values) pairs."""
    system = branch.system
    m = _model(system)
    cols = [("point", np.arange(len(branch))), (header("s", m), branch.s),
            (header(branch.parameter, m), branch.param)]
    if branch.parameter != "omega" and np.all(np.isfinite(branch.omega)):
        cols.append((header("omega", m), branch.omega))
    t = getattr(branch, "physical", None) or table(branch)
    done = set()
    if t is not None:
        for name, values in t.columns.items():
            cols.append((header(name.replace(".", " "), t.units[name] or m), values))
            done.add(name.split(".")[0])
    torus = branch.torus
    for var in system.equations:           # the unknowns without a unit, in model units
        on_torus = torus is not None and var in torus.names
        if var in done or (var not in branch.variables and not on_torus):
            continue
        X = branch.coefficients(var)
        for which in NORMS:
            cols.append((header(f"{var} {which}", m), norm(X, which, on_torus)))
    if torus is not None:
        cols.append((header(torus.frequency, m), branch.omega2))
        stab = branch.torus_stability
        if stab is not None and len(stab[1]) == len(branch):
            cols.append(("stable", np.asarray(stab[1]).astype(int)))
    if branch.has_stability():
        cols.append(("stable", branch.stable.astype(int)))
        cols.append(("n_unstable", np.array([f.n_unstable for f in branch.floquet])))
    acc = getattr(branch, "accuracy", None)
    if acc is not None and len(acc.error) == len(branch):
        cols.append((header("error_estimate", "-"), acc.error))
    return cols


def curve_columns(curve) -> list:
    """The columns of a fold, period-doubling or Neimark-Sacker curve (anm.twoparam): those of
    its augmented branch (the second parameter, omega and the speed at the special point, the
    norms of the unknowns there), with the first parameter where it is not omega."""
    cols = branch_columns(curve.branch)
    if curve.parameter != "omega":
        cols.insert(3, (header(curve.parameter, _model(curve.system)), curve.lam))
    return cols


# -- simulations ---------------------------------------------------------------------------------


def _system_of(sim: dict, source: str):
    """The system a simulation file was computed for (from its system_yaml), or None."""
    from .system import System

    text = sim.get("system_yaml")
    if text is None:
        return None
    text = text.decode() if isinstance(text, bytes) else str(text)
    if not text.strip():
        return None
    try:
        return System.from_yaml_text(text, source=f"{source}#system_yaml")
    except InputError:
        return None


def _table_columns(t, m: str) -> list:
    """The CSV columns of a physical table (:class:`anm.units.Table`, or None: none), each
    headed by its name and unit (`m` where it has none)."""
    if t is None:
        return []
    return [(header(name.replace(".", " "), t.units[name] or m), values)
            for name, values in t.columns.items()]


def simulation_columns(sim: dict, system=None) -> list:
    """The columns of a simulation file's CSV (:func:`anm.io.load_simulation`)."""
    m = "model" if system is not None and getattr(system, "units", None) is not None else "-"
    parameter = str(sim.get("parameter", "value"))
    if sim["kind"] == "ramp":
        x = np.asarray(sim["order_param"], dtype=float)
        cols = [("window", np.arange(len(x))), (header(parameter, m), x)]
        t = sim.get("physical/orders")
        cols += _table_columns(t, m)
        done = {name for name in (t.columns if t is not None else ()) if "." in name}
        for key in sorted(k for k in sim if isinstance(k, str) and k.startswith("orders/")):
            _, order, var = key.split("/")
            if f"{order}.{var}" not in done:
                cols.append((header(f"{order} {var}", m), np.asarray(sim[key], dtype=float)))
        return cols
    values = np.asarray(sim["points/value"], dtype=float)
    cols = [("point", np.arange(len(values))), (header(parameter, m), values)]
    t = sim.get("physical")
    cols += _table_columns(t, m)
    done = {name.split(".")[0] for name in (t.columns if t is not None else ())}
    for key in ("periodic", "periods"):
        if f"points/{key}" in sim:
            cols.append((key, np.asarray(sim[f"points/{key}"]).astype(int)))
    if "points/mismatch" in sim:
        cols.append((header("mismatch", "-"), np.asarray(sim["points/mismatch"], dtype=float)))
    for var in sim["variables"]:
        if var in done:
            continue
        c = sim.get(f"points/coefficients/{var}")
        got = {}
        if c is not None:
            got["mean"] = c[:, 0]
        if f"points/ac_rms/{var}" in sim:
            got["rms"] = sim[f"points/ac_rms/{var}"]
        if f"points/p2p/{var}" in sim:
            got["p2p"] = sim[f"points/p2p/{var}"]
        if f"points/peak/{var}" in sim:
            got["max"] = sim[f"points/peak/{var}"]
        for which in NORMS:
            if which in got:
                cols.append((header(f"{var} {which}", m), np.asarray(got[which], dtype=float)))
    return cols


# -- studies -------------------------------------------------------------------------------------


def study_columns(path) -> list:
    """The columns of a study's summary (:func:`anm.sweep.summary`), with the folds and the
    peak's place also as speeds (and the peak in its unit) where a run's system has units."""
    import h5py

    from .sweep import summary
    from .system import System

    rows = summary(path)
    if not rows:
        return []
    keys = list(rows[0])
    speed, phys = [None] * len(rows), [None] * len(rows)
    with h5py.File(path, "r") as f:
        for i, r in enumerate(rows):
            g = f.get(f"runs/{r['run']}")
            if g is None or g.attrs.get("study_status") != "done" or "system_yaml" not in g:
                continue
            try:
                text = g["system_yaml"][()]
                system = System.from_yaml_text(text.decode() if isinstance(text, bytes)
                                               else str(text), source=f"{path}#{r['run']}")
            except (InputError, OSError, ValueError):
                continue
            u = system.units
            if u is None:
                continue
            if u.speed is not None and str(g.attrs.get("parameter", "")) == "omega":
                speed[i] = u
            var = str(g.attrs.get("variable", ""))
            if var in u.unknowns:
                phys[i] = u.unknowns[var]
    units = {"wall": "s"}
    cols = []
    for k in keys:
        vals = [r[k] for r in rows]
        unit = units.get(k)
        if k in ("peak", "peak_at", "folds"):
            unit = "model" if any(speed) or any(phys) else "-"
        if k == "folds":
            vals = [";".join(_num(v) for v in json.loads(x)) if x else "" for x in vals]
        cols.append((header(k, unit), vals))
    if any(s is not None for s in speed):
        u = next(s for s in speed if s is not None)
        cols.append((header("folds speed", u.speed.unit),
                     [";".join(_num(s.rpm(v)) for v in json.loads(r["folds"]))
                      if s is not None and r["folds"] else "" for s, r in zip(speed, rows)]))
        cols.append((header("peak_at speed", u.speed.unit),
                     [s.rpm(r["peak_at"]) if s is not None else np.nan
                      for s, r in zip(speed, rows)]))
    if any(p is not None for p in phys):
        unit = next(p for p in phys if p is not None).unit
        cols.append((header("peak physical", unit),
                     [r["peak"] * p.scale if p is not None else np.nan
                      for p, r in zip(phys, rows)]))
    return cols


# -- rattle --------------------------------------------------------------------------------------


def rattle_columns(path) -> list:
    """Time [s], and per mesh its transmission error [um], rattle index and the inertial and
    drive parts of its mesh force [N] (an ``anm rattle`` file)."""
    import h5py

    with h5py.File(path, "r") as f:
        cols = [(header("t", "s"), f["t"][()])]
        for k in f["meshes"]:
            g = f[f"meshes/{k}"]
            cols.append((header(f"{k} transmission error", "um"),
                         g["transmission_error"][()] * 1e6))
            cols.append((header(f"{k} RI", "-"), g["ri"][()]))
            cols.append((header(f"{k} inertial force", "N"), g["inertial"][()]))
            cols.append((header(f"{k} drive force", "N"), g["drive"][()]))
    return cols


# -- the command ---------------------------------------------------------------------------------


def export_csv(path, out=None, run: str | None = None) -> tuple[Path, int, int]:
    """Write the CSV of anm result file `path` (module docstring) to `out` (default
    ``<file>.csv`` beside it; a study's run: ``<file>_<run>.csv``).  Returns (the CSV's path,
    rows, columns).  A file that is not an anm result, or a `run` of a file that is not a
    study, is an InputError naming it."""
    from .io import load, load_simulation, open_hdf5

    path = Path(path)
    with open_hdf5(path, "an anm result file")[1] as f:
        fmt = f.attrs.get("format")
    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
    if fmt not in FORMATS:
        raise InputError(f"not an anm result file (its attribute `format` is {fmt!r}): anm "
                         "export writes the files of anm continue, simulate, sweep and rattle",
                         source=str(path))
    if run is not None and fmt != "anm-study":
        raise InputError(f"--run {run}: the file is not a study (anm sweep) but an {fmt!r} "
                         "file: leave --run out", source=str(path))
    if fmt == "anm-branch":
        loaded = load(path)
        cols = branch_columns(loaded) if hasattr(loaded, "steps") else curve_columns(loaded)
    elif fmt == "anm-simulation":
        sim = load_simulation(path)
        cols = simulation_columns(sim, _system_of(sim, str(path)))
    elif fmt == "anm-study":
        from .sweep import load_run

        cols = branch_columns(load_run(path, run)) if run else study_columns(path)
    else:
        cols = rattle_columns(path)
    if out is None or out == "":
        out = path.with_name(f"{path.stem}_{run}.csv" if run else f"{path.stem}.csv")
    write_csv(out, cols)
    return Path(out), (len(cols[0][1]) if cols else 0), len(cols)
