"""HDF5 files of branches that explain themselves (layout: ``docs/hdf5.md``)."""

from __future__ import annotations

import dataclasses
import datetime
import json
import platform
from pathlib import Path

import h5py
import numpy as np

from .errors import InputError

FORMAT = "anm-branch"
FORMAT_VERSION = 1
LAYOUT = ("U = [coefficients of each unknown in the order of `variables`, then the continuation "
          "parameter]; coefficients of one unknown: [c0, c1, s1, ..., cH, sH] with "
          "x(t) = c0 + sum_k ck cos(k tau) + sk sin(k tau), tau = omega t / period")


def _paths(path):
    """The target path and the temporary one written first (renamed when complete)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path, path.with_name(path.name + ".part")


def _header(f, fmt: str, system):
    """Attributes every anm file carries: format, versions, time, machine, system name."""
    from . import __version__

    a = f.attrs
    a["format"] = fmt
    a["anm_version"] = __version__
    a["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    a["machine"] = f"{platform.node()} {platform.machine()} {platform.python_version()}"
    a["system_name"] = system.name
    return a


def save(branch, path, settings: dict | None = None) -> None:
    """Write `branch` to `path` (overwritten).  `settings`: extra run options to record."""

    system = branch.system
    run = {"harmonics": branch.H, "period": system.period}
    if system.continuation is not None:
        run["continuation"] = system.continuation.to_dict()
    run.update(settings or {})
    path, tmp = _paths(path)
    with h5py.File(tmp, "w") as f:
        write_branch(f, branch, run)
    tmp.replace(path)


def write_branch(f, branch, run: dict) -> None:
    """Write `branch` into an open HDF5 file or group `f` (the layout of :func:`save`)."""
    system = branch.system
    a = _header(f, FORMAT, system)
    a["format_version"] = FORMAT_VERSION
    a["description"] = system.description or ""
    a["parameter"] = branch.parameter
    a["harmonics"] = branch.H
    a["stride"] = branch.stride
    a["period"] = system.period
    a["variables"] = json.dumps(list(branch.variables))
    a["layout"] = LAYOUT
    a["status"] = str(branch.status)
    a["message"] = branch.message
    f.create_dataset("system_yaml", data=system.text or "")
    f.create_dataset("settings_json", data=json.dumps(run, indent=1))
    st = f.create_group("stats")
    for k, v in branch.stats.items():
        st.attrs[k] = v
    g = f.create_group("points")
    g.create_dataset("U", data=branch.points)
    g.create_dataset("param", data=branch.param)
    g.create_dataset("omega", data=branch.omega)
    g.create_dataset("s", data=branch.s)
    g = f.create_group("steps")
    if branch.steps:
        # on a harmonic lattice only the solved entries (positions: `slots`; the rest is zero)
        g.create_dataset("series", data=np.stack([s.series for s in branch.steps]),
                         compression="gzip")
        if branch.steps[0].slots is not None:
            g.create_dataset("slots", data=branch.steps[0].slots)
    g.create_dataset("length", data=np.array([s.length for s in branch.steps], dtype=float))
    g.create_dataset("s0", data=np.array([s.s0 for s in branch.steps], dtype=float))
    g.create_dataset("corrected", data=np.array([s.corrected for s in branch.steps], dtype=bool))
    g.create_dataset("residual", data=np.array([s.residual for s in branch.steps], dtype=float))
    if branch.has_stability():
        g = f["points"]
        fl = branch.floquet
        g.create_dataset("stable", data=branch.stable)
        g.create_dataset("multipliers", data=branch.multipliers)
        g.create_dataset("n_unstable", data=np.sum(np.abs(branch.multipliers) > 1 + 1e-7,
                                                   axis=1))
        g.create_dataset("exponents", data=np.array([q.exponents for q in fl]))
        g.create_dataset("floquet_period", data=np.array([q.period for q in fl], dtype=float))
        g.create_dataset("clean", data=np.array([bool(q.clean) for q in fl]))
    # the special-point analysis where it was made (folds with multipliers, period doublings,
    # Neimark-Sacker, branch points: attribute complete = 1), else the located events
    complete = branch.special is not None
    special = branch.special if complete else (branch.located_events() if branch.steps else [])
    _write_points(f.create_group("special_points"), special, branch.points.shape[1], complete)
    if branch.steps:
        _write_points(f.create_group("events"), branch.located_events(),
                      branch.points.shape[1], False)


def _write_points(g, special, size: int, complete: bool) -> None:
    """Special points (anm.events.SpecialPoint) as columns of group `g`."""
    g.attrs["complete"] = int(complete)
    g.create_dataset("kind", data=[str(p.kind) for p in special], dtype=h5py.string_dtype())
    g.create_dataset("name", data=[p.name for p in special], dtype=h5py.string_dtype())
    g.create_dataset("step", data=np.array([p.step for p in special], dtype=np.int64))
    g.create_dataset("param", data=np.array([p.param for p in special], dtype=float))
    g.create_dataset("s", data=np.array([p.s for p in special], dtype=float))
    g.create_dataset("interval", data=np.array([p.interval for p in special],
                                               dtype=float).reshape(len(special), 2))
    g.create_dataset("test_value", data=np.array([p.test for p in special], dtype=float))
    g.create_dataset("omega", data=np.array([p.omega for p in special], dtype=float))
    g.create_dataset("U", data=np.array([p.U for p in special], dtype=float).reshape(
        len(special), size))
    g.create_dataset("test", data=[p.label for p in special], dtype=h5py.string_dtype())
    if special and all(p.multipliers is not None for p in special):
        g.create_dataset("multipliers", data=np.array([p.multipliers for p in special]))


def _read_points(g, branch) -> tuple[list, bool]:
    """(the special points of group `g`, whether they are the complete analysis); files of
    earlier versions lack step, interval, test_value and name (step found from s)."""
    from .events import SpecialPoint

    n = len(g["kind"])
    text = lambda v: v.decode() if isinstance(v, bytes) else str(v)  # noqa: E731
    complete = bool(g.attrs.get("complete", "multipliers" in g))
    edges = np.array([st.s0 for st in branch.steps])
    out = []
    for i in range(n):
        s = float(g["s"][i])
        step = int(g["step"][i]) if "step" in g else int(
            np.clip(np.searchsorted(edges, s, side="right") - 1, 0, max(len(edges) - 1, 0)))
        out.append(SpecialPoint(
            kind=text(g["kind"][i]), step=step, s=s, param=float(g["param"][i]),
            U=g["U"][i], name=text(g["name"][i]) if "name" in g else "",
            test=float(g["test_value"][i]) if "test_value" in g else np.nan,
            label=text(g["test"][i]) if "test" in g else "",
            interval=tuple(g["interval"][i]) if "interval" in g else (np.nan, np.nan),
            omega=float(g["omega"][i]) if "omega" in g else np.nan,
            multipliers=g["multipliers"][i] if "multipliers" in g else None))
    return out, complete


def _open(path):
    """(path, the HDF5 file opened for reading), or InputError naming the file."""
    path = Path(path)
    try:
        return path, h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot open as HDF5: {exc}", source=str(path)) from None


def load(path):
    """Read a branch written by :func:`save` (or ``anm continue``)."""
    path, f = _open(path)
    with f:
        try:
            return _read(f, path)
        except KeyError as exc:
            raise InputError(f"incomplete anm branch file (missing {exc}); it was probably "
                             "written by an interrupted program", source=str(path)) from None


def _read(f, path):
    from .branch import Branch, Step
    from .system import System

    if f.attrs.get("format") != FORMAT:
        raise InputError("not an anm branch file (attribute `format` is not "
                         f"{FORMAT!r})", source=str(path))
    text = f["system_yaml"][()].decode() if isinstance(f["system_yaml"][()], bytes) \
        else str(f["system_yaml"][()])
    system = System.from_yaml_text(text, source=f"{path}#system_yaml")
    H = int(f.attrs["harmonics"])
    U = f["points/U"][()]
    g = f["steps"]
    steps = []
    s0 = g["s0"][()]
    if "series" in g:
        series = g["series"][()]
        slots = g["slots"][()] if "slots" in g else None
        for k in range(series.shape[0]):
            steps.append(Step(series=series[k], length=float(g["length"][k]),
                              s0=float(s0[k]), corrected=bool(g["corrected"][k]),
                              residual=float(g["residual"][k]), U_end=U[k + 1],
                              slots=slots, full_size=U.shape[1]))
    stats = {k: (v.item() if hasattr(v, "item") else v) for k, v in f["stats"].attrs.items()}
    b = Branch(system=system, variables=json.loads(f.attrs["variables"]), H=H,
               parameter=str(f.attrs["parameter"]), steps=steps, points=U,
               status=str(f.attrs["status"]), message=str(f.attrs["message"]), stats=stats,
               stride=int(f.attrs.get("stride", 1)))
    if "points/stable" in f:
        b.floquet = _read_floquet(f["points"], b)
    if "special_points" in f and "kind" in f["special_points"]:
        special, complete = _read_points(f["special_points"], b)
        if complete:
            b.special = special
    if "events" in f:
        b.events = _read_points(f["events"], b)[0]
    return b


def _read_floquet(g, branch) -> list:
    """The Floquet results of the points; files of earlier versions hold only the multipliers
    and stability (the exponents then follow from the multipliers and the period, and
    whether Hill's selection was clean is unknown: None)."""
    from .stability import Floquet

    mult, stable = g["multipliers"][()], g["stable"][()]
    if "floquet_period" in g:
        period, exps, clean = g["floquet_period"][()], g["exponents"][()], g["clean"][()]
    else:
        omega = branch.omega
        period = branch.system.period * 2 * np.pi / omega / branch.stride
        with np.errstate(divide="ignore", invalid="ignore"):
            exps = np.log(mult.astype(complex)) / period[:, None]
        clean = [None] * len(mult)
    return [Floquet(exponents=exps[i], multipliers=mult[i], stable=bool(stable[i]),
                    n_unstable=int(np.sum(np.abs(mult[i]) > 1 + 1e-7)),
                    clean=None if clean[i] is None else bool(clean[i]), period=float(period[i]))
            for i in range(len(mult))]


SIM_FORMAT = "anm-simulation"


def save_simulation(path, system, kind: str, result, settings: dict | None = None) -> None:
    """Write steady states / sweeps (a list of SteadyState) or a Ramp to HDF5.

    Layout: root attributes format="anm-simulation", kind ("steady", "sweep-up", "sweep-down",
    "ramp"), anm_version, created, parameter, variables; datasets system_yaml, settings_json;
    for steady states and sweeps ``points/value, rms/<var>, peak/<var>, periodic, periods,
    coefficients/<var> (P, 2H+1), period_t (P, m), period_Y (P, m, n_state)``; for a ramp
    ``t, Y, param, phase, orders/order_<k>/<var>, order_param``.
    """

    path, tmp = _paths(path)
    with h5py.File(tmp, "w") as f:
        a = _header(f, SIM_FORMAT, system)
        a["kind"] = kind
        a["parameter"] = (system.continuation.parameter if system.continuation else "omega") \
            if kind != "ramp" else result.parameter
        f.create_dataset("system_yaml", data=system.text or "")
        f.create_dataset("settings_json", data=json.dumps(settings or {}, indent=1))
        if kind == "ramp":
            a["variables"] = json.dumps(list(result.names))
            for name in ("t", "Y", "param", "phase", "order_param"):
                f.create_dataset(name, data=getattr(result, name), compression="gzip")
            g = f.create_group("orders")
            for k, d in result.orders.items():
                h = g.create_group(f"order_{k}")
                for n, v in d.items():
                    h.create_dataset(n, data=v)
        else:
            states = result
            names = sorted(states[0].coefficients)
            a["variables"] = json.dumps(names)
            g = f.create_group("points")
            g.create_dataset("value", data=[s.value for s in states])
            g.create_dataset("periodic", data=[s.periodic for s in states])
            g.create_dataset("periods", data=[s.periods for s in states])
            g.create_dataset("mismatch", data=[s.mismatch for s in states])
            for key in ("rms", "peak"):
                h = g.create_group(key)
                for n in names:
                    h.create_dataset(n, data=[getattr(s, key)[n] for s in states])
            h = g.create_group("coefficients")
            for n in names:
                h.create_dataset(n, data=np.array([s.coefficients[n] for s in states]))
            g.create_dataset("period_t", data=np.array([s.t for s in states]), compression="gzip")
            g.create_dataset("period_Y", data=np.array([s.Y for s in states]), compression="gzip")
            g.attrs["state_names"] = json.dumps(list(states[0].names))
    tmp.replace(path)


def load_simulation(path) -> dict:
    """Read a file of :func:`save_simulation` as a dict of arrays (same names as the layout)."""
    path, f = _open(path)
    with f:
        if f.attrs.get("format") != SIM_FORMAT:
            raise InputError(f"not an anm simulation file (format is not {SIM_FORMAT!r})",
                             source=str(path))
        out = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        out["variables"] = json.loads(f.attrs["variables"])

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        f.visititems(visit)
    return out
