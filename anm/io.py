"""HDF5 files of branches that explain themselves (layout: ``docs/hdf5.md``): reading them back
(:func:`load`, :func:`read_branch`), and the files of time simulations.  Writing a branch is
:mod:`anm.writer`'s (re-exported here)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .branch import Branch, Step
from .errors import InputError
from .events import SpecialPoint
from .floquet import Floquet
from .system import System
from .writer import (FORMAT, FORMAT_VERSION, LAYOUT, header, replacing, save,  # noqa: F401
                     write_branch)

__all__ = ["FORMAT", "FORMAT_VERSION", "LAYOUT", "load", "load_simulation", "read_branch", "save",
           "save_simulation", "write_branch"]


def _read_points(g, branch) -> tuple[list, bool]:
    """(the special points of group `g`, whether they are the complete analysis); files of
    earlier versions lack step, interval, test_value and name (step found from s)."""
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
            return read_branch(f, path)
        except KeyError as exc:
            raise InputError(f"incomplete anm branch file (missing {exc}); it was probably "
                             "written by an interrupted program", source=str(path)) from None


def read_branch(f, path):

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
        signs = g["det_sign"][()] if "det_sign" in g else np.full(series.shape[0], np.nan)
        for k in range(series.shape[0]):
            steps.append(Step(series=series[k], length=float(g["length"][k]),
                              s0=float(s0[k]), corrected=bool(g["corrected"][k]),
                              residual=float(g["residual"][k]), U_end=U[k + 1],
                              slots=slots, full_size=U.shape[1], det_sign=float(signs[k])))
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
    mult, stable = g["multipliers"][()], g["stable"][()]
    if "floquet_period" in g:
        period, exps, clean = g["floquet_period"][()], g["exponents"][()], g["clean"][()]
    else:
        omega = branch.omega
        period = branch.system.period * 2 * np.pi / omega / branch.stride
        with np.errstate(divide="ignore", invalid="ignore"):
            exps = np.log(mult.astype(complex)) / period[:, None]
        clean = [None] * len(mult)
    # files before the monodromy method hold Hill's results
    method = ([m.decode() for m in g["floquet_method"][()]] if "floquet_method" in g
              else ["hill"] * len(mult))
    return [Floquet(exponents=exps[i], multipliers=mult[i], stable=bool(stable[i]),
                    n_unstable=int(np.sum(np.abs(mult[i]) > 1 + 1e-7)),
                    clean=None if clean[i] is None else bool(clean[i]), period=float(period[i]),
                    method=method[i])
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

    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        a = header(f, SIM_FORMAT, system)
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
