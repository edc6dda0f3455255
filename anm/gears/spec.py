"""A geartrain as the user describes it: gears, meshes, links, torques (YAML or Python).

The description is validated here, once, with errors that name the file, line and element;
:mod:`anm.gears.model` turns a valid :class:`Train` into equations.  Units are SI (kg, kg m^2,
m, N/m, N s/m, N m, rad/s) except angles, given in degrees, and speeds, given in rpm.

Conventions (thesis ch. 2 eqs. 1-4): every rotation is counterclockwise-positive about z; the
transmission error of a mesh between gears i and j (external spur gears, which counter-rotate)
is ``delta = R_i theta_i + R_j theta_j + (u_j - u_i) . n`` along the drive line of action n,
so rigid meshing keeps ``delta = 0`` and ``delta > b/2`` loads the drive flank.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..system import System, finite, suggest, read_yaml

GROUND = "motor"          # the far end of a link to the frame (an ideal motor, possibly moving)
LEVELS = ("torsional", "lateral", "planar")


# --------------------------------------------------------------------------------------------
# elements


@dataclasses.dataclass(frozen=True)
class Gear:
    name: str
    inertia: float
    mass: float
    teeth: int
    base_radius: float
    module: float | None = None
    pressure_angle: float = 20.0            # deg
    bearing_stiffness: float | None = None  # N/m (x and y)
    bearing_damping: float = 0.0
    bearing_table: tuple | None = None      # (displacement [m], stiffness [N/m]), exact form only


@dataclasses.dataclass(frozen=True)
class Mesh:
    """One gear mesh; ``gears[0]`` is the driving side of the pair."""

    name: str
    gears: tuple[str, str]
    mean: float                              # mean mesh stiffness k_m0 [N/m]
    cos: tuple[float, ...]                   # k_m(t)/k_m0 = 1 + sum cos_j cos(j phi) + sin_j sin
    sin: tuple[float, ...]
    backlash: float                          # total backlash x_b [m]
    phase: float = 0.0                       # deg of the mesh cycle
    damping: float = 0.0                     # constant mesh damping c_m [N s/m] (thesis ch. 3)
    drive: float = 20.0                      # drive line of action: deg from the y axis
    back: float = 20.0                       # back-side line of action: deg from the y axis
    drive_side: str = "front"
    squeeze: Mapping | None = None           # lubricant squeeze (eqs. 5-7), exact form only
    load_table: Mapping | None = None        # k(delta, mesh position) table, exact form only
    stiffness_source: str = ""               # how the stiffness was obtained (for the record)

    def stiffness(self, phi) -> np.ndarray:
        """k_m at mesh phase(s) phi [rad of the mesh cycle]."""
        phi = np.asarray(phi, dtype=float)
        out = np.ones_like(phi)
        for j, (c, s) in enumerate(zip(self.cos, self.sin), start=1):
            out = out + c * np.cos(j * phi) + s * np.sin(j * phi)
        return self.mean * out


@dataclasses.dataclass(frozen=True)
class Link:
    """A torsional spring/damper: a shaft between two gears, or a gear to the motor (frame).

    ``motion`` (links to the motor only): the motor's angle fluctuation about its nominal
    rotation, ``theta_p'' = acceleration * sin(2 pi f t)`` (thesis eq. 58), with f given as an
    `order` of the reference shaft speed or a `frequency` in Hz (harmonic balance: the second
    base frequency of a quasi-periodic balance, docs/gears.md); ``start``: time [s] before
    which it is still (time integration only).
    """

    gears: tuple[str, str]
    stiffness: float
    damping: float = 0.0
    motion: Mapping | None = None


@dataclasses.dataclass(frozen=True)
class Torque:
    """An external torque on a gear: ``mean + amplitude*sin(2 pi f t + phase)`` (f an `order`
    of the reference speed, or a `frequency` in Hz: for harmonic balance the second base
    frequency of a quasi-periodic balance), the oscillation zero
    before `start` (time integration only; harmonic balance takes the state after it), plus a
    ramp ``slope*(t - start)`` after `start` (time integration only)."""

    gear: str
    mean: float = 0.0
    amplitude: float = 0.0
    order: Fraction | None = None
    frequency: float | None = None
    phase: float = 0.0      # deg
    start: float = 0.0
    slope: float = 0.0      # N m/s: a ramp slope*(t - start) after `start` (time integration)


@dataclasses.dataclass(frozen=True)
class Train:
    name: str
    gears: Mapping[str, Gear]
    meshes: tuple[Mesh, ...]
    links: tuple[Link, ...] = ()
    torques: tuple[Torque, ...] = ()
    model: str = "torsional"
    dimensionless: bool = True
    harmonics: int = 30
    #: harmonics of an excitation given in Hz (its frequency unrelated to the speed): the
    #: balance is then quasi-periodic, |k2| <= harmonics2 of that frequency (anm.torus)
    harmonics2: int = 5
    fundamental: str = "shaft"
    smoothing: float = 0.02
    alpha: float = 0.0                 # Rayleigh mass-proportional damping [1/s]
    beta: float = 0.0                  # Rayleigh stiffness-proportional mesh damping [s]
    speed_gear: str = ""
    rpm: tuple[float, float] = (1000.0, 3000.0)
    continuation: Mapping | None = None
    description: str = ""
    # where it was read from: not part of what the train is (two trains with the same gears,
    # meshes, links, loads and settings are equal wherever they came from)
    source: str | None = dataclasses.field(default=None, compare=False)
    text: str | None = dataclasses.field(default=None, compare=False, repr=False)
    lines: Mapping[str, int] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    # ---- kinematics ----------------------------------------------------------------------
    def speed_ratios(self) -> dict[str, Fraction]:
        """Nominal angular speed of each gear over the reference gear's (signed: meshing
        external gears counter-rotate; gears on one shaft turn together)."""
        ratio = {self.speed_gear: Fraction(1)}
        stack = [self.speed_gear]
        while stack:
            g = stack.pop()
            for m in self.meshes:
                if g in m.gears:
                    o = m.gears[1] if m.gears[0] == g else m.gears[0]
                    r = -ratio[g] * Fraction(self.gears[g].teeth, self.gears[o].teeth)
                    if o not in ratio:
                        ratio[o] = r
                        stack.append(o)
            for ln in self.links:
                if g in ln.gears and GROUND not in ln.gears:
                    o = ln.gears[1] if ln.gears[0] == g else ln.gears[0]
                    if o not in ratio:
                        ratio[o] = ratio[g]
                        stack.append(o)
        return ratio

    def mesh_order(self, mesh: Mesh) -> Fraction:
        """Mesh frequency over the reference shaft speed (z_i |Omega_i / Omega_ref|)."""
        g = mesh.gears[0]
        return abs(self.speed_ratios()[g]) * self.gears[g].teeth


# --------------------------------------------------------------------------------------------
# mesh stiffness


def contact_ratio(g1: Gear, g2: Gear) -> float:
    """Transverse contact ratio of two standard external spur gears (addendum = module)."""
    m = g1.module or g2.module
    if not m:
        raise InputError("the contact ratio needs the module of the gears")
    a = m * (g1.teeth + g2.teeth) / 2
    alpha = math.radians(g1.pressure_angle)
    ra1, ra2 = m * g1.teeth / 2 + m, m * g2.teeth / 2 + m
    rb1, rb2 = g1.base_radius, g2.base_radius
    if rb1 >= ra1 or rb2 >= ra2:
        raise InputError(f"gears {g1.name}/{g2.name}: a base radius exceeds the tip radius "
                         "(addendum = module): check `base_radius`, or give the contact ratio")
    length = math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - a * math.sin(alpha)
    return length / (math.pi * m * math.cos(alpha))


def iso6336_stiffness(g1: Gear, g2: Gear, face_width: float, c_m: float = 0.8) -> dict:
    """Single-pair and mean mesh stiffness of ISO 6336-1 (method B) for standard solid spur
    gears (profile shifts 0, helix 0): 1/q' = 0.04723 + 0.15551/z1 + 0.25791/z2 (mm um/N),
    c' = C_M/q' (C_M = 0.8, C_R = C_B = 1), c_gamma = c'(0.75 eps + 0.25); stiffness = c b."""
    q = 0.04723 + 0.15551 / g1.teeth + 0.25791 / g2.teeth
    c_single = c_m / q                                  # N/(mm um) = 1e9 N/m per m of width
    eps = contact_ratio(g1, g2)
    c_mean = c_single * (0.75 * eps + 0.25)
    return {"single": c_single * 1e9 * face_width, "mean": c_mean * 1e9 * face_width,
            "contact_ratio": eps}


def square_wave(k_min: float, k_max: float, eps: float, terms: int) -> tuple:
    """Fourier series of the single/double contact stiffness wave: k_max over the fraction
    eps - 1 of the mesh cycle (centred on phase 0), k_min elsewhere. (mean, cos/mean, sin)."""
    d = eps - 1.0
    if not 0.0 <= d <= 1.0:
        raise InputError(f"contact ratio {eps:.3f} is outside [1, 2]: give the stiffness as a "
                         "Fourier series or a table instead")
    mean = k_min + (k_max - k_min) * d
    cos = tuple(2 * (k_max - k_min) * math.sin(j * math.pi * d) / (j * math.pi) / mean
                for j in range(1, terms + 1))
    return mean, cos, (0.0,) * terms


def table_series(values, terms: int) -> tuple:
    """Fourier series (mean, cos/mean, sin/mean) of equally spaced samples over one period."""
    v = np.asarray(values, dtype=float)
    Y = np.fft.rfft(v) / len(v)
    terms = min(terms, (len(v) - 1) // 2)
    mean = float(Y[0].real)
    cos = tuple(float(2 * Y[j].real / mean) for j in range(1, terms + 1))
    sin = tuple(float(-2 * Y[j].imag / mean) for j in range(1, terms + 1))
    return mean, cos, sin


# --------------------------------------------------------------------------------------------
# reading a description

TRAIN_KEYS = ("name", "description", "model", "dimensionless", "harmonics", "harmonics2",
              "fundamental",
              "smoothing", "damping", "speed", "gears", "meshes", "links", "torques",
              "continuation")
GEAR_KEYS = ("mass", "inertia", "teeth", "module", "pressure_angle", "base_radius", "bearing")
MESH_KEYS = ("name", "gears", "stiffness", "phase", "backlash", "damping", "line_of_action",
             "drive_side", "squeeze", "load_table")
LINK_KEYS = ("gears", "stiffness", "damping", "motion")
TORQUE_KEYS = ("mean", "amplitude", "order", "frequency", "phase", "start", "slope")


class _Reader:
    def __init__(self, source, lines):
        self.source, self.lines = source, lines or {}

    def error(self, msg, key=None) -> InputError:
        return System._error_static(msg, key, self.source, self.lines)

    def mapping(self, d, key, allowed):
        if not isinstance(d, Mapping):
            raise self.error(f"`{key}` must be a mapping", key)
        for k in d:
            if k not in allowed:
                raise self.error(f"unknown key {k!r} in `{key}`{suggest(str(k), allowed)}; "
                                 f"allowed: {', '.join(allowed)}", f"{key}.{k}")
        return d

    def number(self, d, k, key, default=None, positive=False, nonneg=False, required=False):
        if k not in d or d[k] is None:
            if required:
                raise self.error(f"`{key}` needs `{k}`", key)
            return default
        v = d[k]
        if not finite(v):
            raise self.error(f"`{key}.{k}` must be a finite number, got {v!r}", f"{key}.{k}")
        v = float(v)
        if positive and v <= 0:
            raise self.error(f"`{key}.{k}` must be positive, got {v:g}", f"{key}.{k}")
        if nonneg and v < 0:
            raise self.error(f"`{key}.{k}` must not be negative, got {v:g}", f"{key}.{k}")
        return v


def load_train(path: str | Path) -> Train:
    """Read a :class:`Train` from a YAML file."""
    data, lines, text = read_yaml(path, "train")
    return train_from_dict(data, source=str(path), text=text, lines=lines)


def train_from_dict(data: Mapping[str, Any], *, source: str | None = None, text: str | None = None,
                    lines: Mapping[str, int] | None = None) -> Train:
    """Build and validate a :class:`Train` from a mapping with the YAML keys."""
    r = _Reader(source, lines)
    if not isinstance(data, Mapping):
        raise r.error("a train description is a mapping with gears, meshes, ...")
    r.mapping(data, "train", TRAIN_KEYS)
    for k in ("name", "gears", "meshes"):
        if k not in data:
            raise r.error(f"missing required key `{k}`")
    gears = _gears(r, data["gears"])
    level = data.get("model", "torsional")
    if level not in LEVELS:
        raise r.error(f"`model` must be one of {', '.join(LEVELS)}, got {level!r}"
                      f"{suggest(str(level), LEVELS)}", "model")
    if not isinstance(data["meshes"], list) or not data["meshes"]:
        raise r.error("`meshes` must be a non-empty list of meshes", "meshes")
    meshes = tuple(_mesh(r, m, i, gears) for i, m in enumerate(data["meshes"]))
    names = [m.name for m in meshes]
    if len(set(names)) != len(names):
        raise r.error(f"two meshes share a name: {names}", "meshes")
    links = tuple(_link(r, ln, i, gears) for i, ln in enumerate(data.get("links") or []))
    torques = _torques(r, data.get("torques") or {}, gears)
    damping = r.mapping(data.get("damping") or {}, "damping", ("alpha", "beta"))
    speed = r.mapping(data.get("speed") or {}, "speed", ("gear", "rpm"))
    speed_gear = speed.get("gear", next(iter(gears)))
    if speed_gear not in gears:
        raise r.error(f"`speed.gear` names {speed_gear!r}, which is not a gear "
                      f"({', '.join(gears)}){suggest(str(speed_gear), gears)}", "speed.gear")
    rpm = speed.get("rpm", [1000, 3000])
    if not (isinstance(rpm, list) and len(rpm) == 2 and all(finite(v) and v > 0 for v in rpm)):
        raise r.error("`speed.rpm` must be [start, end], two positive speeds in rpm", "speed.rpm")
    for k, kind in (("harmonics", int), ("harmonics2", int), ("dimensionless", bool),
                    ("smoothing", float)):
        if k in data and not (isinstance(data[k], kind) or (kind is float and finite(data[k]))):
            raise r.error(f"`{k}` must be {'an integer' if kind is int else kind.__name__}", k)
    for k in ("harmonics", "harmonics2"):
        if k in data and (isinstance(data[k], bool) or data[k] < 1):
            raise r.error(f"`{k}` must be a positive integer", k)
    if data.get("continuation") is not None and not isinstance(data["continuation"], Mapping):
        raise r.error("`continuation` must map continuation settings to values, e.g. "
                      "{max_steps: 800}", "continuation")
    fundamental = data.get("fundamental", "shaft")
    if fundamental not in ("shaft", "mesh"):
        raise r.error("`fundamental` must be `shaft` (harmonics of the reference shaft speed) "
                      "or `mesh` (of the mesh frequency)", "fundamental")
    smoothing = float(data.get("smoothing", 0.02))
    if not 0 < smoothing < 1:
        raise r.error("`smoothing` (eta of eq. 25, relative to half the backlash) must be in "
                      "(0, 1), e.g. 0.02", "smoothing")
    train = Train(name=str(data["name"]), gears=gears, meshes=meshes, links=links,
                  torques=torques, model=level, dimensionless=data.get("dimensionless", True),
                  harmonics=data.get("harmonics", 30), harmonics2=data.get("harmonics2", 5),
                  fundamental=fundamental,
                  smoothing=smoothing,
                  alpha=r.number(damping, "alpha", "damping", 0.0, nonneg=True),
                  beta=r.number(damping, "beta", "damping", 0.0, nonneg=True),
                  speed_gear=speed_gear, rpm=(float(rpm[0]), float(rpm[1])),
                  continuation=data.get("continuation"),
                  description=str(data.get("description") or ""), source=source, text=text,
                  lines=dict(lines or {}))
    _check_topology(r, train)
    return train


def _gears(r: _Reader, d) -> dict[str, Gear]:
    if not isinstance(d, Mapping) or not d:
        raise r.error("`gears` must map gear names to their data", "gears")
    out = {}
    for name, g in d.items():
        key = f"gears.{name}"
        if not (isinstance(name, str) and name.isidentifier()) or name == GROUND:
            raise r.error(f"gear name {name!r} must be an identifier other than {GROUND!r}", key)
        r.mapping(g, key, GEAR_KEYS)
        teeth = g.get("teeth")
        if not (isinstance(teeth, int) and not isinstance(teeth, bool) and teeth >= 5):
            raise r.error(f"gear {name!r}: `teeth` must be an integer >= 5", f"{key}.teeth")
        module = r.number(g, "module", key, positive=True)
        alpha = r.number(g, "pressure_angle", key, 20.0, positive=True)
        rb = r.number(g, "base_radius", key, positive=True)
        if rb is None:
            if module is None:
                raise r.error(f"gear {name!r}: give `base_radius` or `module` (with `teeth` and "
                              "`pressure_angle`)", key)
            rb = teeth * module * math.cos(math.radians(alpha)) / 2
        b = g.get("bearing") or {}
        r.mapping(b, f"{key}.bearing", ("stiffness", "damping", "table"))
        table = None
        if "table" in b:
            t = r.mapping(b["table"], f"{key}.bearing.table", ("displacement", "stiffness"))
            table = _table1d(r, t, f"{key}.bearing.table")
        out[name] = Gear(name=name, inertia=r.number(g, "inertia", key, positive=True,
                                                     required=True),
                         mass=r.number(g, "mass", key, positive=True, required=True),
                         teeth=teeth, base_radius=rb, module=module, pressure_angle=alpha,
                         bearing_stiffness=r.number(b, "stiffness", f"{key}.bearing",
                                                    positive=True),
                         bearing_damping=r.number(b, "damping", f"{key}.bearing", 0.0,
                                                  nonneg=True),
                         bearing_table=table)
    return out


def _table1d(r, t, key):
    x = t.get("displacement")
    k = t.get("stiffness")
    if not (isinstance(x, list) and isinstance(k, list) and len(x) == len(k) >= 2
            and all(finite(v) for v in x + k)):
        raise r.error("a bearing table needs lists `displacement` and `stiffness` of equal "
                      "length (>= 2)", key)
    if np.any(np.diff(x) <= 0) or min(k) <= 0:
        raise r.error("bearing table: displacements must increase and stiffnesses be positive",
                      key)
    return (tuple(float(v) for v in x), tuple(float(v) for v in k))


def _gear_ref(r, name, gears, key, allow_ground=False):
    if allow_ground and name == GROUND:
        return name
    if name not in gears:
        extra = f" or {GROUND!r}" if allow_ground else ""
        raise r.error(f"{key} names {name!r}, which is not a gear ({', '.join(gears)}{extra})"
                      f"{suggest(str(name), list(gears))}", key)
    return name


def _mesh(r: _Reader, m, i, gears) -> Mesh:
    key = f"meshes[{i}]"
    r.mapping(m, key, MESH_KEYS)
    pair = m.get("gears")
    if not (isinstance(pair, list) and len(pair) == 2):
        raise r.error(f"{key}: `gears` must list the two gears of the mesh, driving side first",
                      key)
    pair = tuple(_gear_ref(r, g, gears, f"{key}.gears") for g in pair)
    if pair[0] == pair[1]:
        raise r.error(f"{key}: a gear cannot mesh with itself", key)
    name = m.get("name", f"{pair[0]}_{pair[1]}")
    if not (isinstance(name, str) and name.isidentifier()):
        raise r.error(f"{key}: `name` must be an identifier", key)
    g1, g2 = gears[pair[0]], gears[pair[1]]
    if abs(g1.base_radius * g2.teeth - g2.base_radius * g1.teeth) > \
            1e-6 * g1.base_radius * g2.teeth:
        raise r.error(f"{key}: {pair[0]} and {pair[1]} cannot mesh: their base pitches differ "
                      f"(R/z = {g1.base_radius / g1.teeth:.6g} m and "
                      f"{g2.base_radius / g2.teeth:.6g} m); give both the same module and "
                      "pressure angle, or consistent base radii", key)
    s = r.mapping(m.get("stiffness") or {}, f"{key}.stiffness",
                  ("fourier", "table", "min", "max", "contact_ratio", "iso6336", "terms"))
    terms = s.get("terms", 8)
    if not (isinstance(terms, int) and 0 <= terms <= 200):
        raise r.error(f"{key}.stiffness.terms must be an integer in [0, 200]", key)
    kinds = [k for k in ("fourier", "table", "iso6336", "max") if k in s]
    if len(kinds) != 1:
        raise r.error(f"{key}: give the mesh stiffness one way: `fourier: {{mean, cos, sin}}`, "
                      "`table` over one mesh period, `min`/`max` (single/double contact) or "
                      "`iso6336: {face_width}`", f"{key}.stiffness")
    kind = kinds[0]
    if kind == "fourier":
        f = r.mapping(s["fourier"], f"{key}.stiffness.fourier", ("mean", "cos", "sin"))
        mean = r.number(f, "mean", f"{key}.stiffness.fourier", positive=True, required=True)
        cs = []
        for k in ("cos", "sin"):
            v = f.get(k, [])
            if not (isinstance(v, list) and all(finite(x) for x in v)):
                raise r.error(f"{key}.stiffness.fourier.{k} must be a list of amplitudes [N/m]",
                              f"{key}.stiffness.fourier")
            cs.append([float(x) / mean for x in v])
        n = max(len(cs[0]), len(cs[1]))
        cos = tuple(cs[0] + [0.0] * (n - len(cs[0])))
        sin = tuple(cs[1] + [0.0] * (n - len(cs[1])))
        source = "Fourier series as given"
    elif kind == "table":
        mean, cos, sin = _mesh_table(r, s["table"], g1, terms, f"{key}.stiffness.table")
        source = f"table over one mesh period, {terms}-term Fourier series"
    elif kind == "max":
        k_max = r.number(s, "max", f"{key}.stiffness", positive=True, required=True)
        k_min = r.number(s, "min", f"{key}.stiffness", positive=True, required=True)
        if k_min > k_max:
            raise r.error(f"{key}: stiffness `min` exceeds `max`", f"{key}.stiffness")
        eps = r.number(s, "contact_ratio", f"{key}.stiffness") or contact_ratio(g1, g2)
        mean, cos, sin = square_wave(k_min, k_max, eps, terms)
        source = (f"single/double contact wave ({k_min:.4g}/{k_max:.4g} N/m, contact ratio "
                  f"{eps:.4f}), {terms} terms")
    else:
        iso = r.mapping(s["iso6336"], f"{key}.stiffness.iso6336", ("face_width", "C_M"))
        b = r.number(iso, "face_width", f"{key}.stiffness.iso6336", positive=True, required=True)
        est = iso6336_stiffness(g1, g2, b, r.number(iso, "C_M", f"{key}.stiffness.iso6336", 0.8,
                                                   positive=True))
        eps = est["contact_ratio"]
        k_s = est["single"]
        k_d = (est["mean"] - k_s * (2 - eps)) / (eps - 1)
        mean, cos, sin = square_wave(k_s, k_d, eps, terms)
        source = (f"ISO 6336-1 method B, face width {b * 1e3:g} mm: single pair {k_s:.4g} N/m, "
                  f"mean {est['mean']:.4g} N/m, contact ratio {eps:.4f}; single/double contact "
                  f"wave, {terms} terms")
    if "backlash" not in m:
        raise r.error(f"{key}: give the `backlash` [m] (total clearance x_b)", key)
    backlash = r.number(m, "backlash", key, positive=True)
    loa = r.mapping(m.get("line_of_action") or {}, f"{key}.line_of_action", ("drive", "back"))
    side = m.get("drive_side", "front")
    if side not in ("front", "back"):
        raise r.error(f"{key}: `drive_side` must be `front` or `back`", f"{key}.drive_side")
    squeeze = None
    if m.get("squeeze") is not None:
        sq = r.mapping(m["squeeze"], f"{key}.squeeze", ("viscosity", "thickness", "radius"))
        squeeze = {k: r.number(sq, k, f"{key}.squeeze", positive=True, required=True)
                   for k in ("viscosity", "thickness", "radius")}
    load = None
    if m.get("load_table") is not None:
        load = _load_table(r, m["load_table"], g1, f"{key}.load_table")
    return Mesh(name=name, gears=pair, mean=mean, cos=cos, sin=sin, backlash=backlash,
                phase=r.number(m, "phase", key, 0.0),
                damping=r.number(m, "damping", key, 0.0, nonneg=True),
                drive=r.number(loa, "drive", f"{key}.line_of_action", g1.pressure_angle),
                back=r.number(loa, "back", f"{key}.line_of_action", g1.pressure_angle),
                drive_side=side, squeeze=squeeze, load_table=load, stiffness_source=source)


def _period_error(r, key, span, g):
    return r.error(f"the table spans {span:g} deg of {g.name}'s rotation, but one mesh period "
                   f"is 360/{g.teeth} = {360 / g.teeth:g} deg: give angles from 0 to less than "
                   "one mesh period (or up to it, repeating the first value)", key)


def _mesh_table(r, t, g1: Gear, terms, key):
    if isinstance(t, list):
        values, angles = t, None
    else:
        r.mapping(t, key, ("angle", "stiffness"))
        values, angles = t.get("stiffness"), t.get("angle")
    if not (isinstance(values, list) and len(values) >= 3 and all(finite(v) and v > 0
                                                                    for v in values)):
        raise r.error("a mesh stiffness table needs at least 3 positive values [N/m]", key)
    values = np.asarray(values, dtype=float)
    if angles is not None:
        period = 360.0 / g1.teeth
        if not (isinstance(angles, list) and len(angles) == len(values)
                and all(finite(a) for a in angles)) or np.any(np.diff(angles) <= 0):
            raise r.error("mesh table: `angle` must be increasing angles [deg] of the driving "
                          "gear, as many as stiffness values", key)
        angles = np.asarray(angles, dtype=float)
        if abs(angles[0]) > 1e-9 * period or angles[-1] > period * (1 + 1e-9):
            raise _period_error(r, key, angles[-1] - angles[0], g1)
        if abs(angles[-1] - period) <= 1e-9 * period:
            if abs(values[-1] - values[0]) > 1e-6 * values[0]:
                raise r.error("mesh table: the value at one full mesh period must repeat the "
                              "first (the stiffness is periodic)", key)
            angles, values = angles[:-1], values[:-1]
        elif angles[-1] < 0.5 * period:
            raise _period_error(r, key, angles[-1] - angles[0], g1)
        grid = np.arange(4096) * period / 4096
        values = np.interp(grid, angles, values, period=period)
    return table_series(values, terms)


def _load_table(r, t, g1, key):
    r.mapping(t, key, ("transmission_error", "angle", "stiffness"))
    te, ang, k = t.get("transmission_error"), t.get("angle"), t.get("stiffness")
    ok = (isinstance(te, list) and isinstance(ang, list) and isinstance(k, list)
          and len(k) == len(te) and all(isinstance(row, list) and len(row) == len(ang)
                                        for row in k))
    if not ok:
        raise r.error("a load table needs `transmission_error` [m] (n values), `angle` [deg] "
                      "(m values over one mesh period) and `stiffness` [N/m] (n rows of m)", key)
    flat = te + ang + [v for row in k for v in row]
    if not all(finite(v) for v in flat) or min(v for row in k for v in row) <= 0 \
            or np.any(np.diff(te) <= 0) or np.any(np.diff(ang) <= 0) or len(te) < 2:
        raise r.error("load table: values must be numbers, `transmission_error` (>= 2 values, "
                      "the compression of the loaded flank) and `angle` increasing, stiffness "
                      "positive", key)
    period = 360.0 / g1.teeth
    if abs(ang[0]) > 1e-9 or ang[-1] >= period * (1 + 1e-9):
        raise _period_error(r, key, ang[-1] - ang[0], g1)
    return {"te": tuple(map(float, te)), "angle": tuple(map(float, ang)),
            "stiffness": tuple(tuple(map(float, row)) for row in k)}


def _link(r, ln, i, gears) -> Link:
    key = f"links[{i}]"
    r.mapping(ln, key, LINK_KEYS)
    pair = ln.get("gears")
    if not (isinstance(pair, list) and len(pair) == 2):
        raise r.error(f"{key}: `gears` must list two gears, or a gear and {GROUND!r}", key)
    pair = tuple(_gear_ref(r, g, gears, f"{key}.gears", allow_ground=True) for g in pair)
    if pair[0] == pair[1]:
        raise r.error(f"{key}: a link joins two different gears", key)
    if GROUND == pair[0]:
        pair = (pair[1], pair[0])
    motion = None
    if ln.get("motion") is not None:
        if pair[1] != GROUND:
            raise r.error(f"{key}: only a link to the {GROUND} can have a `motion`", key)
        mo = r.mapping(ln["motion"], f"{key}.motion",
                       ("acceleration", "order", "frequency", "start"))
        motion = {"acceleration": r.number(mo, "acceleration", f"{key}.motion", required=True),
                  "order": _order(r, mo, f"{key}.motion"),
                  "frequency": r.number(mo, "frequency", f"{key}.motion", positive=True),
                  "start": r.number(mo, "start", f"{key}.motion", 0.0, nonneg=True)}
        if (motion["order"] is None) == (motion["frequency"] is None):
            raise r.error(f"{key}.motion: give either `order` (of the reference speed) or "
                          "`frequency` [Hz]", f"{key}.motion")
    return Link(gears=pair, stiffness=r.number(ln, "stiffness", key, positive=True,
                                               required=True),
                damping=r.number(ln, "damping", key, 0.0, nonneg=True), motion=motion)


def _order(r, d, key):
    if d.get("order") is None:
        return None
    v = d["order"]
    try:
        f = Fraction(str(v)) if not isinstance(v, float) else Fraction(v).limit_denominator(1000)
    except (ValueError, ZeroDivisionError):
        raise r.error(f"`{key}.order` must be a positive number or a fraction like '3/2'",
                      f"{key}.order") from None
    if f <= 0:
        raise r.error(f"`{key}.order` must be positive", f"{key}.order")
    return f


def _torques(r, d, gears) -> tuple[Torque, ...]:
    if not isinstance(d, Mapping):
        raise r.error("`torques` must map gear names to torques", "torques")
    out = []
    for g, t in d.items():
        key = f"torques.{g}"
        _gear_ref(r, g, gears, key)
        if finite(t):
            t = {"mean": t}
        r.mapping(t, key, TORQUE_KEYS)
        tq = Torque(gear=g, mean=r.number(t, "mean", key, 0.0),
                    amplitude=r.number(t, "amplitude", key, 0.0), order=_order(r, t, key),
                    frequency=r.number(t, "frequency", key, positive=True),
                    phase=r.number(t, "phase", key, 0.0),
                    start=r.number(t, "start", key, 0.0, nonneg=True),
                    slope=r.number(t, "slope", key, 0.0))
        if tq.amplitude and (tq.order is None) == (tq.frequency is None):
            raise r.error(f"{key}: an oscillating torque needs either `order` (of the reference "
                          "speed) or `frequency` [Hz]", key)
        out.append(tq)
    return tuple(out)


def _check_topology(r, train: Train):
    """Every gear reachable from every other through meshes and shafts (one train)."""
    names = list(train.gears)
    adj = {g: set() for g in names}
    for m in train.meshes:
        adj[m.gears[0]].add(m.gears[1])
        adj[m.gears[1]].add(m.gears[0])
    for ln in train.links:
        if GROUND not in ln.gears:
            adj[ln.gears[0]].add(ln.gears[1])
            adj[ln.gears[1]].add(ln.gears[0])
    seen, stack = {names[0]}, [names[0]]
    while stack:
        for o in adj[stack.pop()]:
            if o not in seen:
                seen.add(o)
                stack.append(o)
    if len(seen) != len(names):
        rest = [g for g in names if g not in seen]
        raise r.error(f"the train is disconnected: {', '.join(rest)} neither mesh nor share a "
                      f"shaft with {', '.join(sorted(seen))}; add the missing mesh or link",
                      "meshes")
    ratios = train.speed_ratios()
    for m in train.meshes:   # a loop of meshes must be kinematically consistent
        a, b = m.gears
        expect = -ratios[a] * Fraction(train.gears[a].teeth, train.gears[b].teeth)
        if ratios[b] != expect:
            raise r.error(f"mesh {m.name}: the gear ratios around a loop of meshes do not close "
                          "(the train would lock)", "meshes")
    for ln in train.links:
        if GROUND not in ln.gears and ratios[ln.gears[0]] != ratios[ln.gears[1]]:
            raise r.error(f"the shaft {ln.gears[0]}-{ln.gears[1]} joins gears that turn at "
                          "different speeds through the meshes: the loop would lock", "links")
