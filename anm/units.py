"""Physical units of a system's results: speeds in rpm, time in s, unknowns in their units.

A system may say what its model units are (the YAML key ``units``, docs/yaml.md); a geartrain
(:mod:`anm.gears`) and the pump (:mod:`anm.pump`) write it for the systems they generate, a
hand-written file may give it, and a file without it stays dimensionless::

    units:
      speed: {unit: rpm, scale: 10443.9, label: "speed of g1"}  # rpm = scale * omega
      time: {unit: s, scale: 1.15e-5}                          # s = scale * t
      unknowns:
        d_g1_g2: {unit: um, scale: 10.0, label: "transmission error g1-g2"}
      show: [d_g1_g2]          # summarised by `anm continue`, the first drawn by default
      norm: rms                # the norm drawn by default

``scale`` is the physical value of one model unit.  The speed converts the parameter
``omega`` (the angular frequency of the solutions), the time converts ``t``.

The norms of a periodic signal x(t) = c0 + sum_k ck cos(k tau) + sk sin(k tau)
(:data:`NORMS`): ``mean`` c0 (the static part), ``rms`` the alternating RMS, the mean removed,
sqrt(sum_k (ck^2 + sk^2) / 2) (Parseval), ``p2p`` max x - min x over the period, ``max``
max |x(t)| (the mean included: the peak of a branch diagram).  :func:`table` gives them for
every point of a branch, in physical units where the system has them; the HDF5 files store
them (docs/hdf5.md) and ``anm export --csv`` writes them.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Mapping

from .errors import InputError

#: the norms of a periodic signal, in the order of the tables, and what each is
NORMS = {"mean": "mean (static part)", "rms": "alternating RMS (mean removed)",
         "p2p": "peak-to-peak", "max": "max |x(t)| (mean included)"}
#: the norm drawn by default where a system has no units (the branch diagram's peak)
DIMENSIONLESS_NORM = "max"


def _suggest(word: str, candidates) -> str:
    """" (did you mean 'x'?)" for a close candidate (as anm.system.suggest, which imports this
    module)."""
    import difflib

    close = difflib.get_close_matches(word, [str(c) for c in candidates], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _positive(v) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v > 0)


@dataclasses.dataclass(frozen=True)
class Scale:
    """One quantity's unit: its physical value is ``scale`` times the model value."""

    unit: str
    scale: float
    label: str = ""

    def to_dict(self) -> dict:
        d = {"unit": self.unit, "scale": float(self.scale)}
        if self.label:
            d["label"] = self.label
        return d


@dataclasses.dataclass(frozen=True)
class Units:
    """What the model units of a system are (the YAML key ``units``; module docstring)."""

    speed: Scale | None = None
    time: Scale | None = None
    unknowns: Mapping[str, Scale] = dataclasses.field(default_factory=dict)
    show: tuple = ()
    norm: str = "rms"

    # -- reading -------------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], unknowns, err) -> "Units":
        """The record of mapping `d` (YAML), checked: `unknowns` the system's, `err(message,
        key)` the system's InputError (with the line of `key`)."""
        if not isinstance(d, Mapping):
            raise err("`units` must be a mapping with `speed`, `time`, `unknowns`, `show`, "
                      "`norm` (docs/yaml.md)", "units")
        keys = ("speed", "time", "unknowns", "show", "norm")
        for k in d:
            if k not in keys:
                raise err(f"unknown key {k!r} in `units`{_suggest(str(k), keys)}; allowed: "
                          f"{', '.join(keys)}", f"units.{k}")

        def scale(v, where):
            if not isinstance(v, Mapping) or set(v) - {"unit", "scale", "label"} or \
                    "unit" not in v or "scale" not in v:
                raise err(f"`{where}` must be {{unit: ..., scale: ..., label: ...}} (scale: the "
                          "physical value of one model unit)", where)
            if not (isinstance(v["unit"], str) and v["unit"].strip()):
                raise err(f"`{where}.unit` must be a unit name such as rpm, um, bar", where)
            if not _positive(v["scale"]):
                raise err(f"`{where}.scale` must be a positive number (the physical value of "
                          f"one model unit), got {v['scale']!r}", where)
            label = v.get("label", "")
            if not isinstance(label, str):
                raise err(f"`{where}.label` must be text", where)
            return Scale(unit=v["unit"].strip(), scale=float(v["scale"]), label=label)

        speed = scale(d["speed"], "units.speed") if d.get("speed") is not None else None
        time = scale(d["time"], "units.time") if d.get("time") is not None else None
        quantities = d.get("unknowns") or {}
        if not isinstance(quantities, Mapping):
            raise err("`units.unknowns` must map unknowns to {unit, scale, label}",
                      "units.unknowns")
        for name in quantities:
            if name not in unknowns:
                raise err(f"`units.unknowns` names {name!r}, which is not an unknown"
                          f"{_suggest(str(name), unknowns)}", f"units.unknowns.{name}")
        quantities = {str(k): scale(v, f"units.unknowns.{k}") for k, v in quantities.items()}
        show = d.get("show") or []
        if not (isinstance(show, (list, tuple)) and all(isinstance(s, str) for s in show)):
            raise err("`units.show` must be a list of unknowns", "units.show")
        for s in show:
            if s not in quantities:
                raise err(f"`units.show` names {s!r}, which has no unit in `units.unknowns`",
                          "units.show")
        norm = d.get("norm", "rms")
        if norm not in NORMS:
            raise err(f"`units.norm` must be one of {', '.join(NORMS)}, got {norm!r}",
                      "units.norm")
        return cls(speed=speed, time=time, unknowns=quantities, show=tuple(show), norm=norm)

    def to_dict(self) -> dict:
        d = {}
        if self.speed is not None:
            d["speed"] = self.speed.to_dict()
        if self.time is not None:
            d["time"] = self.time.to_dict()
        if self.unknowns:
            d["unknowns"] = {k: v.to_dict() for k, v in self.unknowns.items()}
        if self.show:
            d["show"] = list(self.show)
        d["norm"] = self.norm
        return d

    # -- conversions ---------------------------------------------------------------------------

    def rpm(self, omega):
        """The speed [speed.unit] at model angular frequency `omega`."""
        return self._need_speed() * omega

    def omega(self, speed):
        """The model angular frequency at `speed` [speed.unit]."""
        return speed / self._need_speed()

    def _need_speed(self) -> float:
        if self.speed is None:
            raise InputError("the system has no speed scale (`units.speed`): no rpm")
        return self.speed.scale

    def label(self, name: str) -> str:
        """How a quantity is named in summaries and on axes: its label, or its name."""
        s = self.unknowns.get(name)
        return s.label if s is not None and s.label else name


# -- numbers with units on the command line --------------------------------------------------------

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/%]*)\s*$")


def split_value(text: str):
    """(number, unit) of text such as ``"3000rpm"``, ``"3000 rpm"``, ``"2s"`` or ``"0.4"``
    (unit ""), or None where it is not a number with an optional unit."""
    m = _NUMBER.match(str(text))
    if m is None:
        return None
    return float(m.group(1)), m.group(2)


def system_has_no(what: str, system) -> str:
    """The end of a message refusing a unit on a system without that scale."""
    return (f"{system.name} has no {what} scale (its file has no `units.{what}`: a "
            "dimensionless system)")


def parse_speed(text: str, system, option: str) -> tuple[float, bool]:
    """(omega, whether `text` gave a speed unit) of a command-line value: a bare number is the
    model's omega, ``3000rpm`` a speed converted by the system's ``units.speed``; a unit the
    system does not have, or any unit on a dimensionless system, is an InputError naming
    `option`."""
    v = split_value(text)
    if v is None:
        raise InputError(f"{option} {text!r}: give a number (omega) or a speed such as "
                         "3000rpm", source=system.source)
    number, unit = v
    if not unit:
        return number, False
    u = getattr(system, "units", None)
    if u is None or u.speed is None:
        raise InputError(f"{option} {text}: {system_has_no('speed', system)}, so no "
                         f"{unit}; give omega as a bare number", source=system.source)
    if unit.lower() != u.speed.unit.lower():
        raise InputError(f"{option} {text}: unknown unit {unit!r}; the speed of {system.name} "
                         f"is in {u.speed.unit} (e.g. 3000{u.speed.unit}), or give omega as a "
                         "bare number", source=system.source)
    return number / u.speed.scale, True


def parse_duration(text: str, system, option: str) -> tuple[float, bool]:
    """(duration in model time units, whether `text` gave the unit s): ``2s`` converts by the
    system's ``units.time``, a bare number is in model time units."""
    v = split_value(text)
    if v is None:
        raise InputError(f"{option} {text!r}: give a duration (model time units, or e.g. 2s)",
                         source=system.source)
    number, unit = v
    if not unit:
        return number, False
    u = getattr(system, "units", None)
    if u is None or u.time is None:
        raise InputError(f"{option} {text}: {system_has_no('time', system)}, so no {unit}; "
                         "give the duration in model time units (a bare number)",
                         source=system.source)
    if unit.lower() != u.time.unit.lower():
        raise InputError(f"{option} {text}: unknown unit {unit!r}; durations of {system.name} "
                         f"are in {u.time.unit} (e.g. 2{u.time.unit}) or bare model time units",
                         source=system.source)
    return number / u.time.scale, True


# -- norms ---------------------------------------------------------------------------------------


def norm(X, which: str, torus: bool = False):
    """The norm `which` (:data:`NORMS`) of the Fourier series ``X[..., 2H+1]`` (model units);
    with `torus`, of the quasi-periodic ``X[..., 2 H2 + 1, 2H+1]`` (the slots in theta2 of an
    unknown of anm.torus), over the torus."""
    import numpy as np

    from .fourier import max_abs, max_value

    X = np.asarray(X, dtype=float)
    if torus:
        return _torus_norm(X, which)
    if which == "mean":
        return X[..., 0].copy()
    if which == "rms":
        return np.sqrt(0.5 * np.sum(X[..., 1:] ** 2, axis=-1))
    flat = X.reshape(-1, X.shape[-1])
    if which == "p2p":
        out = max_value(flat) + max_value(-flat)
    elif which == "max":
        out = max_abs(flat)
    else:
        raise ValueError(f"unknown norm {which!r}: one of {', '.join(NORMS)}")
    return np.asarray(out).reshape(X.shape[:-1])


def _torus_norm(X, which: str):
    import numpy as np

    from .fourier import torus_grid, torus_mean_square

    if which == "mean":
        return X[..., 0, 0].copy()
    if which == "rms":           # alternating: the mean over the torus removed
        return np.sqrt(np.maximum(torus_mean_square(X) - X[..., 0, 0] ** 2, 0.0))
    if which not in ("p2p", "max"):
        raise ValueError(f"unknown norm {which!r}: one of {', '.join(NORMS)}")
    G = torus_grid(X)[2]
    if which == "max":
        return np.max(np.abs(G), axis=(-2, -1))
    return np.max(G, axis=(-2, -1)) - np.min(G, axis=(-2, -1))


def quantity_label(system, name: str, which: str, harmonic: int | None = None) -> str:
    """An axis label: what is drawn (the quantity's label, the norm) and its unit."""
    u = getattr(system, "units", None)
    s = u.unknowns.get(name) if u is not None else None
    what = (f"harmonic {harmonic} amplitude" if harmonic is not None
            else NORMS[which].split(" (")[0] if which != "max" else "max |x(t)|")
    if s is None:
        what = what.replace("|x(t)|", f"|{name}(t)|")
        return f"{what} of {name}" if "|" not in what else what
    what = what.replace("|x(t)|", "|.|")
    return f"{u.label(name)}, {what} [{s.unit}]"


def speed_label(system) -> str:
    u = system.units
    return f"{u.speed.label or 'speed'} [{u.speed.unit}]"


# -- tables of physical quantities -----------------------------------------------------------------


@dataclasses.dataclass
class Table:
    """Columns of numbers, one row per point, each with its unit ("" for a number without
    one) and meaning: the physical quantities of a branch or a simulation."""

    columns: dict = dataclasses.field(default_factory=dict)
    units: dict = dataclasses.field(default_factory=dict)
    meanings: dict = dataclasses.field(default_factory=dict)

    def add(self, name: str, values, unit: str, meaning: str = "") -> None:
        import numpy as np

        self.columns[name] = np.asarray(values, dtype=float)
        self.units[name] = unit
        self.meanings[name] = meaning

    def __contains__(self, name) -> bool:
        return name in self.columns

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


#: the column of the speed in a table
SPEED = "speed"


def column(name: str, which: str) -> str:
    """The table column of norm `which` of unknown `name`: ``"d_g1_g2.rms"``."""
    return f"{name}.{which}"


def _add_norms(t: Table, system, name: str, values: Mapping[str, Any]) -> None:
    s = system.units.unknowns[name]
    for which in NORMS:
        if which in values:
            t.add(column(name, which), values[which] * s.scale, s.unit,
                  f"{system.units.label(name)}: {NORMS[which]}")


def table(branch) -> Table | None:
    """The physical quantities at the points of `branch` (None where its system has no
    units): the speed (where the system has a speed scale and omega is known) and the norms
    of every unknown with a unit, in that unit."""
    import numpy as np

    system = branch.system
    u = getattr(system, "units", None)
    if u is None:
        return None
    t = Table()
    if u.speed is not None and np.all(np.isfinite(branch.omega)):
        t.add(SPEED, u.rpm(branch.omega), u.speed.unit, u.speed.label or "speed")
    torus = getattr(branch, "torus", None)
    for name in u.unknowns:
        on_torus = torus is not None and name in torus.names
        if name in branch.variables or on_torus:
            X = branch.coefficients(name)
            _add_norms(t, system, name, {w: norm(X, w, on_torus) for w in NORMS})
    return t


def states_table(system, values, states) -> Table | None:
    """The same for RK4 steady states (:class:`anm.timeint.SteadyState`) at parameter
    `values`: mean from c0, alternating RMS and peak-to-peak from the samples of the period,
    max |x| the peak."""
    import numpy as np

    u = getattr(system, "units", None)
    if u is None:
        return None
    t = Table()
    parameter = system.continuation.parameter if system.continuation else "omega"
    if u.speed is not None:
        omega = (np.asarray(values, dtype=float) if parameter == "omega" else
                 np.full(len(values), system.parameters.get("omega", np.nan)))
        if np.all(np.isfinite(omega)):
            t.add(SPEED, u.rpm(omega), u.speed.unit, u.speed.label or "speed")
    for name in u.unknowns:
        if not states or name not in states[0].coefficients:
            continue
        mean = np.array([s.coefficients[name][0] for s in states])
        if all(name in getattr(s, "ac_rms", {}) for s in states):
            ac = np.array([s.ac_rms[name] for s in states])
        else:                       # states of before `ac_rms`: the same from rms and mean
            rms = np.array([s.rms[name] for s in states])
            ac = np.sqrt(np.maximum(rms ** 2 - mean ** 2, 0.0))
        vals = {"mean": mean, "rms": ac}
        if all(name in getattr(s, "p2p", {}) for s in states):
            vals["p2p"] = np.array([s.p2p[name] for s in states])
        if all(name in s.peak for s in states):
            vals["max"] = np.array([s.peak[name] for s in states])
        _add_norms(t, system, name, vals)
    return t


def ramp_tables(system, ramp) -> tuple[Table, Table] | None:
    """The physical quantities of a ramp (:class:`anm.timeint.Ramp`), None where the system
    has no units: (the samples: time [s] and speed; the order tracking: speed and the
    amplitude of each tracked order of every unknown with a unit, in that unit)."""
    import numpy as np

    u = getattr(system, "units", None)
    if u is None:
        return None
    samples, orders = Table(), Table()
    if u.time is not None:
        samples.add("t", np.asarray(ramp.t) * u.time.scale, u.time.unit, "time")
    if u.speed is not None and ramp.parameter == "omega":
        samples.add(SPEED, u.rpm(np.asarray(ramp.param)), u.speed.unit, u.speed.label or "speed")
        orders.add(SPEED, u.rpm(np.asarray(ramp.order_param)), u.speed.unit,
                   (u.speed.label or "speed") + " (middle of the window)")
    for k, tracked in ramp.orders.items():
        for name, values in tracked.items():
            s = u.unknowns.get(name)
            if s is not None:
                orders.add(f"order_{k}.{name}", np.asarray(values) * s.scale, s.unit,
                           f"{u.label(name)}: amplitude of order {k}")
    return samples, orders


def simulation_values(sim: Mapping, system, var: str, which: str, harmonic: int | None = None,
                      in_speed: bool = True):
    """(abscissa, ordinate) of a simulation file's points (:func:`anm.io.load_simulation`) in
    the units of `system`: the speed where `in_speed` (else the parameter) and the norm `which`
    (or the amplitude of `harmonic`) of `var` in its unit.  Steady states and sweeps: mean from
    c0, alternating RMS and peak-to-peak of the sampled period (files before them: from the
    RMS and c0, and from the Fourier coefficients), max |x| the peak; a ramp: the tracked
    order 1 (or `harmonic`) of `var` against the window's parameter."""
    import numpy as np

    u = getattr(system, "units", None)
    scale = u.unknowns[var].scale if u is not None and var in u.unknowns else 1.0
    speed = u is not None and u.speed is not None and in_speed
    if sim["kind"] == "ramp":
        key = f"orders/order_{harmonic or 1}/{var}"
        x = np.asarray(sim["order_param"], dtype=float)
        y = np.asarray(sim.get(key, np.full(len(x), np.nan)), dtype=float)
        return (u.rpm(x) if speed else x), y * scale
    x = np.asarray(sim["points/value"], dtype=float)
    c = sim.get(f"points/coefficients/{var}")
    if harmonic is not None:
        y = np.hypot(c[:, 2 * harmonic - 1], c[:, 2 * harmonic]) if harmonic else np.abs(c[:, 0])
    elif which == "max":
        y = np.asarray(sim[f"points/peak/{var}"], dtype=float)
    elif which == "mean":
        y = c[:, 0]
    elif which == "rms":
        y = sim.get(f"points/ac_rms/{var}")
        if y is None:
            rms = np.asarray(sim[f"points/rms/{var}"], dtype=float)
            y = np.sqrt(np.maximum(rms ** 2 - c[:, 0] ** 2, 0.0))
    else:
        y = sim.get(f"points/p2p/{var}")
        if y is None:
            y = norm(c, "p2p")
    return (u.rpm(x) if speed else x), np.asarray(y, dtype=float) * scale
