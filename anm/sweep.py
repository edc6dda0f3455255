"""Parameter studies: one continuation per parameter set, on Dask distributed.

A study file names a system (or geartrain) file and the parameter sets::

    name: torque_study
    system: ../systems/trains/table1_pair.yaml     # relative to the study file
    set: {harmonics: 16, fundamental: mesh}        # applied to every run (optional)
    grid:                                          # the cartesian product of the lists ...
      torques.g2.mean: [100, 200, 300]             # a dotted path into the YAML document
      meshes.0.damping: [500, 950]                 #   (list items by index)
      eta: [0.02, 0.03]                            # ... or a parameter of the system
    # runs: [{eta: 0.02, T_g2: 150}, ...]          # or an explicit list (instead of grid)
    output: torque_study.h5                        # default <study>.h5 beside the study
    variable: d_g1_g2                              # whose peak the summary reports

Every run is continued on a worker; the client writes each result as it arrives into one HDF5
file, ``/runs/<name>`` (a branch group with the layout of ``docs/hdf5.md``, or the error of a
failed run) and rewrites ``/summary`` (parameters, status, folds, peak, wall time).  A failed
run does not stop the others.  Running the study again skips the runs already done (failed
ones are retried), so an interrupted study -- or a killed worker, whose task Dask reschedules
-- loses no finished result.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import time
import traceback
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import InputError
from .system import load_yaml, suggest, read_yaml

STUDY_KEYS = ("name", "description", "system", "set", "grid", "runs", "output", "variable")
MODEL_OPTIONS = ("harmonics", "fundamental", "level", "dimensionless")


@dataclasses.dataclass
class Study:
    name: str
    system_path: Path
    system_text: str
    runs: list              # [(run name, {key: value})]
    common: dict
    output: Path
    variable: str | None
    text: str
    source: str


def load_study(path) -> Study:
    path = Path(path)
    data, lines, text = read_yaml(path, "study")

    def err(msg, key=None):
        return InputError(msg, source=str(path), line=lines.get(key) if key else None)

    if not isinstance(data, Mapping):
        raise err("a study is a mapping with `system` and `grid` or `runs`")
    for k in data:
        if k not in STUDY_KEYS:
            raise err(f"unknown key {k!r}{suggest(str(k), STUDY_KEYS)}; allowed: "
                      f"{', '.join(STUDY_KEYS)}", str(k))
    if "system" not in data:
        raise err("missing `system`: the system or train file to continue")
    sys_path = (path.parent / str(data["system"])).resolve()
    try:
        sys_text = sys_path.read_text()
    except OSError:
        raise err(f"`system`: cannot read {sys_path}", "system") from None
    if ("grid" in data) == ("runs" in data):
        raise err("give either `grid` (lists of values, all combinations) or `runs` (a list of "
                  "parameter sets)")
    if "grid" in data:
        grid = data["grid"]
        if not (isinstance(grid, Mapping) and grid and all(isinstance(v, list) and v
                                                           for v in grid.values())):
            raise err("`grid` maps each key to a non-empty list of values", "grid")
        keys = list(grid)
        sets = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
    else:
        sets = data["runs"]
        if not (isinstance(sets, list) and sets and all(isinstance(s, Mapping) for s in sets)):
            raise err("`runs` is a non-empty list of mappings key: value", "runs")
        sets = [dict(s) for s in sets]
    runs = [(f"run_{i:04d}", s) for i, s in enumerate(sets)]
    common = dict(data.get("set") or {})
    out = Path(data.get("output") or path.with_suffix(".h5").name)
    if not out.is_absolute():
        out = path.parent / out
    study = Study(name=str(data.get("name", path.stem)), system_path=sys_path,
                  system_text=sys_text, runs=runs, common=common, output=out,
                  variable=data.get("variable"), text=text, source=str(path))
    system = build_system(study, runs[0][1])   # fail early on a bad key, before any worker
    if study.variable is not None and study.variable not in system.equations:
        raise err(f"`variable` {study.variable!r} is not an unknown of the system "
                  f"({', '.join(system.equations)}){suggest(str(study.variable), system.equations)}",
                  "variable")
    return study


def _assign(doc, dotted: str, value, source):
    parts = dotted.split(".")
    node = doc
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            try:
                k = int(p)
                node[k]
            except (ValueError, IndexError):
                raise InputError(f"study key {dotted!r}: {p!r} is not an index of a list of "
                                 f"{len(node)}", source=source) from None
        elif isinstance(node, dict):
            k = p
            if k not in node and not last:
                raise InputError(f"study key {dotted!r}: no {p!r} in the system file"
                                 f"{suggest(p, list(node))}", source=source)
        else:
            raise InputError(f"study key {dotted!r}: {'.'.join(parts[:i])} is a value, not a "
                             "mapping", source=source)
        if last:
            node[k] = value
        else:
            node = node[k]


def build_system(study: Study, assignments: Mapping[str, Any]):
    """The system of one run: the study's system file with `set` and the run's values."""
    from .system import System

    doc, _ = load_yaml(study.system_text, str(study.system_path))
    is_train = "gears" in doc and "equations" not in doc
    options = {}
    params = {}
    for key, value in {**study.common, **assignments}.items():
        if is_train and key in MODEL_OPTIONS:
            options[key] = value
        elif "." in key:
            _assign(doc, key, value, study.source)
        elif key in doc and not is_train:
            doc[key] = value
        else:
            params[key] = value
    if is_train:
        from .gears import model, train_from_dict

        level = options.pop("level", None)
        system = model(train_from_dict(doc, source=str(study.system_path)), level,
                       **options).system
    else:
        system = System.from_dict(doc, source=str(study.system_path))
    if params:
        unknown = [k for k in params if k not in system.parameters]
        if unknown:
            raise InputError(f"study key {unknown[0]!r} is neither a parameter of the system "
                             f"({', '.join(system.parameters)}) nor a path into its file (use "
                             "dots, e.g. meshes.0.damping)"
                             f"{suggest(unknown[0], list(system.parameters))}",
                             source=study.source)
        system = system.replace(parameters={**system.parameters, **params})
        if system.continuation.parameter in params:
            raise InputError(f"the continuation parameter {system.continuation.parameter!r} "
                             "cannot be a study key", source=study.source)
    return system


def run_one(study: Study, name: str, assignments: Mapping[str, Any]) -> dict:
    """One run (on a worker): the branch and its stability, or the error."""
    from .continuation import continuation

    t0 = time.perf_counter()
    try:
        system = build_system(study, assignments)
        branch = continuation(system, progress=False)
        branch.stability()
        return {"name": name, "ok": True, "branch": branch, "wall": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
        return {"name": name, "ok": False, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(), "wall": time.perf_counter() - t0}


def _summary_row(study, name, assignments, g):
    from .io import read_branch

    row = {"run": name, "status": str(g.attrs.get("study_status", "")),
           "wall": float(g.attrs.get("wall", np.nan)), "error": str(g.attrs.get("error", ""))}
    row.update({k: float(v) if isinstance(v, (int, float)) else str(v)
                for k, v in assignments.items()})
    row["folds"], row["peak"], row["peak_at"] = "", np.nan, np.nan
    if row["status"] == "done":
        b = read_branch(g, f"{study.output}#{name}")
        var = study.variable or b.variables[0]
        row["folds"] = json.dumps([round(float(f["param"]), 12) for f in b.folds()])
        pk = b.peak(var)
        row["peak"], row["peak_at"] = float(pk["value"]), float(pk["param"])
    return row


def _write_summary(f, study, rows):
    import h5py

    if "summary" in f:
        del f["summary"]
    g = f.create_group("summary")
    keys = list(rows[0]) if rows else []
    for k in keys:
        vals = [r.get(k, "") for r in rows]
        if all(isinstance(v, float) for v in vals):
            g.create_dataset(k, data=np.array(vals, dtype=float))
        else:
            g.create_dataset(k, data=[str(v) for v in vals], dtype=h5py.string_dtype())
    g.attrs["columns"] = json.dumps(keys)


def run_study(study: Study, scheduler: str | None = None, workers: int = 2,
              progress: bool = True, client=None) -> dict:
    """Run (or resume) `study`; returns {"done": [...], "failed": [...], "skipped": [...]}."""
    import h5py

    from .version import __version__
    from .io import write_branch

    study.output.parent.mkdir(parents=True, exist_ok=True)
    wanted = {n: json.dumps(a) for n, a in study.runs}
    with h5py.File(study.output, "a") as f:
        same_system = f.attrs.get("system_yaml", study.system_text) == study.system_text
        f.attrs["format"] = "anm-study"
        f.attrs["anm_version"] = __version__
        f.attrs["study_yaml"] = study.text
        f.attrs["system_yaml"] = study.system_text
        runs = f.require_group("runs")
        # a run is done only if it was run with the same system and the same values
        done = {n for n in runs if same_system and runs[n].attrs.get("study_status") == "done"
                and runs[n].attrs.get("assignments") == wanted.get(n)}
        for n in list(runs):          # results of runs the study no longer has
            if n not in wanted:
                del runs[n]
    todo = [(n, a) for n, a in study.runs if n not in done]
    result = {"done": [], "failed": [], "skipped": sorted(done)}
    own = None
    if todo:
        try:
            from dask.distributed import Client, LocalCluster, as_completed
        except ImportError:
            raise InputError("anm sweep needs Dask distributed: pip install 'anm[sweep]' "
                             "(or dask[distributed])") from None
        if client is None:
            if scheduler:
                client = own = Client(scheduler)
            else:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
                client = own = Client(cluster)
        try:
            futures = [client.submit(run_one, study, n, a, key=f"{study.name}-{n}", pure=False)
                       for n, a in todo]
            bar = None
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(futures), desc="anm sweep", unit="run")
            assignments = dict(study.runs)
            for fut in as_completed(futures):
                try:
                    r = fut.result()
                except Exception as exc:  # noqa: BLE001 - a task that could not run at all
                    r = {"name": fut.key.split("-")[-1], "ok": False, "wall": np.nan,
                         "error": f"{type(exc).__name__}: {exc}", "traceback": ""}
                with h5py.File(study.output, "a") as f:
                    runs = f["runs"]
                    if r["name"] in runs:
                        del runs[r["name"]]
                    g = runs.create_group(r["name"])
                    if r["ok"]:
                        write_branch(g, r["branch"], {"study": study.name})
                        g.attrs["study_status"] = "done"
                        result["done"].append(r["name"])
                    else:
                        g.attrs["study_status"] = "failed"
                        g.attrs["error"] = r["error"]
                        g.attrs["traceback"] = r["traceback"]
                        result["failed"].append(r["name"])
                    g.attrs["wall"] = r["wall"]
                    g.attrs["assignments"] = json.dumps(assignments[r["name"]])
                    rows = [_summary_row(study, n, assignments[n], runs[n])
                            for n, _ in study.runs if n in runs]
                    _write_summary(f, study, rows)
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.close()
        finally:
            if own is not None:
                cluster = getattr(own, "cluster", None)
                own.close()
                if cluster is not None:
                    cluster.close()
    return result


def summary(path) -> list[dict]:
    """The summary table of a study file, as rows."""
    import h5py

    with h5py.File(path, "r") as f:
        g = f["summary"]
        cols = json.loads(g.attrs["columns"])
        data = {c: g[c][()] for c in cols}
    n = len(next(iter(data.values()))) if data else 0
    rows = []
    for i in range(n):
        rows.append({c: (v[i].decode() if isinstance(v[i], bytes) else v[i].item()
                         if hasattr(v[i], "item") else v[i]) for c, v in data.items()})
    return rows


def load_run(path, name: str):
    """The branch of one finished run."""
    import h5py

    from .io import read_branch

    with h5py.File(path, "r") as f:
        g = f[f"runs/{name}"]
        if g.attrs.get("study_status") != "done":
            raise InputError(f"run {name} failed: {g.attrs.get('error', '')}", source=str(path))
        return read_branch(g, f"{path}#{name}")
