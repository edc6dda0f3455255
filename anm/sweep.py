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

:func:`load_study` resolves every run (a *member*) to the complete system it continues, on the
client, before any worker starts: a key that names nothing in the system, or a value the system
rejects, is an :class:`InputError` naming the study file, its line and the member.  A member's
identity is the hash of its resolved system (:func:`member_key`): what determines its result.

Every member is continued on a worker; the client writes each result as it arrives into one
HDF5 file, ``/runs/<name>`` (a branch group with the layout of ``docs/hdf5.md``, or the error of
a failed run) and rewrites ``/summary`` (parameters, status, folds, peak, wall time).  A failed
run does not stop the others.  Running the study again skips the members whose result is there
under the same identity (failed ones, and branches stopped by an error, are retried), so an
interrupted study -- or a killed worker, whose task Dask reschedules -- loses no finished
result, and a changed study recomputes exactly its changed members.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import itertools
import json
import logging
import os
import time
import traceback
from collections import Counter
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .errors import InputError
from .status import Status
from .system import load_yaml, read_yaml, suggest

STUDY_KEYS = ("name", "description", "system", "set", "grid", "runs", "output", "variable")
MODEL_OPTIONS = ("harmonics", "fundamental", "level", "dimensionless")
#: mappings of a description whose keys are names the user chooses (not checked against a
#: schema by the loader): a study may change their entries but not add new ones, since a new
#: entry -- a misspelt parameter -- would run the member unchanged
FREE_MAPPINGS = {"system": ("parameters", "equations", "definitions"), "train": ("gears",)}
#: what a worker computes from a member's system (:func:`run_one`); part of the identity, so a
#: change of what a member computes makes the results stored before it stale
RECIPE = "anm.sweep.run_one: continuation + stability, 1"
#: the fields of a system's description that do not change its result
_NOT_IDENTITY = ("name", "description", "output", "units")
#: branch statuses whose member is computed again when the study is resumed
RETRIED = (Status.ERROR.value, Status.INTERRUPTED.value)
#: XLA's threads bounded to one (as the test suite's workers; jaxconfig keeps their compiled
#: kernels in a cache folder of their own)
ONE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


@dataclasses.dataclass
class Member:
    """One run of a study: its values, the complete system it continues and its identity."""
    name: str
    values: dict
    system: Any
    key: str
    label: str          # "run_0003 (F = 0.14, gamma = 0.1)"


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
    lines: dict = dataclasses.field(default_factory=dict, repr=False)
    members: list = dataclasses.field(default_factory=list, repr=False)

    def line(self, key: str, run: str | None = None) -> int | None:
        """The line of study key `key` (in run `run`, where that run has it), if known."""
        return (self.lines.get(("runs", run, key)) or self.lines.get(("grid", key))
                or self.lines.get(("set", key)) or self.lines.get(("runs", run)))


def _yaml_values(obj):
    """`obj` with plain containers and numbers (numpy scalars, tuples) for yaml.safe_dump."""
    if isinstance(obj, Mapping):
        return {str(k): _yaml_values(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_yaml_values(v) for v in obj]
    return obj.item() if isinstance(obj, np.generic) else obj


def _label(name: str, values: Mapping[str, Any]) -> str:
    vals = ", ".join(f"{k} = {v}" for k, v in values.items())
    return f"{name} ({vals})" if vals else name


def _study_lines(text: str, lines: Mapping[str, int], data) -> dict:
    """{("set"|"grid", key): line, ("runs", run, key): line, ("runs", run): line}."""
    out = {}
    for part in ("set", "grid"):
        for k in (data.get(part) or {}) if isinstance(data.get(part), Mapping) else ():
            if f"{part}.{k}" in lines:
                out[(part, str(k))] = lines[f"{part}.{k}"]
    try:        # the line numbers of list items, which load_yaml does not record
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return out
    if isinstance(root, yaml.MappingNode):
        for k, v in root.value:
            if k.value == "runs" and isinstance(v, yaml.SequenceNode):
                for i, item in enumerate(v.value):
                    run = f"run_{i:04d}"
                    out[("runs", run)] = item.start_mark.line + 1
                    if isinstance(item, yaml.MappingNode):
                        for kk, _ in item.value:
                            out[("runs", run, str(kk.value))] = kk.start_mark.line + 1
    return out


def load_study(path) -> Study:
    """Read a study and resolve every member's system (errors name the study file and line)."""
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
        keys = [str(k) for k in grid]
        sets = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
    else:
        sets = data["runs"]
        if not (isinstance(sets, list) and sets and all(isinstance(s, Mapping) for s in sets)):
            raise err("`runs` is a non-empty list of mappings key: value", "runs")
        sets = [{str(k): v for k, v in s.items()} for s in sets]
    common = data.get("set") or {}
    if not isinstance(common, Mapping):
        raise err("`set` maps keys to the values every run takes", "set")
    runs = [(f"run_{i:04d}", s) for i, s in enumerate(sets)]
    out = Path(data.get("output") or path.with_suffix(".h5").name)
    if not out.is_absolute():
        out = path.parent / out
    study = Study(name=str(data.get("name", path.stem)), system_path=sys_path,
                  system_text=sys_text, runs=runs, common={str(k): v for k, v in common.items()},
                  output=out, variable=data.get("variable"), text=text, source=str(path),
                  lines=_study_lines(text, lines, data))
    # every member resolved here, on the client: a bad key or value fails before any worker
    for name, values in runs:
        system = build_system(study, values, run=name)
        study.members.append(Member(name=name, values=values, system=system,
                                    key=member_key(system), label=_label(name, values)))
    system = study.members[0].system
    if study.variable is not None and study.variable not in system.equations:
        raise err(f"`variable` {study.variable!r} is not an unknown of the system "
                  f"({', '.join(system.equations)}){suggest(str(study.variable), system.equations)}",
                  "variable")
    return study


def member_key(system) -> str:
    """The identity of a member: the SHA-256 of its complete resolved system (equations,
    parameters, harmonics, continuation settings, initial guess, ...; not its name, description
    or output path) and of :data:`RECIPE`.  Two members with the same key compute the same
    branch; a changed key means a stale result."""
    d = {k: v for k, v in system.to_dict().items() if k not in _NOT_IDENTITY}
    text = json.dumps({"recipe": RECIPE, "system": d}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def _assign(doc, dotted: str, value, bad, kind: str, top):
    """Set `dotted` (a path of keys and list indices) in `doc` to `value`; what the path names
    must be in `doc`, but for a new last key where the loader checks the keys, and a mapping
    of the top-level keys `top` (e.g. `continuation`), made where the file has none."""
    parts = dotted.split(".")
    node = doc
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            try:
                k = int(p)
                node[k]
            except (ValueError, IndexError):
                raise bad(f"{p!r} is not an index of the list `{'.'.join(parts[:i])}` of "
                          f"{len(node)} items (0 to {len(node) - 1})") from None
        elif isinstance(node, dict):
            k = p
            free = i == 1 and parts[0] in FREE_MAPPINGS[kind]
            if k not in node and not last and i == 0 and k in top:
                node[k] = {}
            if k not in node and (not last or free):
                where = f"`{'.'.join(parts[:i])}`" if i else "the system file"
                names = ", ".join(map(str, node)) or "none"
                raise bad(f"no {p!r} in {where} ({names}){suggest(p, list(node))}; a study "
                          "changes what the system file has: fix the key, or add "
                          f"{p!r} to the system file")
        else:
            raise bad(f"{'.'.join(parts[:i])} is a value, not a mapping")
        if last:
            node[k] = value
        else:
            node = node[k]


def build_system(study: Study, assignments: Mapping[str, Any], run: str | None = None):
    """The system of one run: the study's system file with `set` and the run's values.  Errors
    name the study file (the key's line where known) and the run."""
    from .system import TOP_KEYS, System

    label = _label(run, assignments) if run else None

    def bad(key, msg):
        return InputError(f"{label + ': ' if label else ''}study key {key!r}: {msg}",
                          source=study.source, line=study.line(key, run))

    doc, _ = load_yaml(study.system_text, str(study.system_path))
    if not isinstance(doc, dict):
        raise InputError("a system file is a mapping (name, parameters, equations, ... or a "
                         "geartrain's gears, meshes, ...)", source=str(study.system_path))
    kind = "train" if "gears" in doc and "equations" not in doc else "system"
    if kind == "train":
        from .gears.spec import TRAIN_KEYS as top
    else:
        top = [k for k in TOP_KEYS if k not in (doc.get("parameters") or {})]
    options = {}
    params = {}
    dotted = {}
    for key, value in {**study.common, **assignments}.items():
        if kind == "train" and key in MODEL_OPTIONS:
            options[key] = value
        elif "." in key:
            _assign(doc, key, value, lambda msg, key=key: bad(key, msg), kind, top)
            dotted[key] = value
        elif key in top or (key in doc and kind == "system"):
            doc[key] = value        # a key of the file's top level (harmonics, period, ...)
        else:
            params[key] = value
    try:
        if kind == "train":
            from .gears import model, train_from_dict

            level = options.pop("level", None)
            import yaml

            # the member's train as text, its model options in it (level is the key `model`):
            # stored with its branch (System.subsystem_text), it generates the same equations
            stored = {**doc, **options, **({"model": level} if level else {})}
            text = yaml.safe_dump(_yaml_values(stored), sort_keys=False)
            system = model(train_from_dict(stored, source=str(study.system_path),
                                           text=text)).system
        else:
            system = System.from_dict(doc, source=str(study.system_path))
    except (InputError, TypeError, ValueError) as exc:   # a value the system rejects
        where = (getattr(exc, "where", None) or "").replace("[", ".").replace("]", "")
        key = next((k for k in {**study.common, **assignments}
                    if where == k or where.startswith(k + ".") or k.startswith(where + ".")),
                   None) if where else None
        if key is not None:     # about a key of the study: its line there
            raise bad(key, getattr(exc, "message", str(exc))) from None
        what = "" if isinstance(exc, InputError) else f"{type(exc).__name__}: "
        raise InputError(f"{label + ': ' if label else ''}the system with this run's values is "
                         f"invalid: {what}{exc}", source=study.source,
                         line=study.lines.get(("runs", run)) if run else None) from None
    cont = system.continuation.parameter if system.continuation is not None else None
    for key in dotted:
        if kind == "system" and key.split(".")[:2] == ["parameters", cont]:
            raise bad(key, f"{cont!r} is the continuation parameter (its range is "
                      "continuation.start and continuation.end): vary those, or another "
                      "parameter")
    if params:
        for k in params:
            if k not in system.parameters:
                raise bad(k, "neither a parameter of the system "
                          f"({', '.join(system.parameters)}) nor a path into its file (use "
                          f"dots, e.g. meshes.0.damping){suggest(k, list(system.parameters))}")
            if k == cont:
                raise bad(k, f"{cont!r} is the continuation parameter: it cannot be a study "
                          "key (vary continuation.start and continuation.end instead)")
        system = system.replace(parameters={**system.parameters, **params})
    return system


def run_one(system, name: str, label: str, source: str, variable: str) -> dict:
    """One member (on a worker): the branch and its stability, with the summary's folds and
    peak of `variable`, or the error (which names the study file `source` and the member
    `label`)."""
    from .continuation import continuation

    t0 = time.perf_counter()
    try:
        branch = continuation(system, progress=False)
        branch.stability()
        try:                            # a train's mesh forces [N], beside its units
            from .gears.forces import physical_of_branch

            branch.physical = physical_of_branch(branch)
        except Exception:  # noqa: BLE001 - the member's branch stands without them
            branch.physical = None
        return {"name": name, "ok": True, "branch": branch, "row": _branch_row(branch, variable),
                "wall": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - recorded, the study goes on
        return {"name": name, "ok": False,
                # the member's own message: the study and the member name where it is, not
                # the system file it was derived from
                "error": f"{source}: {label}: {type(exc).__name__}: "
                         f"{getattr(exc, 'message', None) or exc}",
                "traceback": traceback.format_exc(), "wall": time.perf_counter() - t0}


def _branch_row(branch, variable: str) -> dict:
    """The summary's fields of a branch: its folds and the peak of `variable`."""
    row = {"variable": variable, "folds": json.dumps([round(float(f["param"]), 12)
                                                      for f in branch.folds()]),
           "peak": np.nan, "peak_at": np.nan}
    if len(branch.param):
        pk = branch.peak(variable)
        row["peak"], row["peak_at"] = float(pk["value"]), float(pk["param"])
    return row


def _variable(study, m: Member) -> str:
    return study.variable or next(iter(m.system.equations))


def _row(study, m: Member, g) -> dict:
    """The summary row of member `m` from its group `g` (folds and peak from the group's
    attributes, computed from its branch where they are of another variable or absent)."""
    from .io import read_branch

    done = g.attrs.get("study_status") == "done"
    row = {"run": m.name, "status": str(g.attrs.get("status", "")) if done else "failed",
           "wall": float(g.attrs.get("wall", np.nan)), "error": str(g.attrs.get("error", "")),
           "message": str(g.attrs.get("message", "")) if done else ""}
    row.update({k: float(v) if isinstance(v, (int, float)) else str(v)
                for k, v in m.values.items()})
    row["folds"], row["peak"], row["peak_at"] = "", np.nan, np.nan
    if done:
        var = _variable(study, m)
        if g.attrs.get("variable") != var:
            fields = _branch_row(read_branch(g, f"{study.output}#{m.name}"), var)
            g.attrs.update(fields)
        row.update({k: g.attrs[k] if k == "folds" else float(g.attrs[k])
                    for k in ("folds", "peak", "peak_at")})
        row["folds"] = str(row["folds"])
    return row


def _write_summary(f, rows):
    import h5py

    if "summary" in f:
        del f["summary"]
    g = f.create_group("summary")
    keys = list(dict.fromkeys(k for r in rows for k in r))   # every run's keys, in order
    for k in keys:
        vals = [r.get(k) for r in rows]     # None: a run without this key (a `runs` list)
        if all(isinstance(v, float) for v in vals if v is not None):
            g.create_dataset(k, data=np.array([np.nan if v is None else v for v in vals],
                                              dtype=float))
        else:
            g.create_dataset(k, data=["" if v is None else str(v) for v in vals],
                             dtype=h5py.string_dtype())
    g.attrs["columns"] = json.dumps(keys)


def _reusable(g) -> bool:
    return g.attrs.get("study_status") == "done" and str(g.attrs.get("status", "")) \
        not in RETRIED and "member_key" in g.attrs


def _prepare(f, study) -> set:
    """Keep the stored results whose identity is a member's (moved to that member's name if
    the study's order changed), delete every other; returns the names kept."""
    runs = f.require_group("runs")
    by_key: dict = {}
    for n in runs:
        if _reusable(runs[n]):
            by_key.setdefault(str(runs[n].attrs["member_key"]), []).append(n)
    keep = {}                          # member name -> stored name
    for m in study.members:
        found = by_key.get(m.key, [])
        if found:
            src = m.name if m.name in found else found[0]
            found.remove(src)
            keep[m.name] = src
    used = set(keep.values())
    for n in list(runs):
        if n not in used:
            del runs[n]
    moved = {dst: src for dst, src in keep.items() if dst != src}
    for dst, src in moved.items():     # in two passes: a name may be both source and target
        runs.move(src, f"~{src}")
    for dst, src in moved.items():
        runs.move(f"~{src}", dst)
    for m in study.members:
        if m.name in keep:
            runs[m.name].attrs["assignments"] = json.dumps(m.values, default=repr)
            runs[m.name].attrs["label"] = m.label
    return set(keep)


_NOISY = ("distributed", "tornado", "asyncio")


def _silence(level: int = logging.CRITICAL + 1) -> list:
    """Set distributed's (and its event loop's) loggers to `level`; returns the old levels."""
    loggers = [logging.getLogger(n) for n in _NOISY]
    old = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(level)
    return old


def _close(client, cluster, futures=()):
    """Close the client, then its cluster (None: a running cluster, left running), without the
    shutdown noise: the comms closing under distributed's scheduler, nannies (this process)
    and workers (theirs) are expected there, and it logs them with CommClosedError
    tracebacks."""
    with contextlib.suppress(Exception):
        if futures:
            client.cancel(list(futures))
    if cluster is not None:         # our workers' own loggers, in their processes (not those
        with contextlib.suppress(Exception):        # of a running cluster: they outlive us)
            client.run(_silence)
    old = _silence()
    try:
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
    finally:
        for lg, lv in zip((logging.getLogger(n) for n in _NOISY), old):
            lg.setLevel(lv)


BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def worker_env(threads: int = 1) -> dict:
    """The thread settings of a LocalCluster's worker processes: `threads` BLAS threads each
    and, with one, XLA's threads bounded too (:data:`ONE_THREAD_XLA`)."""
    env = {v: str(threads) for v in BLAS_THREADS}
    if threads == 1:
        env["XLA_FLAGS"] = ONE_THREAD_XLA
    return env


@contextlib.contextmanager
def _worker_environment(threads: int):
    """Dask's environment of the worker processes spawned inside: :func:`worker_env`, where
    this process's environment does not set the variable already (Dask lets it win: a user's
    OMP_NUM_THREADS or XLA_FLAGS is kept).  Dask writes that environment into this process's
    before it spawns; it is put back afterwards."""
    import dask

    saved = {k: os.environ.get(k) for k in (*BLAS_THREADS, "XLA_FLAGS")}
    key = "distributed.nanny.pre-spawn-environ"
    try:
        with dask.config.set({key: {**dask.config.get(key), **worker_env(threads)}}):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def local_cluster(workers: int = 2, threads: int = 1):
    """The LocalCluster `anm sweep` starts: `workers` processes of `threads` threads each
    (Dask's threads, and the BLAS and XLA threads of :func:`worker_env`), on loopback, with
    no dashboard."""
    from dask.distributed import LocalCluster

    with _worker_environment(threads):
        return LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                            host="127.0.0.1", dashboard_address=None,
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})


def run_study(study: Study, scheduler: str | None = None, workers: int = 2,
              progress: bool = True, client=None, threads: int = 1,
              on_result=None) -> dict:
    """Run (or resume) `study`.

    Returns {"done": [...], "failed": [...], "skipped": [...], "status": {run: status}}: the
    members continued now, those that failed now (an exception, no branch), those whose result
    was already there (same identity), and every member's status (its branch's: "end",
    "max_steps", "step_collapsed", ..., or "failed").

    Without `client` or `scheduler` a LocalCluster of `workers` processes runs the members,
    each worker with `threads` threads (Dask's, BLAS's and, with one, XLA's: one by default;
    :func:`local_cluster`).  `on_result(name, status)` is called after each member's result
    is written (the file closed).
    """
    import h5py

    from .io import write_branch
    from .version import __version__

    study.output.parent.mkdir(parents=True, exist_ok=True)
    members = {m.name: m for m in study.members}
    rows = {}
    with _open_study(study.output, "a") as f:
        done = _prepare(f, study)
        f.attrs["format"] = "anm-study"
        f.attrs["anm_version"] = __version__
        f.attrs["study_yaml"] = study.text
        f.attrs["system_yaml"] = study.system_text
        runs = f["runs"]
        for n in done:
            rows[n] = _row(study, members[n], runs[n])
        _write_summary(f, [rows[m.name] for m in study.members if m.name in rows])
    todo = [m for m in study.members if m.name not in done]
    result = {"done": [], "failed": [], "skipped": sorted(done),
              "status": {n: r["status"] for n, r in rows.items()}}
    if todo:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise InputError("anm sweep needs Dask distributed: pip install 'anm[sweep]' "
                             "(or dask[distributed])") from None
        own = cluster = None
        if client is None:
            if scheduler:
                client = own = Client(scheduler)
            else:
                cluster = local_cluster(workers, threads)
                try:
                    client = own = Client(cluster)
                except BaseException:
                    cluster.close()
                    raise
        futures = {}
        try:
            for m in todo:
                fut = client.submit(run_one, m.system, m.name, m.label, study.source,
                                    _variable(study, m), pure=False,
                                    key=f"{study.name}-{m.name}-{m.key[:16]}")
                futures[fut] = m.name
            bar = None
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(futures), desc="anm sweep", unit="run")
            for fut in as_completed(list(futures)):
                name = futures[fut]
                m = members[name]
                try:
                    r = fut.result()
                except Exception as exc:  # noqa: BLE001 - a task that could not run at all
                    r = {"name": name, "ok": False, "wall": np.nan, "traceback": "",
                         "error": f"{study.source}: {m.label}: {type(exc).__name__}: {exc}"}
                with h5py.File(study.output, "a") as f:
                    runs = f["runs"]
                    if name in runs:
                        del runs[name]
                    g = runs.create_group(name)
                    if r["ok"]:
                        write_branch(g, r["branch"], {"study": study.name, "run": m.label})
                        g.attrs.update(r["row"])
                        g.attrs["study_status"] = "done"
                        result["done"].append(name)
                    else:
                        g.attrs["study_status"] = "failed"
                        g.attrs["error"] = r["error"]
                        g.attrs["traceback"] = r["traceback"]
                        result["failed"].append(name)
                    g.attrs["wall"] = r["wall"]
                    g.attrs["assignments"] = json.dumps(m.values, default=repr)
                    g.attrs["label"] = m.label
                    g.attrs["member_key"] = m.key
                    g.attrs["anm_version"] = __version__
                    rows[name] = _row(study, m, g)
                    result["status"][name] = rows[name]["status"]
                    _write_summary(f, [rows[x.name] for x in study.members if x.name in rows])
                if bar is not None:
                    bar.update(1)
                if on_result is not None:
                    on_result(name, result["status"][name])
            if bar is not None:
                bar.close()
        finally:
            pending = [fu for fu in futures if not fu.done()]
            if own is not None:
                _close(own, cluster, pending)
            elif pending:
                client.cancel(pending)
    return result


#: how the summary line names the branch statuses of a success (Status.success), in its order;
#: the others are "stopped early" but for Status.ERROR, "stopped by an error"
_PHRASES = {Status.END.value: "reached the end", Status.START.value: "came back to the start",
            Status.CLOSED.value: "closed a loop", Status.MAX_STEPS.value: "stopped at max_steps",
            # (the ends of the curves of special points, anm.twoparam, not of a study's branches)
            Status.LEFT_RANGE.value: "left the range", Status.RESONANCE.value: "ended at a resonance",
            Status.TORUS_RESONANCE.value: "ended at a torus resonance"}
_ALWAYS = (Status.END.value, Status.MAX_STEPS.value)
assert set(_PHRASES) == {m.value for m in Status if m.success}


def counts(study: Study, result: Mapping) -> str:
    """The summary line of a run of `study`: its members counted by status, e.g. "12 runs: 7
    reached the end, 5 stopped at max_steps, 0 stopped early, 0 failed; 0 already done"."""
    c = Counter(result["status"].get(m.name, "failed") for m in study.members)
    parts = [f"{c.pop(s, 0)} {p}" for s, p in _PHRASES.items() if s in _ALWAYS or c.get(s)]
    errors = c.pop(Status.ERROR.value, 0)
    failed = c.pop("failed", 0)
    early = sum(c.values())
    detail = ", ".join(f"{v} {k}" for k, v in sorted(c.items()))
    parts.append(f"{early} stopped early" + (f" ({detail})" if detail else ""))
    if errors:
        parts.append(f"{errors} stopped by an error")
    parts.append(f"{failed} failed")
    return (f"{len(study.members)} runs: {', '.join(parts)}; {len(result['skipped'])} already "
            "done (not rerun)")


def problems(study: Study) -> list[str]:
    """One line per member that did not end well (failed, or stopped early or by an error),
    naming the study file and the member, from the study's result file."""
    import h5py

    out = []
    with _open_study(study.output, "r") as f:
        runs = f["runs"]
        for m in study.members:
            if m.name not in runs:
                continue
            g = runs[m.name]
            if g.attrs.get("study_status") != "done":
                out.append(str(g.attrs.get("error", "")))
                continue
            status = str(g.attrs.get("status", ""))
            if status not in _PHRASES:
                out.append(f"{study.source}: {m.label}: {status}: {g.attrs.get('message', '')}")
    return out


def failures(result: Mapping) -> list[str]:
    """The members that failed with an error: raised (no branch), or whose branch was stopped
    by an error (status "error")."""
    return sorted(n for n, s in result["status"].items() if s in ("failed", Status.ERROR.value))


def _open_study(path, mode: str):
    """The study file opened with h5py (mode "r" or "a"), or an InputError naming it: not a
    regular file, not HDF5 or damaged, or (to append) an HDF5 file of something else, which
    would be overwritten."""
    import os
    import stat

    import h5py

    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if mode == "r":
            raise InputError("the study's result file does not exist: run the study first",
                             source=str(path)) from None
        st = None
    except OSError as exc:
        raise InputError(f"cannot open the study's result file: {exc.strerror or exc}",
                         source=str(path)) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError("the study's result file is not a regular file: give another "
                         "`output`", source=str(path))
    from .io import open_hdf5

    try:
        if st is not None:     # the checks of every anm file read (damaged heaps included)
            open_hdf5(path, "an anm study file")[1].close()
        f = h5py.File(path, mode)
    except (OSError, ValueError) as exc:
        reason = exc.message if isinstance(exc, InputError) else exc
        raise InputError(f"the study's result file cannot be opened as HDF5 ({reason}): it is "
                         "damaged or not an anm study file; remove it or give another "
                         "`output`", source=str(path)) from None
    if st is not None and f.attrs.get("format", "anm-study") != "anm-study":
        kind = f.attrs.get("format")
        f.close()
        raise InputError(f"the study's result file is an {kind!r} file, not an anm study: "
                         "give another `output`", source=str(path))
    if mode == "r" and "runs" not in f:
        f.close()
        raise InputError("not an anm study file (no group `runs`)", source=str(path))
    return f


def summary(path) -> list[dict]:
    """The summary table of a study file, as rows."""
    import h5py

    with _open_study(path, "r") as f:
        try:
            g = f["summary"]
            cols = json.loads(g.attrs["columns"])
            data = {c: g[c][()] for c in cols}
        except (KeyError, ValueError, TypeError, OSError) as exc:
            raise InputError(f"damaged anm study file: its summary cannot be read ({exc}); "
                             "run the study again", source=str(path)) from None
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

    with _open_study(path, "r") as f:
        if f"runs/{name}" not in f:
            raise InputError(f"the study file has no run {name!r}", source=str(path))
        g = f[f"runs/{name}"]
        if g.attrs.get("study_status") != "done":
            raise InputError(f"run {name} failed: {g.attrs.get('error', '')}", source=str(path))
        return read_branch(g, f"{path}#{name}")
