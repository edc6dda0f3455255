"""Swashplate axial piston pump (thesis appendix A): lumped pressure dynamics of the chambers and
the delivery line, for harmonic balance + ANM in speed and for RK4.

Model (docs/pump.md).  Chamber k of N, at angle phi_k = phi - 2 pi k / N (0 = bottom dead
centre), volume V(phi) = V_tdc + A_p s/2 (1 + cos phi), eq. 86::

    V/K p_k' = Q_s,k - Q_d,k - Q_L,k - V'

with the suction and delivery flows of eq. 88 through the valve-plate areas A_s(phi), A_d(phi)
and the laminar leakages of eq. 87, Q_L = (G_SK + G_SB + G_SG)(p - p_case).  The delivery line
is a gallery volume, a hose in lumped segments (inertance, laminar resistance, compliance with
an effective bulk modulus, Kelvin-Voigt wall damping) and a valve block, closed by an outlet orifice whose area follows the
speed (the servo valve that holds the mean pressure).

The orifice law (eq. 88 with its laminar transition) is written implicitly,
``Q sqrt(Q^2 + q_t^2) = (alpha_d A)^2 (2/rho) dp``: turbulent, Q = alpha_d A sqrt(2|dp|/rho)
sign(dp), for |Q| >> q_t, laminar (Q proportional to dp) below the transition flow q_t.  In this
form it is quadratic with one auxiliary, w = sqrt(Q^2 + q_t^2), smooth because Q is (the
explicit form dp/(dp^2 + dpt^2)^(1/4) needs the root of the pressure difference, which swings
between 0 and the full delivery pressure and is not).  Two valve plates:

* exact: the piecewise-linear areas of the file;
* smoothed: the areas convolved with a narrow Gaussian and squared (non-negative, a finite
  Fourier series), which harmonic balance needs.

Harmonic balance solves one chamber: the others are the same signal delayed by T/N, and the
gallery receives ``cyclic_sum(Q_d, N)`` (see :mod:`anm.quadratic`).  RK4 integrates all N
chambers (:meth:`PumpModel.ode`), so the reduction itself is checked.

Units inside the models: pressure bar, time ms, volume cm^3, flow cm^3/ms (= L/s), area mm^2;
``omega`` is the shaft speed in rad/ms (:meth:`PumpModel.omega` converts rpm).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from . import jaxconfig  # noqa: F401  (float64, the compilation cache)
from .branch import synthesize
from .errors import ConvergenceError, InputError
from .system import System


BAR = 1e5          # Pa per model pressure unit
MS = 1e-3          # s per model time unit
CM3 = 1e-6         # m^3 per model volume unit
FLOW = CM3 / MS    # m^3/s per model flow unit (1 L/s)


@dataclasses.dataclass(frozen=True)
class Pump:
    """A pump description in SI units (read by :func:`load`)."""

    name: str
    pistons: int
    displacement: float            # m^3/rev
    piston_diameter: float
    pitch_radius: float
    dead_volume: float
    density: float
    bulk_modulus: float
    viscosity: float               # kinematic, m^2/s
    discharge: float
    transition_flow: float         # m^3/s, q_t
    delivery: np.ndarray           # (k, 2): angle [deg], area [mm^2]
    suction: np.ndarray
    smoothing_width: float         # deg, standard deviation of the Gaussian smoothing
    suction_pressure: float
    case_pressure: float
    tank_pressure: float
    leakage: Mapping[str, float]   # conductance [m^3/(s Pa)] of each path, per chamber
    gallery_volume: float
    hose_length: float
    hose_diameter: float
    hose_segments: int
    hose_bulk_modulus: float
    wall_damping: float            # s, Kelvin-Voigt time of the hose wall
    block_volume: float
    reference_rpm: float
    description: str = ""
    source: str | None = None
    text: str = ""

    @property
    def piston_area(self) -> float:
        return math.pi * self.piston_diameter ** 2 / 4

    @property
    def stroke(self) -> float:
        return self.displacement / (self.pistons * self.piston_area)

    @property
    def swash_angle(self) -> float:
        """Swashplate angle [deg] giving the displacement on the pitch radius."""
        return math.degrees(math.atan(self.stroke / (2 * self.pitch_radius)))

    @property
    def smoothing_harmonics(self) -> int:
        """Harmonics of the smoothed areas: where exp(-(K sigma)^2/2) falls below 1e-6."""
        return int(math.ceil(math.sqrt(2 * math.log(1e6)) / math.radians(self.smoothing_width)))

    @property
    def leakage_conductance(self) -> float:
        """Total laminar leakage conductance of one chamber [m^3/(s Pa)] (eq. 87)."""
        return float(sum(self.leakage.values()))

    def volume(self, phi):
        """Chamber volume [m^3] at angle phi [rad] (0 = bottom dead centre)."""
        return self.dead_volume + self.piston_area * self.stroke / 2 * (1 + np.cos(phi))

    def area(self, port: str, phi, smoothed: bool = False):
        """Valve-plate opening [mm^2] of `port` ("delivery"/"suction") at angle phi [rad]
        (smoothed: the root of the smoothed A^2)."""
        phi = np.asarray(phi, dtype=float)
        if smoothed:
            return np.sqrt(np.maximum(self.area2(port, phi, True), 0.0))
        tab = getattr(self, port)
        return np.interp(np.degrees(phi) % 360.0, tab[:, 0], tab[:, 1], period=360.0)

    def area2(self, port: str, phi, smoothed: bool = False):
        """A^2 [mm^4] of `port` at phi: the exact square, or its Gaussian-smoothed series."""
        if not smoothed:
            return self.area(port, phi) ** 2
        a0, a, b = self.area2_series(port)
        X = np.empty(2 * len(a) + 1)
        X[0], X[1::2], X[2::2] = a0, a, b
        return synthesize(X, phi)

    def area2_series(self, port: str, samples: int = 1 << 16):
        """(a0, a_k, b_k), k = 1..2K, of the square of the smoothed area: the piecewise-linear
        area convolved with a Gaussian of standard deviation `smoothing_width` (its FFT on
        2^16 samples times exp(-(k sigma)^2/2), K = :attr:`smoothing_harmonics`), squared
        exactly (a series of 2K harmonics).  The area stays non-negative and closes fast
        where the port closes."""
        phi = 2 * np.pi * np.arange(samples) / samples
        F = np.fft.rfft(self.area(port, phi)) / samples
        K = self.smoothing_harmonics
        k = np.arange(K + 1)
        F = F[:K + 1] * np.exp(-(k * math.radians(self.smoothing_width)) ** 2 / 2)
        n = 8 * K
        a = np.fft.irfft(F * n, n)            # the smoothed area on n points
        G = np.fft.rfft(a * a) / n
        k = np.arange(1, 2 * K + 1)
        return G[0].real, 2 * G[k].real, -2 * G[k].imag

# --------------------------------------------------------------------------------------------
# reading


def load(path) -> Pump:
    """Read a pump file (``systems/pump/*.yaml``); errors name the file, line and key."""
    from .system import read_yaml

    data, lines, text = read_yaml(path, "pump")
    return from_dict(data, source=str(path), text=text, lines=lines)


def from_text(text: str, source: str = "<string>") -> Pump:
    from .system import load_yaml

    data, lines = load_yaml(text, source)
    return from_dict(data, source=source, text=text, lines=lines)


_KEYS = {
    "": {"name", "description", "pistons", "displacement_cm3", "piston_diameter",
         "pitch_radius", "dead_volume", "fluid", "orifice", "valve_plate", "suction_pressure",
         "case_pressure", "tank_pressure", "leakage", "line", "outlet"},
    "fluid": {"density", "bulk_modulus", "viscosity"},
    "orifice": {"discharge", "transition_flow"},
    "valve_plate": {"delivery", "suction", "smoothing_width"},
    "leakage": {"valve_plate", "cylinder_block", "piston_slipper"},
    "line": {"gallery_volume", "hose", "block_volume"},
    "line.hose": {"length", "diameter", "segments", "bulk_modulus", "wall_damping"},
    "outlet": {"reference_speed_rpm"},
}


def from_dict(data: Mapping, source: str | None = None, text: str = "",
              lines: Mapping[str, int] | None = None) -> Pump:
    """A :class:`Pump` from a mapping laid out as ``systems/pump/axial_piston_9.yaml``
    (`lines`: the line of each key path, for messages)."""
    import difflib

    lines = dict(lines or {})
    if not isinstance(data, Mapping):
        raise InputError("a pump file is a mapping of keys (pistons, fluid, valve_plate, ...)",
                         source=source)

    def err(msg, key=None):
        return System._error_static(msg, key, source, lines)

    def section(key):
        d = data if not key else _get(data, key)
        if not isinstance(d, Mapping):
            raise err(f"`{key}` must be a mapping", key)
        unknown = set(d) - _KEYS[key]
        for u in sorted(unknown):
            close = difflib.get_close_matches(u, _KEYS[key], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            full = f"{key}.{u}" if key else u
            raise err(f"unknown key {u!r}{hint}; allowed here: {', '.join(sorted(_KEYS[key]))}",
                      full)
        return d

    def num(key, positive=True, integer=False):
        try:
            v = _get(data, key)
        except KeyError:
            raise err(f"missing `{key}`", key.rpartition(".")[0] or None) from None
        if isinstance(v, str):        # YAML 1.1 reads 1.6e9 (no sign, no dot) as a string
            try:
                v = float(v)
            except ValueError:
                pass
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise err(f"`{key}` must be a number, got {v!r}", key)
        if integer and v != int(v):
            raise err(f"`{key}` must be an integer, got {v!r}", key)
        if positive and v <= 0:
            raise err(f"`{key}` must be positive, got {v!r}", key)
        return int(v) if integer else float(v)

    for k in _KEYS:
        section(k)
    mu = num("fluid.density") * num("fluid.viscosity")

    def gap(key, annular_diameter=None):
        h, L = num(f"{key}.gap"), num(f"{key}.length")
        w = math.pi * annular_diameter if annular_diameter else num(f"{key}.width")
        return w * h ** 3 / (12 * mu * L)

    leakage = {
        "valve_plate": gap("leakage.valve_plate"),
        "cylinder_block": gap("leakage.cylinder_block"),
        "piston_slipper": gap("leakage.piston_slipper.piston",
                              annular_diameter=num("piston_diameter"))
        + math.pi * num("leakage.piston_slipper.slipper.gap") ** 3 / (6 * mu * math.log(
            num("leakage.piston_slipper.slipper.outer_radius")
            / num("leakage.piston_slipper.slipper.inner_radius"))),
    }
    if num("leakage.piston_slipper.slipper.outer_radius") <= \
            num("leakage.piston_slipper.slipper.inner_radius"):
        raise err("the slipper's outer radius must exceed its inner radius",
                  "leakage.piston_slipper.slipper")

    def table(port):
        key = f"valve_plate.{port}"
        v = _get(data, key)
        try:
            t = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            t = None
        if t is None or t.ndim != 2 or t.shape[1] != 2 or t.shape[0] < 3 or \
                not np.all(np.isfinite(t)):
            raise err(f"`{key}` must be a list of at least three [angle_deg, area_mm2] pairs", key)
        if np.any(np.diff(t[:, 0]) <= 0) or t[-1, 0] - t[0, 0] > 360:
            raise err(f"`{key}`: the angles must increase and span at most 360 deg", key)
        if np.any(t[:, 1] < 0) or t[0, 1] != 0 or t[-1, 1] != 0:
            raise err(f"`{key}`: areas must be non-negative and the port must open from and "
                      "close to zero area", key)
        return t

    p = Pump(name=str(data.get("name", "pump")), description=str(data.get("description", "")),
             pistons=num("pistons", integer=True),
             displacement=num("displacement_cm3") * CM3,
             piston_diameter=num("piston_diameter"), pitch_radius=num("pitch_radius"),
             dead_volume=num("dead_volume"), density=num("fluid.density"),
             bulk_modulus=num("fluid.bulk_modulus"), viscosity=num("fluid.viscosity"),
             discharge=num("orifice.discharge"),
             transition_flow=num("orifice.transition_flow"),
             delivery=table("delivery"), suction=table("suction"),
             smoothing_width=num("valve_plate.smoothing_width"),
             suction_pressure=num("suction_pressure"), case_pressure=num("case_pressure"),
             tank_pressure=num("tank_pressure"), leakage=leakage,
             gallery_volume=num("line.gallery_volume"), hose_length=num("line.hose.length"),
             hose_diameter=num("line.hose.diameter"),
             hose_segments=num("line.hose.segments", integer=True),
             hose_bulk_modulus=num("line.hose.bulk_modulus"),
             wall_damping=num("line.hose.wall_damping", positive=False),
             block_volume=num("line.block_volume"),
             reference_rpm=num("outlet.reference_speed_rpm"), source=source, text=text)
    if p.pistons < 2:
        raise err("`pistons` must be at least 2", "pistons")
    if p.swash_angle > 25:
        raise err(f"the displacement needs a swashplate angle of {p.swash_angle:.1f} deg (more "
                  "than 25): enlarge the piston diameter or the pitch radius", "displacement_cm3")
    return p


def _get(data, key):
    d = data
    for part in key.split("."):
        if not isinstance(d, Mapping) or part not in d:
            raise KeyError(key)
        d = d[part]
    return d


# --------------------------------------------------------------------------------------------
# the model


def _fmt(x: float) -> str:
    return repr(float(x))


def _series_text(a0, a, b, phase="omega*t") -> str:
    parts = [_fmt(a0)]
    for k, (ak, bk) in enumerate(zip(a, b), start=1):
        if abs(ak) > 1e-15 * abs(a0) + 1e-300:
            parts.append(f"{_fmt(ak)}*cos({k}*{phase})")
        if abs(bk) > 1e-15 * abs(a0) + 1e-300:
            parts.append(f"{_fmt(bk)}*sin({k}*{phase})")
    return "(" + " + ".join(parts).replace("+ -", "- ") + ")"


class PumpModel:
    """The pump at one delivery pressure set point, in model units (bar, ms, cm^3, L/s).

    Parameters
    ----------
    pump: the description.
    pressure: mean delivery pressure [Pa] that the outlet orifice is sized for at the reference
        speed; the orifice area then follows the speed (A = A_ref n / n_ref).
    harmonics: harmonics of the shaft frequency kept by harmonic balance (default: 1.5 times
        those of the smoothed areas, where the pumping orders 1-3 have converged to 1e-3).
    speeds: the continuation range [rpm] of :attr:`system`.
    """

    def __init__(self, pump: Pump, pressure: float, harmonics: int | None = None,
                 speeds=(1000.0, 3000.0)):
        self.pump = p = pump
        self.pressure = float(pressure)
        self.harmonics = int(harmonics or math.ceil(1.5 * pump.smoothing_harmonics))
        self.speeds = tuple(float(v) for v in speeds)
        self.N = p.pistons
        self.K = p.bulk_modulus / BAR
        self.v1 = p.piston_area * p.stroke / 2 / CM3            # cm^3
        self.v0 = p.dead_volume / CM3 + self.v1
        self.c = p.discharge * math.sqrt(2 * BAR / p.density) * 1e-6 / FLOW   # per mm^2 sqrt(bar)
        self.qt = p.transition_flow / FLOW
        self.G = p.leakage_conductance * BAR / FLOW              # L/s per bar
        self.ps, self.pc, self.pt = (p.suction_pressure / BAR, p.case_pressure / BAR,
                                     p.tank_pressure / BAR)
        n = p.hose_segments
        A_h = math.pi * p.hose_diameter ** 2 / 4
        l_seg = p.hose_length / n
        self.Vseg = A_h * l_seg / CM3
        self.Ke = p.hose_bulk_modulus / BAR
        self.Vg = p.gallery_volume / CM3
        self.Vb = p.block_volume / CM3
        # q' = (p_in - p_out - R q) A/(rho l): model units, q in L/s
        self.inert = BAR * A_h / (p.density * l_seg) * MS / FLOW
        mu = p.density * p.viscosity
        R = 128 * mu * l_seg / (math.pi * p.hose_diameter ** 4)     # laminar friction
        self.R = R * FLOW / BAR
        # hose node i < n: elastic pressure e_i' = (q_i - q_i+1)/C_i and pressure
        # p_i = e_i + Rw (q_i - q_i+1) (Kelvin-Voigt wall); the end node n is the valve block
        # with the last hose compliance, undamped (p_n = e_n)
        self.C = np.full(n, self.Vseg / self.Ke)
        self.C[-1] += self.Vb / self.K
        self.Rw = p.wall_damping / MS / (self.Vseg / self.Ke)
        self.Rws = np.r_[np.full(n - 1, self.Rw), 0.0]
        # outlet: area at the reference speed from the ideal flow at the set pressure
        q_ref = p.displacement * p.reference_rpm / 60
        dp = self.pressure - p.tank_pressure
        if dp <= 0:
            raise InputError(f"the delivery pressure {pressure:g} Pa must exceed the tank "
                             f"pressure {p.tank_pressure:g} Pa", source=p.source)
        A_ref = q_ref / (p.discharge * math.sqrt(2 * dp / p.density)) / 1e-6     # mm^2
        self.w_ref = self.omega(p.reference_rpm)
        self.a_out = A_ref / self.w_ref                          # mm^2 per rad/ms

    # -- units -------------------------------------------------------------------------------

    @staticmethod
    def omega(rpm):
        """Shaft speed in model units (rad/ms) from rpm."""
        return np.asarray(rpm) * 2 * np.pi / 60 * MS

    @staticmethod
    def rpm(omega):
        return np.asarray(omega) / MS * 60 / (2 * np.pi)

    def displacement_flow(self, omega) -> float:
        """D n [L/s] at shaft speed omega [rad/ms]."""
        return self.pump.displacement / CM3 * omega / (2 * np.pi)

    # -- harmonic balance: one chamber, the others by the cyclic sum --------------------------

    def inverse_volume_series(self, tol=1e-15):
        """Fourier coefficients of 1/V(phi) [1/cm^3], exact: 1/(v0 + v1 cos phi) =
        (a0 + 2 a0 sum (-r)^k cos k phi), a0 = 1/sqrt(v0^2 - v1^2)."""
        v0, v1 = self.v0, self.v1
        s = math.sqrt(v0 * v0 - v1 * v1)
        r = (v0 - s) / v1
        K = max(1, int(math.ceil(math.log(tol) / math.log(r))))
        k = np.arange(1, K + 1)
        return 1 / s, 2 / s * (-r) ** k, np.zeros(K)

    @functools.cached_property
    def system(self) -> System:
        """The smoothed pump, one chamber and the line, as an :class:`anm.System` continued in
        omega (rad/ms)."""
        N, n = self.N, self.pump.hose_segments
        iv = _series_text(*self.inverse_volume_series())
        c2 = self.c ** 2
        Ss = _series_text(*(c2 * np.asarray(x) for x in self.pump.area2_series("suction")))
        Sd = _series_text(*(c2 * np.asarray(x) for x in self.pump.area2_series("delivery")))
        qt2 = _fmt(self.qt ** 2)
        eqs = {
            "p": f"p' = {_fmt(self.K)}*{iv}*(Qs - Qd - {_fmt(self.G)}*(p - {_fmt(self.pc)}) "
                 f"+ {_fmt(self.v1)}*omega*sin(omega*t))",
            "Qs": f"0 = Qs*ws - {Ss}*({_fmt(self.ps)} - p)",
            "ws": f"0 = ws*ws - Qs**2 - {qt2}",
            "Qd": f"0 = Qd*wd - {Sd}*(p - pg)",
            "wd": f"0 = wd*wd - Qd**2 - {qt2}",
            "pg": f"pg' = {_fmt(self.K / self.Vg)}*(cyclic_sum(Qd, {N}) - q1)",
        }
        outs = [f"q{i + 1}" for i in range(1, n)] + ["Qo"]
        nodes = ["pg"] + [f"(e{i} + {_fmt(self.Rw)}*(q{i} - {outs[i - 1]}))"
                          for i in range(1, n)] + [f"e{n}"]
        for i in range(1, n + 1):
            eqs[f"q{i}"] = (f"q{i}' = {_fmt(self.inert)}*({nodes[i - 1]} - {nodes[i]} "
                            f"- {_fmt(self.R)}*q{i})")
            eqs[f"e{i}"] = f"e{i}' = {_fmt(1 / self.C[i - 1])}*(q{i} - {outs[i - 1]})"
        # outlet: area a_out*omega, so (c A)^2 = c^2 a_out^2 omega^2: an auxiliary omega^2
        eqs["Qo"] = (f"0 = Qo*wo - {_fmt(c2 * self.a_out ** 2)}*w2*({nodes[n]} - "
                     f"{_fmt(self.pt)})")
        eqs["wo"] = f"0 = wo*wo - Qo**2 - {qt2}"
        eqs["w2"] = "0 = w2 - omega*omega"
        w0, w1 = (float(self.omega(v)) for v in self.speeds)
        return System.from_dict(dict(
            name=f"{self.pump.name}_{self.pressure / BAR:g}bar",
            description=f"{self.pump.name}: smoothed pump, one chamber of {N} (cyclic sum), "
                        f"outlet sized for {self.pressure / BAR:g} bar at "
                        f"{self.pump.reference_rpm:g} rpm; model units bar, ms, cm^3, L/s",
            parameters={"omega": w0}, equations=eqs, harmonics=self.harmonics,
            continuation=dict(parameter="omega", start=w0, end=w1), units=self.units()),
            source=self.pump.source)

    def units(self) -> dict:
        """The physical units of :attr:`system` (:mod:`anm.units`): the shaft speed in rpm,
        time in s, pressures in bar, flows in L/s; the gallery pressure (the sensor) shown."""
        n = self.pump.hose_segments
        bar = {"p": "chamber pressure", "pg": "gallery pressure (pump outlet)",
               **{f"e{i}": f"hose node {i} elastic pressure" for i in range(1, n)},
               f"e{n}": "valve block pressure"}
        flow = {"Qs": "suction flow of a chamber", "Qd": "delivery flow of a chamber",
                "Qo": "outlet flow", **{f"q{i}": f"hose segment {i} flow"
                                        for i in range(1, n + 1)}}
        quantities = {k: {"unit": "bar", "scale": 1.0, "label": v} for k, v in bar.items()}
        quantities.update({k: {"unit": "L/s", "scale": 1.0, "label": v}
                           for k, v in flow.items()})
        return {"speed": {"unit": "rpm", "scale": float(self.rpm(1.0)),
                          "label": "shaft speed"},
                "time": {"unit": "s", "scale": MS}, "unknowns": quantities, "show": ["pg"],
                "norm": "rms"}

    # -- time domain: all N chambers ------------------------------------------------------------

    def names(self) -> tuple[str, ...]:
        n = self.pump.hose_segments
        return (*[f"p_{k}" for k in range(self.N)], "pg",
                *[f"q{i}" for i in range(1, n + 1)], *[f"e{i}" for i in range(1, n + 1)])

    def _flows(self, exact: bool, grid: int = 1 << 14):
        """(flows(y, omega, phi) -> dict of flows [L/s]) for the time-domain model."""
        N, n = self.N, self.pump.hose_segments
        c2, qt2 = self.c ** 2, self.qt ** 2
        if exact:
            tabs = {port: (jnp.asarray(np.radians(getattr(self.pump, port)[:, 0])),
                           jnp.asarray(getattr(self.pump, port)[:, 1])) for port in
                    ("suction", "delivery")}

            def area2(port, phi):
                x, y = tabs[port]
                return jnp.interp(jnp.mod(phi, 2 * jnp.pi), x, y, period=2 * jnp.pi) ** 2
        else:
            # the smoothed A^2, tabulated finely (linear interpolation: the table's error is
            # below 1e-6 of the largest value with the default 2^14 points)
            ph = 2 * np.pi * np.arange(grid + 1) / grid
            tabs = {port: jnp.asarray(self.pump.area2(port, ph, smoothed=True))
                    for port in ("suction", "delivery")}

            def area2(port, phi):
                u = jnp.mod(phi, 2 * jnp.pi) * (grid / (2 * jnp.pi))
                i = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, grid - 1)
                f = u - i
                t = tabs[port]
                return t[i] * (1 - f) + t[i + 1] * f

        def orifice(A2, dp):
            """Q with Q sqrt(Q^2 + q_t^2) = c^2 A^2 dp, solved: Q = X sqrt(2/(sqrt(q_t^4 + 4X^2)
            + q_t^2)), X = c^2 A^2 dp (no cancellation at small X)."""
            X = c2 * A2 * dp
            return X * jnp.sqrt(2 / (jnp.sqrt(qt2 * qt2 + 4 * X * X) + qt2))

        shift = 2 * jnp.pi * jnp.arange(N) / N

        def flows(y, omega, phi):
            p, en = y[:N], y[N + 2 * n]
            phk = phi - shift
            Qs = orifice(area2("suction", phk), self.ps - p)
            Qd = orifice(area2("delivery", phk), p - y[N])
            QL = self.G * (p - self.pc)
            dV = -self.v1 * omega * jnp.sin(phk)
            Qo = orifice((self.a_out * omega) ** 2, en - self.pt)
            return dict(Qs=Qs, Qd=Qd, QL=QL, dV=dV, V=self.v0 + self.v1 * jnp.cos(phk), Qo=Qo,
                        p=p)

        return flows

    def ode(self, exact: bool = False):
        """The full pump (all chambers) as an :class:`anm.timeint.ODE` for RK4:
        ``exact=False`` is the smoothed model that :attr:`system` reduces, ``exact=True`` the
        piecewise-linear valve plate (the same orifice law).  Built once per model and valve
        plate: the integrator compiles once per ODE, not once per steady state."""
        built = self.__dict__.setdefault("_odes", {})
        if exact not in built:
            built[exact] = self._build_ode(bool(exact))
        return built[exact]

    def _build_ode(self, exact: bool):
        from .timeint import ODE

        N, n = self.N, self.pump.hose_segments
        flows = self._flows(exact)
        inert, R, K = self.inert, self.R, self.K
        Cinv, Rws = jnp.asarray(1 / self.C), jnp.asarray(self.Rws)

        def f_phase(t, y, P, phi):
            omega = P[0]
            F = flows(y, omega, phi)
            q = y[N + 1:N + 1 + n]
            e = y[N + 1 + n:]
            outflow = jnp.concatenate([q[1:], jnp.atleast_1d(F["Qo"])])
            nodes = jnp.concatenate([y[N:N + 1], e + Rws * (q - outflow)])
            dp = K / F["V"] * (F["Qs"] - F["Qd"] - F["QL"] - F["dV"])
            dpg = K / self.Vg * (jnp.sum(F["Qd"]) - q[0])
            dq = inert * (nodes[:-1] - nodes[1:] - R * q)
            de = Cinv * (q - outflow)
            return jnp.concatenate([dp, dpg[None], dq, de])

        def elim(reduce):
            def g(t, y, P):
                return jnp.atleast_1d(reduce(flows(y, P[0], P[0] * t)))
            return g

        eliminated = {
            "Qo": elim(lambda F: F["Qo"]),
            "Qs_0": elim(lambda F: F["Qs"][0]), "Qd_0": elim(lambda F: F["Qd"][0]),
            "QL_0": elim(lambda F: F["QL"][0]),
            "Qs_total": elim(lambda F: jnp.sum(F["Qs"])),
            "Qd_total": elim(lambda F: jnp.sum(F["Qd"])),
            "QL_total": elim(lambda F: jnp.sum(F["QL"])),
            # the compressibility term of the mass balance: sum_k p_k V_k' / K
            "pdV_total": elim(lambda F: jnp.sum(F["p"] * F["dV"]) / K),
        }
        return ODE(system=self.system, names=self.names(), params=("omega",),
                   f=lambda t, y, P: f_phase(t, y, P, P[0] * t), eliminated=eliminated,
                   exact=exact, f_phase=f_phase)

    def start_vector(self, state) -> np.ndarray:
        """The harmonic-balance vector (for ``anm.continuation(..., U_start=)``) of an RK4
        steady state of the smoothed full model: chamber 0 and the line, with the orifice
        auxiliaries and the cyclic sum rebuilt from the signals."""
        from .hbm import HarmonicBalance
        from .quadratic import build
        from .timeint import fourier_coefficients

        system = self.system
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="a known time function reaches")
            hb = HarmonicBalance.build(build(system), self.harmonics)
        names = state.names
        Y = state.Y
        n = self.pump.hose_segments
        sig = {v: Y[:, names.index(v)] for v in ("pg", *[f"q{i}" for i in range(1, n + 1)],
                                                  *[f"e{i}" for i in range(1, n + 1)])}
        sig["p"] = Y[:, names.index("p_0")]
        phi = state.value * state.t
        c2, qt2 = self.c ** 2, self.qt ** 2
        for key, dp, A2 in (("s", self.ps - sig["p"], self.pump.area2("suction", phi, True)),
                            ("d", sig["p"] - sig["pg"], self.pump.area2("delivery", phi, True)),
                            ("o", sig[f"e{n}"] - self.pt, (self.a_out * state.value) ** 2)):
            X = c2 * A2 * dp
            Q = X * np.sqrt(2 / (np.sqrt(qt2 * qt2 + 4 * X * X) + qt2))
            sig["Q" + key], sig["w" + key] = Q, np.sqrt(Q * Q + qt2)
        sig["w2"] = np.full_like(phi, state.value ** 2)
        U = np.zeros(hb.size)
        U[-1] = state.value
        w = 2 * hb.H + 1
        for v, x in sig.items():
            U[hb.qs.variables.index(v) * w:][:w] = fourier_coefficients(x, hb.H)
        harm = hb.harmonic
        i, j = hb.qs.variables.index(f"Qd__cyclic{self.N}"), hb.qs.variables.index("Qd")
        U[i * w:(i + 1) * w] = np.where(harm % self.N == 0, self.N * U[j * w:(j + 1) * w], 0.0)
        return U

    def full_state(self, branch, U) -> np.ndarray:
        """The full model's state at t = 0 on branch point U: chamber k is chamber 0 delayed
        by k T/N, so p_k(0) = p(-2 pi k/N); the line at tau = 0."""
        tau = -2 * np.pi * np.arange(self.N) / self.N
        n = self.pump.hose_segments
        line = [float(synthesize(branch.coefficients(v, U), np.zeros(1))[0]) for v in
                ("pg", *[f"q{i}" for i in range(1, n + 1)], *[f"e{i}" for i in range(1, n + 1)])]
        return np.r_[synthesize(branch.coefficients("p", U), tau), line]

    def initial_state(self) -> np.ndarray:
        """A state near the operating point: the line at the set pressure, chambers at it."""
        n = self.pump.hose_segments
        p = self.pressure / BAR
        q = self.displacement_flow(self.w_ref)
        return np.r_[np.full(self.N, p), p, np.full(n, q), np.full(n, p)]

    def time_step(self) -> float:
        """RK4 step [ms]: 2.5 / lambda, lambda = (K / V_tdc) (c A_max)^2 / q_t, the fastest
        relaxation of a chamber through a fully open port (RK4 is stable up to 2.78)."""
        A = max(self.pump.delivery[:, 1].max(), self.pump.suction[:, 1].max())
        lam = self.K / (self.pump.dead_volume / CM3) * (self.c * A) ** 2 / self.qt
        return 2.5 / lam

    def steady_state(self, rpm: float, exact: bool = False, y0=None, dt: float | None = None,
                     tol: float = 1e-12, chunk: int = 4, **kw):
        """RK4 steady state of the full model at `rpm`, step `dt` [ms] (default
        :meth:`time_step`), from `y0` (default :meth:`initial_state`)."""
        from .timeint import steady_state

        w = float(self.omega(rpm))
        dt = dt or self.time_step()
        spp = int(math.ceil(2 * np.pi / w / dt / self.N)) * self.N
        return steady_state(self.ode(exact), w, self.initial_state() if y0 is None else y0,
                            steps_per_period=spp, tol=tol, harmonics=self.harmonics,
                            chunk=chunk, **kw)

    def branch(self, **kw):
        """ANM branch of the smoothed pump over :attr:`speeds` (keyword arguments go to
        :func:`anm.continuation`), started by Newton from one RK4 period at the first speed.

        A chamber relaxes through an open port in about 0.1 ms, so one period from
        :meth:`initial_state` is past the transient that a constant guess is not, and Newton
        converges from it in a few iterations (a constant guess does not converge).  Should
        Newton fail from there, the start is the full RK4 steady state."""
        from .continuation import continuation

        state = self.steady_state(self.speeds[0], max_periods=1, chunk=1, peaks=False)
        with warnings.catch_warnings():     # the squared areas reach 2K > H harmonics: intended
            warnings.filterwarnings("ignore", message="a known time function reaches")
            try:
                return continuation(self.system, U_start=self.start_vector(state), **kw)
            except ConvergenceError:
                state = self.steady_state(self.speeds[0], y0=state.y_end, peaks=False)
                return continuation(self.system, U_start=self.start_vector(state), **kw)

    def run_up(self, start_rpm: float, end_rpm: float, duration: float, exact: bool = True,
               orders=(1, 2, 3), samples_per_period: int = 512, y0=None, progress=False):
        """RK4 run-up (thesis: 1000 -> 3000 rpm in 60 s) with the outlet area following the
        speed, and the order tracking of pumping orders `orders` (multiples of N shaft
        orders).  `duration` in s.  Returns an :class:`anm.timeint.Ramp` (model units)."""
        from .timeint import ramp

        w0, w1 = float(self.omega(start_rpm)), float(self.omega(end_rpm))
        steps = max(1, int(math.ceil(2 * np.pi / max(w0, w1) / samples_per_period
                                     / self.time_step())))
        return ramp(self.ode(exact), w0, w1, duration / MS,
                    y0=self.initial_state() if y0 is None else y0,
                    samples_per_period=samples_per_period, steps_per_sample=steps,
                    orders=tuple(self.N * k for k in orders), progress=progress)

    # -- results ----------------------------------------------------------------------------

    def orders(self, coefficients, orders=(1, 2, 3)) -> np.ndarray:
        """Amplitudes of pumping orders `orders` (harmonics N k of the shaft) of a signal given
        by its coefficients [c0, c1, s1, ...] (..., 2H+1)."""
        c = np.asarray(coefficients)
        return np.array([np.hypot(c[..., 2 * self.N * k - 1], c[..., 2 * self.N * k])
                         for k in orders]).T

    def balance(self, source, U=None) -> dict:
        """Mean flows [L/s] of a steady state (RK4 `SteadyState` of the full model) or of a
        branch point (`branch`, `U`): D n, outlet, suction, leakage (eq. 87 on the chamber
        pressures), the compressibility term mean(sum p V')/K and the volumetric efficiency
        outlet / (D n).  The chambers' mass balance (eq. 86 averaged over a period) is
        outlet = suction - leakage + compressibility; `imbalance` is what is left of it."""
        if U is None:
            st = source
            c = st.coefficients
            omega = st.value
            out = dict(outlet=c["Qo"][0], suction=c["Qs_total"][0],
                       leakage=self.N * self.G * (np.mean([c[f"p_{k}"][0]
                                                           for k in range(self.N)]) - self.pc),
                       compressibility=c["pdV_total"][0])
        else:
            br = source
            omega = float(U[-1])
            p = br.coefficients("p", U)
            out = dict(outlet=br.coefficients("Qo", U)[0],
                       suction=self.N * br.coefficients("Qs", U)[0],
                       leakage=self.N * self.G * (p[0] - self.pc),
                       # V' = -v1 omega sin(phi): mean(p V') = -v1 omega s1(p) / 2
                       compressibility=-self.N * self.v1 * omega * p[2] / 2 / self.K)
        out = {k: float(v) for k, v in out.items()}
        out["displacement"] = float(self.displacement_flow(omega))
        out["efficiency"] = out["outlet"] / out["displacement"]
        out["imbalance"] = out["outlet"] - (out["suction"] - out["leakage"]
                                            + out["compressibility"])
        return out
