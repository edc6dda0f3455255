"""Time-domain reference: fixed-step RK4 in JAX, steady states and quasi-static sweeps.

The same system file that harmonic balance continues is integrated here in its *natural* form
(:mod:`anm.natural`'s parser, no recast): second-order equations become ``x, x_dot``;
algebraic unknowns are eliminated (solved for when their equation is linear in them, otherwise
taken from their explicit ``definitions``); smoothed non-smooth forms stay smoothed, or with
``exact=True`` become their exact twins (abs, sign, max, min, the piecewise dead zone).

* :func:`rk4` -- fixed-step classical Runge-Kutta, ``lax.scan`` over decimated outputs, compiled
  once per system (the parameters, omega included, are an argument: sweeps do not retrace).
* :func:`steady_state` -- integrate past the transient until the stroboscopic (period-T) map
  has converged, then return one period, its Fourier coefficients in the HBM layout, RMS and
  peak values; ``periodic=False`` with the signal anyway when no periodic state is reached.
* :func:`sweep` -- quasi-static run-up / run-down: the parameter is stepped and the state carried.
* :func:`ramp` -- the parameter ramped in time, with order tracking; :func:`order_spectra` --
  the order spectra along it (order maps, waterfalls).
* :func:`jumps` / :func:`sweep_jumps` -- the jumps of a sweep, as :class:`Jump` records;
  :func:`compare` -- sweep points against a continued branch: distance to the branch, jumps and
  its folds.
* :func:`spectrum` -- amplitude per harmonic of a steady state (:class:`Spectrum`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import sympy as sp

from . import jaxconfig  # noqa: F401  (float64, the compilation cache)
from .errors import ConvergenceError, InputError
from .system import System



@dataclasses.dataclass(frozen=True)
class ODE:
    """A system as ``dy/dt = f(t, y, p)`` (JAX-traceable), with what is needed around it."""

    system: System
    names: tuple[str, ...]           # state: unknowns (and x_dot of x'' equations)
    params: tuple[str, ...]          # order of the parameter vector p
    f: object                        # f(t, y, p) -> dy/dt, jnp arrays
    eliminated: Mapping[str, object]  # algebraic unknown -> g(t, y, p) giving its value
    exact: bool
    f_phase: object = None           # f(t, y, p, phi): time functions of the phase phi
                                     # (phi = omega t for constant omega; its integral in a ramp)
    eliminated_phase: Mapping[str, object] = None   # the same as `eliminated`, g(t, y, p, phi)
                                                    # (a ramp gives them: :func:`ramp`)
    max_step: float | None = None    # the longest RK4 step (model time) the fastest modes
                                     # allow (max_rk4_step); None: steps per period alone set
                                     # the step (GearModel.ode gives it)

    def p(self, **values) -> jnp.ndarray:
        v = {**self.system.parameters, **values}
        return jnp.asarray([float(v[k]) for k in self.params])


def ode(system: System, exact: bool = False) -> ODE:
    """The natural equations of `system` as an :class:`ODE` (cached per system text)."""
    return _ode(system.text or repr(system.to_dict()), system, exact)


_ODE_CACHE: dict = {}


def _as_ode(system, exact: bool) -> tuple[ODE, System]:
    """A system, or an ODE built elsewhere (e.g. the exact model of a geartrain)."""
    if isinstance(system, ODE):
        return system, system.system
    return ode(system, exact), system


def _ode(key, system: System, exact: bool) -> ODE:
    from .quadratic import natural_parser

    if (key, exact) in _ODE_CACHE:
        return _ODE_CACHE[(key, exact)]
    parser, names = natural_parser(system, exact)
    algebraic = {}
    for v in system.equations:
        for name, r, diff in parser.equation(v, system.equations[v]):
            if not diff or name in parser.rate_vars:
                algebraic[name] = r
    definitions = {n: parser.expr(n, t) for n, t in (system.definitions or {}).items()}
    # eliminate the algebraic unknowns (and unknowns defined by rates) by explicit expressions
    explicit = {}
    for name, r in algebraic.items():
        sym = parser.sym[name]
        if name in definitions:
            explicit[sym] = definitions[name]
            continue
        poly = sp.Poly(sp.expand(r), sym) if sym in r.free_symbols else None
        if poly is None or poly.degree() != 1:
            raise InputError(f"the algebraic unknown {name!r} cannot be eliminated for time "
                             "integration (its equation is not linear in it): give its explicit "
                             f"definition, e.g. definitions: {{{name}: \"sqrt(...)\"}}",
                             source=system.source, line=system.equation_line(name))
        a, b = poly.all_coeffs()
        explicit[sym] = -b / a
    for _ in range(len(explicit) + 1):
        done = True
        for s_, e in explicit.items():
            new = e.xreplace(explicit)
            if new != e:
                explicit[s_], done = new, False
        if done:
            break
    if any(e.free_symbols & set(explicit) for e in explicit.values()):
        raise InputError("the algebraic unknowns depend on each other in a cycle; give "
                         "explicit definitions", source=system.source)
    states = [n for n in names if n not in algebraic]
    omega, t, phi = sp.Symbol("omega"), sp.Symbol("t"), sp.Symbol("phi")
    # the second frequency of a quasi-periodic system (a parameter) times t, not the phase
    w2 = parser.params[system.quasi_periodic.frequency] if system.quasi_periodic else None
    trig = {s: getattr(sp, kind.rstrip("2"))(m * (w2 * t if kind.endswith("2") else
                                                  phi / system.period))
            for s, (kind, m) in parser.trig_syms.items()}
    params = tuple(system.parameters)
    psyms = [parser.params[p] for p in params]
    if "omega" not in params:
        params, psyms = (*params, "omega"), [*psyms, omega]
    y = [parser.sym[n] for n in states]

    w_index = params.index("omega")

    def compile_(exprs):
        exprs = [sp.sympify(e).xreplace(explicit).xreplace(trig) for e in exprs]
        fn = sp.lambdify([t, y, psyms, phi], exprs, "jax")

        def f_phase(t_, y_, p_, phi_):
            vals = fn(t_, [y_[i] for i in range(len(y))], [p_[i] for i in range(len(psyms))], phi_)
            return jnp.stack([jnp.asarray(v, dtype=jnp.float64) * jnp.ones(()) for v in vals])

        return f_phase

    def constant_omega(fp):
        return lambda t_, y_, p_: fp(t_, y_, p_, p_[w_index] * t_)

    missing = [n for n in states if n not in parser.rhs]
    if missing:
        raise InputError(f"no right side for {', '.join(missing)}", source=system.source)
    f_phase = compile_([parser.rhs[n] for n in states])
    elim_phase = {str(s_): compile_([e]) for s_, e in explicit.items()}
    elim = {n: constant_omega(g) for n, g in elim_phase.items()}
    out = ODE(system=system, names=tuple(states), params=params, f=constant_omega(f_phase),
              eliminated=elim, exact=exact, f_phase=f_phase, eliminated_phase=elim_phase)
    _ODE_CACHE[(key, exact)] = out
    return out


# --------------------------------------------------------------------------------------------


@functools.partial(jax.jit, static_argnums=(0, 4, 5))
def _rk4(f, y0, t0, dt, n_out: int, every: int, p):
    # time is t0 + i dt from an integer step count, not a running sum: summing dt over
    # 1e5-1e6 steps per period drifts by ~1e-8 of a step, enough to break the stroboscopic
    # periodicity test of phase-sensitive (stiff) models
    def step(carry, _):
        i, y = carry
        t = t0 + i * dt
        k1 = f(t, y, p)
        k2 = f(t + dt / 2, y + dt / 2 * k1, p)
        k3 = f(t + dt / 2, y + dt / 2 * k2, p)
        k4 = f(t + dt, y + dt * k3, p)
        return (i + 1, y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)), None

    def block(carry, _):
        carry, _ = jax.lax.scan(step, carry, None, length=every)
        return carry, carry[1]

    (i, y), ys = jax.lax.scan(block, (jnp.int64(0), y0), None, length=n_out)
    return ys, t0 + i * dt, y


def rk4(o: ODE, y0, t0: float, dt: float, n_steps: int, every: int = 1, **params):
    """Integrate ``n_steps`` fixed RK4 steps of size `dt` from ``(t0, y0)``.

    Returns (t, Y): the ``n_steps // every`` states after every `every` steps (the start is
    not included), so memory stays bounded on long runs.  Parameters default to the system's.
    """
    if n_steps % every:
        raise InputError("n_steps must be a multiple of `every`")
    n_out = n_steps // every
    ys, _, _ = _rk4(o.f, jnp.asarray(y0, dtype=jnp.float64), jnp.float64(t0),
                    jnp.float64(dt), n_out, every, o.p(**params))
    t = t0 + dt * every * np.arange(1, n_out + 1)
    return t, np.asarray(ys)


def solve_ivp_reference(o: ODE, y0, t_span, method="DOP853", rtol=1e-11, atol=1e-12,
                        t_eval=None, **params):
    """The same system with scipy's adaptive ``solve_ivp`` (DOP853 or Radau)."""
    from scipy.integrate import solve_ivp

    p = o.p(**params)
    f = jax.jit(o.f)
    sol = solve_ivp(lambda t, y: np.asarray(f(t, jnp.asarray(y), p)), t_span, np.asarray(y0),
                    method=method, rtol=rtol, atol=atol, t_eval=t_eval)
    if not sol.success:
        raise ConvergenceError(f"solve_ivp failed: {sol.message}")
    return sol.t, sol.y.T


# --------------------------------------------------------------------------------------------


@dataclasses.dataclass
class SteadyState:
    """One period of a steady state (or, if ``periodic`` is False, the last period integrated).

    t, Y: one period, ``steps_per_period`` samples (state columns in ``names``);
    coefficients: name -> Fourier coefficients [c0, c1, s1, ...] (HBM layout) of every natural
    unknown, eliminated algebraic ones included; rms, peak: name -> value (peak empty where
    :func:`steady_state` was told ``peaks=False``); ac_rms, p2p: name -> the RMS with the mean
    removed and max - min, of the period's samples;
    periods: periods integrated; mismatch: final stroboscopic mismatch (relative).
    """

    value: float
    names: tuple[str, ...]
    t: np.ndarray
    Y: np.ndarray
    coefficients: dict
    rms: dict
    peak: dict
    periodic: bool
    periods: int
    mismatch: float
    message: str
    y_end: np.ndarray
    ac_rms: dict = dataclasses.field(default_factory=dict)
    p2p: dict = dataclasses.field(default_factory=dict)

    def U(self, system: System, harmonics: int | None = None) -> np.ndarray:
        """A start vector for :func:`anm.continuation` (``U_start=``): these coefficients,
        auxiliaries of the recast from their definitions."""
        from .hbm import HarmonicBalance
        from .problem import fill_auxiliaries
        from .quadratic import build

        hb = HarmonicBalance.build(build(system), harmonics or system.harmonics)
        U = np.zeros(hb.size)
        U[-1] = self.value
        for name, c in self.coefficients.items():
            if name in hb.qs.variables:
                i = hb.qs.variables.index(name)
                k = min(len(c), 2 * hb.H + 1)
                U[i * (2 * hb.H + 1): i * (2 * hb.H + 1) + k] = c[:k]
        fill_auxiliaries(hb, U)
        return U


@functools.lru_cache(maxsize=64)
def vmapped(g):
    """g(t, y, p) over arrays of samples, compiled once per function."""
    return jax.jit(jax.vmap(g, in_axes=(0, 0, None)))


@functools.lru_cache(maxsize=64)
def _vmapped_phase(g):
    """g(t, y, p, phi) over arrays of samples, p varying too (a ramp)."""
    return jax.jit(jax.vmap(g, in_axes=(0, 0, 0, 0)))


#: Above this many samples a period (a stiff model's time step), :func:`_peak` searches from
#: the best sample instead of an oversampled grid of every sampled harmonic.
PEAK_SAMPLES = 4096


def _peak(samples: np.ndarray, c: np.ndarray) -> float:
    """max |x(t)| over one period, between the samples too: the peak of the trigonometric
    interpolant c of the period's samples (``fourier_coefficients(samples, H)``, H harmonics),
    by Newton on x'(t) = 0 with all H harmonics (anm.fourier.max_abs).

    It starts from max_abs's 16 times oversampled grid, or, above PEAK_SAMPLES samples, from
    the best sample: a time step that fine locates the peak by itself, and the oversampled
    grid of 1e5 harmonics would cost seconds per signal."""
    from .fourier import max_abs

    j = int(np.argmax(np.abs(samples)))
    start = 2 * np.pi * j / samples.size if samples.size > PEAK_SAMPLES else None
    return float(max(abs(float(samples[j])), max_abs(c, start)[0]))


def fourier_coefficients(samples: np.ndarray, H: int) -> np.ndarray:
    m = samples.shape[-1]
    Y = np.fft.rfft(samples) / m
    H = min(H, (m - 1) // 2)
    out = np.zeros(2 * H + 1)
    out[0] = Y[0].real
    out[1::2] = 2 * Y[1:H + 1].real
    out[2::2] = -2 * Y[1:H + 1].imag
    return out


#: RK4 on a linear mode of eigenvalue lambda: stable where dt |lambda| <= RK4_STABLE (the
#: left half-disc of radius 2.5 lies in RK4's region: amplification at most 1, 0.87 on its
#: rim; 2 leaves a margin), and an oscillation accurate where dt |Im lambda| <= RK4_ACCURATE (12.6 steps a
#: period, amplitude error (0.5)^6/144 = 1e-4 a step: a mode that fast is barely excited, those
#: excited are slower).  A strongly damped mode (Rayleigh beta on a stiff mesh) needs only the
#: first: its transient decays whatever its phase error.
RK4_STABLE = 2.0
RK4_ACCURATE = 0.5


def max_rk4_step(eigenvalues) -> float:
    """The longest RK4 step for a linearisation with these `eigenvalues` (rates, 1/time):
    stable for every mode, accurate for the oscillating ones (RK4_STABLE, RK4_ACCURATE);
    inf where all are zero."""
    lam = np.asarray(eigenvalues, dtype=complex)
    lam = lam[np.abs(lam) > 0]
    if lam.size == 0:
        return float("inf")
    with np.errstate(divide="ignore"):
        bound = np.minimum(RK4_STABLE / np.abs(lam), RK4_ACCURATE / np.abs(lam.imag))
    return float(np.min(bound))


def _steps(steps: int, period: float, max_step: float | None) -> int:
    """`steps` per `period`, doubled until a step is at most `max_step` (powers of two: a
    sweep over a speed range compiles a few step counts, not one per speed)."""
    if max_step is None:
        return steps
    while period / steps > max_step:
        steps *= 2
    return steps


def steady_state(system: System | ODE, value: float | None = None, y0=None, *,
                 steps_per_period: int = 512, tol: float = 1e-10, max_periods: int = 5000,
                 chunk: int = 25, harmonics: int | None = None, exact: bool = False,
                 t0: float = 0.0, peaks: bool = True) -> SteadyState:
    """The steady state at ``parameter = value`` (default: the system's value), from `y0`
    (default zero, or the initial guess' mean values).

    Converged when the stroboscopic map moves less than `tol` (relative to the state's size)
    over three consecutive periods.  Time starts at `t0` (a multiple of the period keeps the
    phase of the forcing, so coefficients compare directly with harmonic balance).
    `peaks`: find each signal's peak between the samples too (``SteadyState.peak``: a Newton
    search per signal, 0.6 s for the pump's 26 signals at 1e5 samples a period); False leaves
    ``peak`` empty, for callers that need the coefficients only.
    """
    o, system = _as_ode(system, exact)
    parameter = system.continuation.parameter if system.continuation else "omega"
    params = dict(system.parameters)
    if value is not None:
        params[parameter] = float(value)
    omega = params.get("omega")
    if not omega:
        raise InputError("steady_state needs omega (the forcing frequency) among the parameters")
    T = system.period * 2 * np.pi / omega
    steps_per_period = _steps(steps_per_period, T, o.max_step)
    dt = T / steps_per_period
    if y0 is None:
        y0 = np.zeros(len(o.names))
        for i, n in enumerate(o.names):
            g = (system.initial_guess or {}).get(n)
            if isinstance(g, (int, float)):
                y0[i] = g
            elif isinstance(g, Mapping):
                y0[i] = g.get("c0", 0.0) + sum(v for k, v in g.items() if k.startswith("c")
                                                and k != "c0")
    y = np.asarray(y0, dtype=float)
    t = t0
    history = [y.copy()]
    periodic, periods, mismatch = False, 0, np.inf
    while periods < max_periods:
        _, Ys = rk4(o, y, t, dt, chunk * steps_per_period, every=steps_per_period, **params)
        t += chunk * T
        periods += chunk
        if not np.all(np.isfinite(Ys)):
            raise ConvergenceError(f"the integration diverged at {parameter} = {params[parameter]:g}"
                                   ": reduce the step (steps_per_period) or check the system",
                                   source=system.source)
        history.extend(Ys)
        h = np.array(history[-4:])
        scale = 1.0 + np.max(np.abs(h))
        mismatch = float(np.max(np.abs(np.diff(h, axis=0))) / scale)
        y = Ys[-1]
        if len(history) >= 4 and mismatch < tol:
            periodic = True
            break
    ts, Y = rk4(o, y, t, dt, steps_per_period, every=1, **params)
    Y = np.vstack([y[None], Y[:-1]])
    ts = np.concatenate([[t], ts[:-1]])
    H = harmonics or system.harmonics
    p = o.p(**params)
    signals = {n: Y[:, i] for i, n in enumerate(o.names)}
    for name, g in o.eliminated.items():
        signals[name] = np.asarray(vmapped(g)(jnp.asarray(ts), jnp.asarray(Y), p))[:, 0]
    full = (Y.shape[0] - 1) // 2
    spectra = {n: fourier_coefficients(v, full) for n, v in signals.items()}   # every harmonic sampled
    coefficients = {n: c[:2 * min(H, full) + 1].copy() for n, c in spectra.items()}
    rms = {n: float(np.sqrt(np.mean(v**2))) for n, v in signals.items()}
    ac_rms = {n: float(np.std(v)) for n, v in signals.items()}
    p2p = {n: float(np.max(v) - np.min(v)) for n, v in signals.items()}
    peak = {n: _peak(v, spectra[n]) for n, v in signals.items()} if peaks else {}
    msg = (f"periodic after {periods} periods (stroboscopic mismatch {mismatch:.2g})" if periodic
           else f"no periodic state within {periods} periods (mismatch {mismatch:.2g}): "
                "quasi-periodic, chaotic or slowly converging; the last period is returned")
    return SteadyState(value=float(params[parameter]), names=o.names, t=ts, Y=Y,
                       coefficients=coefficients, rms=rms, peak=peak, periodic=periodic,
                       periods=periods, mismatch=mismatch, message=msg, y_end=Y[-1].copy(),
                       ac_rms=ac_rms, p2p=p2p)


@dataclasses.dataclass
class Record:
    """A long RK4 record of a response that need not be periodic (:func:`record`): times `t`
    and the unknowns `Y` (one row per sample: the states, then the algebraic unknowns the
    integration eliminated) after the transient, `names` of the columns."""

    value: float
    names: tuple
    t: np.ndarray
    Y: np.ndarray

    def signal(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise InputError(f"{name!r} is not a state of the record ({', '.join(self.names)})")
        return self.Y[:, self.names.index(name)]

    def rms(self, name: str) -> float:
        """Root mean square (mean included) with a Hann window: its error falls with the cube
        of the record's length where a plain average's falls with the length, the lines of a
        quasi-periodic signal not fitting the record a whole number of times."""
        x = self.signal(name)
        w = np.hanning(x.size + 2)[1:-1]
        return float(np.sqrt(np.sum(w * x * x) / np.sum(w)))

    def lines(self, name: str, frequencies) -> tuple[float, np.ndarray]:
        """(mean, amplitudes) of the lines at the given angular frequencies (> 0): the least
        squares fit of mean + sum a cos(f t) + b sin(f t) to the record, amplitudes hypot(a, b)."""
        x = self.signal(name)
        f = np.asarray(frequencies, dtype=float)
        t = self.t - self.t[0]
        cols = np.concatenate([np.ones((t.size, 1)), np.cos(np.outer(t, f)),
                               np.sin(np.outer(t, f))], axis=1)
        c, *_ = np.linalg.lstsq(cols, x, rcond=None)
        return float(c[0]), np.hypot(c[1:1 + f.size], c[1 + f.size:])

    def frequency(self, name: str, guess: float, width: float) -> float:
        """The frequency of the largest line of `name` within guess +- width: the maximum of
        the Hann-windowed Fourier transform's magnitude (a bounded scalar search)."""
        from scipy.optimize import minimize_scalar

        x = self.signal(name) - np.mean(self.signal(name))
        t = self.t - self.t[0]
        w = np.hanning(x.size + 2)[1:-1] * x

        def mag(f):
            return -abs(np.sum(w * np.exp(-1j * f * t)))

        grid = np.linspace(guess - width, guess + width, 401)
        j = int(np.argmin([mag(f) for f in grid]))
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
        r = minimize_scalar(mag, bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-12 * max(1.0, abs(guess))})
        return float(r.x)


#: the periods one compiled RK4 call of :func:`record` integrates
RECORD_CHUNK = 10


def record(system: System | ODE, value: float | None = None, y0=None, *, periods: int = 400,
           discard: int = 100, steps_per_period: int = 256,
           samples_per_period: int | None = None, exact: bool = False) -> Record:
    """A long RK4 run at ``parameter = value``: `discard` periods of omega (2 pi period/omega)
    of transient, then `periods` periods sampled `samples_per_period` times each (default:
    4 H + 4 for the system's H harmonics, so that neither the lines nor the mean square
    alias) -- for a quasi-periodic response, which no stroboscopic test of
    :func:`steady_state` accepts."""
    o, system = _as_ode(system, exact)
    if samples_per_period is None:
        samples_per_period = max(32, 4 * int(system.harmonics) + 4)
    parameter = system.continuation.parameter if system.continuation else "omega"
    params = dict(system.parameters)
    if value is not None:
        params[parameter] = float(value)
    T = system.period * 2 * np.pi / params["omega"]
    n = _steps(steps_per_period, T, o.max_step)
    n = -(-n // samples_per_period) * samples_per_period
    dt = T / n
    y = np.zeros(len(o.names)) if y0 is None else np.asarray(y0, dtype=float)
    # in chunks of RECORD_CHUNK periods: one compilation serves every length (and speed)
    ts, Ys, done = [], [], 0
    every = n // samples_per_period
    while done < discard + periods:
        _, Y = rk4(o, y, done * T, dt, RECORD_CHUNK * n, every=every, **params)
        t = done * T + dt * every * np.arange(1, Y.shape[0] + 1)
        keep = t > discard * T * (1 + 1e-12)
        ts.append(t[keep])
        Ys.append(Y[keep])
        y = Y[-1]
        done += RECORD_CHUNK
        if not np.all(np.isfinite(y)):
            break
    t, Y = np.concatenate(ts), np.concatenate(Ys)
    last = discard * T + periods * T * (1 + 1e-12)
    Y, t = Y[t <= last], t[t <= last]
    if not np.all(np.isfinite(Y)):
        raise ConvergenceError(f"the integration diverged at {parameter} = {params[parameter]:g}"
                               ": reduce the step (steps_per_period) or check the system",
                               source=system.source)
    names = list(o.names)
    extra = []
    for name, g in o.eliminated.items():       # the algebraic unknowns, from the states
        names.append(name)
        extra.append(np.asarray(vmapped(g)(jnp.asarray(t), jnp.asarray(Y), o.p(**params)),
                                dtype=float).reshape(len(t)))
    if extra:
        Y = np.column_stack([Y, *extra])
    return Record(value=float(params[parameter]), names=tuple(names), t=t, Y=Y)


@dataclasses.dataclass
class Spectrum:
    """Amplitude per harmonic of the signals of one steady state (:func:`spectrum`,
    :func:`anm.gears.forces.train_spectrum`).

    value: the parameter; harmonics: 1..H (of the fundamental omega / period); amplitude:
    name -> sqrt(c_k^2 + s_k^2) for each harmonic; mean: name -> the mean c_0 (apart: a static
    load or deflection would dwarf the rest); units: name -> unit ("" where dimensionless);
    label: what the value is, for legends (e.g. "3000 rpm")."""

    value: float
    harmonics: np.ndarray
    amplitude: dict
    mean: dict
    units: dict
    label: str = ""


def spectrum_of(samples: Mapping[str, np.ndarray], value: float, harmonics: int,
                units: Mapping[str, str] | None = None, label: str = "") -> Spectrum:
    """The :class:`Spectrum` of one period of samples (name -> m equally spaced samples of one
    period), harmonics 1..`harmonics` (at most those the samples resolve)."""
    amp, mean = {}, {}
    H = None
    for name, x in samples.items():
        x = np.asarray(x, dtype=float)
        c = fourier_coefficients(x, harmonics)
        H = (len(c) - 1) // 2
        mean[name] = float(c[0])
        amp[name] = np.hypot(c[1::2], c[2::2])
    return Spectrum(value=float(value), harmonics=np.arange(1, (H or 0) + 1), amplitude=amp,
                    mean=mean, units=dict(units or {}), label=label)


def spectrum(state: SteadyState, names: Sequence[str] | None = None,
             harmonics: int | None = None, label: str = "") -> Spectrum:
    """The :class:`Spectrum` of unknowns `names` (default all) of a steady state, from its
    Fourier coefficients (H harmonics, or `harmonics` of them)."""
    names = list(names or state.coefficients)
    amp, mean = {}, {}
    for n in names:
        if n not in state.coefficients:
            raise InputError(f"{n!r} is not an unknown of the steady state "
                             f"({', '.join(state.coefficients)})")
        c = np.asarray(state.coefficients[n])
        H = (len(c) - 1) // 2 if harmonics is None else min(harmonics, (len(c) - 1) // 2)
        mean[n] = float(c[0])
        amp[n] = np.hypot(c[1:2 * H + 1:2], c[2:2 * H + 1:2])
    H = len(next(iter(amp.values()))) if amp else 0
    return Spectrum(value=state.value, harmonics=np.arange(1, H + 1), amplitude=amp, mean=mean,
                    units={n: "" for n in names}, label=label)


def sweep(system: System | ODE, values: Sequence[float], y0=None, progress: bool = False,
          **kw) -> list[SteadyState]:
    """Quasi-static sweep: a steady state at each value in order, each starting from the last
    state of the one before (so a run-up follows a branch until it ends at a fold).  The start
    time of each point is kept a multiple of its period so the forcing phase is continuous."""
    out = []
    y = y0
    it = values
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(values, desc="anm simulate", unit="point", leave=False)
    for v in it:
        s = steady_state(system, v, y, **kw)
        out.append(s)
        y = s.y_end
    return out


@functools.partial(jax.jit, static_argnums=(0, 4, 5, 7))
def _rk4_ramp(f_phase, y0, t0, dt, n_out: int, every: int, p, k: int, a, b, duration, wk):
    """RK4 with parameter k ramped linearly from a to b over `duration` (then held); the phase
    of the time functions is the integral of omega (index wk of p)."""
    def params(t):
        v = a + (b - a) * jnp.clip(t / duration, 0.0, 1.0)
        return p.at[k].set(v)

    def phase(t):
        if_ramped = a * t + (b - a) * jnp.where(t < duration, t * t / (2 * duration),
                                                 t - duration / 2)
        return jnp.where(k == wk, if_ramped, p[wk] * t)

    def rhs(t, y):
        return f_phase(t, y, params(t), phase(t))

    def step(carry, _):
        i, y = carry
        t = t0 + i * dt                      # not a running sum (see _rk4)
        k1 = rhs(t, y)
        k2 = rhs(t + dt / 2, y + dt / 2 * k1)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2)
        k4 = rhs(t + dt, y + dt * k3)
        return (i + 1, y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)), None

    def block(carry, _):
        carry, _ = jax.lax.scan(step, carry, None, length=every)
        return carry, (carry[1], phase(t0 + carry[0] * dt))

    _, (ys, phis) = jax.lax.scan(block, (jnp.int64(0), y0), None, length=n_out)
    return ys, phis


@dataclasses.dataclass
class Ramp:
    """A run-up or run-down with the parameter varying in time, and its order tracking.

    t, Y: decimated signal, one column per name of `names`: the state, then the algebraic
    unknowns the ODE eliminates (where it gives them as functions of the phase, as the natural
    equations of a system file do; e.g. a geartrain's transmission errors); param: the parameter
    at each sample; phase: the reference phase (integral of omega); orders: k -> amplitude of
    order k of each name (dict name -> array), evaluated on `order_param` (the parameter at the
    centre of each tracking window of `window_periods` periods).
    """

    parameter: str
    names: tuple[str, ...]
    t: np.ndarray
    Y: np.ndarray
    param: np.ndarray
    phase: np.ndarray
    order_param: np.ndarray
    orders: dict
    window_periods: int = 8

    def signal(self, name: str) -> np.ndarray:
        """The samples of `name` (a column of Y)."""
        if name not in self.names:
            raise KeyError(f"{name!r} is not a signal of this ramp ({', '.join(self.names)})")
        return self.Y[:, self.names.index(name)]


def ramp(system: System | ODE, start: float, end: float, duration: float, *, parameter=None,
         y0=None, samples_per_period: int = 32, steps_per_sample: int = 8,
         orders: Sequence[int] = (1, 2, 3), window_periods: int = 8,
         exact: bool = False, progress: bool = False, chunks: int = 50) -> Ramp:
    """Integrate while the continuation parameter (or `parameter`) goes linearly from `start`
    to `end` in `duration` (the thesis' run-ups, e.g. 1000 -> 3000 rpm in 60 s), and track the
    orders of the reference frequency omega: the amplitude of harmonic k of each signal (the
    state and the eliminated unknowns: :class:`Ramp`), by Hann-weighted demodulation
    ``2 |sum w (x - m) exp(-i k phi)| / sum w`` over windows of `window_periods` periods
    (m the window's weighted mean)."""
    o, system = _as_ode(system, exact)
    parameter = parameter or (system.continuation.parameter if system.continuation else "omega")
    if parameter not in o.params:
        raise InputError(f"cannot ramp {parameter!r}: not a parameter")
    p = o.p()
    omegas = [start, end] if parameter == "omega" else [float(p[o.params.index("omega")])]
    w_max = max(abs(w) for w in omegas)
    if o.max_step is not None:     # the fastest mode bounds the step
        period = 2 * np.pi / w_max / samples_per_period
        steps_per_sample = max(steps_per_sample, int(np.ceil(period / o.max_step)))
    dt = 2 * np.pi / w_max / (samples_per_period * steps_per_sample)
    n_out = int(np.ceil(duration / (dt * steps_per_sample)))
    y = jnp.asarray(np.zeros(len(o.names)) if y0 is None else np.asarray(y0, dtype=float))
    per_chunk = max(1, -(-n_out // chunks))
    n_out = per_chunk * (-(-n_out // per_chunk))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_out // per_chunk, desc="anm ramp", unit="chunk", leave=False)
    Ys, phases = [], []
    for c in range(n_out // per_chunk):
        t0 = c * per_chunk * steps_per_sample * dt
        ys, phis = _rk4_ramp(o.f_phase, y, jnp.float64(t0), jnp.float64(dt), per_chunk,
                             steps_per_sample, p, o.params.index(parameter), jnp.float64(start),
                             jnp.float64(end), jnp.float64(duration), o.params.index("omega"))
        Ys.append(np.asarray(ys))
        phases.append(np.asarray(phis))
        y = ys[-1]
        if not np.all(np.isfinite(Ys[-1])):
            if bar is not None:
                bar.close()
            at = start + (end - start) * min(1.0, t0 / duration)
            u = getattr(system, "units", None)
            speed = (f" ({float(u.rpm(at)):.6g} {u.speed.unit})" if parameter == "omega" and u
                     is not None and u.speed is not None else "")
            raise ConvergenceError(f"the ramp's integration diverged near {parameter} = {at:g}"
                                   f"{speed}: "
                                   "take more steps (steps_per_sample; `anm simulate "
                                   "--steps-per-period`) or check the system",
                                   source=system.source)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{parameter}={start + (end - start) * min(1.0, t0 / duration):.5g}")
    if bar is not None:
        bar.close()
    Y, phase = np.concatenate(Ys), np.concatenate(phases)
    t = dt * steps_per_sample * np.arange(1, n_out + 1)
    param = start + (end - start) * np.clip(t / duration, 0, 1)
    names = o.names
    if o.eliminated_phase:          # the eliminated unknowns, at each sample's parameters
        P = np.tile(np.asarray(p), (len(t), 1))
        P[:, o.params.index(parameter)] = param
        cols = [np.asarray(_vmapped_phase(g)(jnp.asarray(t), jnp.asarray(Y), jnp.asarray(P),
                                             jnp.asarray(phase)))[:, 0]
                for g in o.eliminated_phase.values()]
        Y = np.column_stack([Y, *cols])
        names = (*names, *o.eliminated_phase)
    # order tracking on windows of whole reference periods
    op, amp = _order_windows(phase, param, Y, np.asarray(orders, dtype=float), window_periods)
    tracked = {k: {n: amp[:, j, i] for i, n in enumerate(names)} for j, k in enumerate(orders)}
    return Ramp(parameter=parameter, names=names, t=t, Y=Y, param=param, phase=phase,
                order_param=op, orders=tracked, window_periods=window_periods)


def _order_windows(phase, param, X, orders, N: int):
    """Amplitudes of `orders` of the columns of X (samples, signals) on windows of N whole
    reference periods, half overlapping: the Hann-weighted Fourier sum over each window's
    samples at each order, amplitude-corrected (``2 |sum w (x - m) exp(-i k phi)| / sum w``,
    m the weighted mean; |m| for order 0).  Returns (the mean parameter of each window,
    amplitudes (windows, orders, signals)).

    The Hann window, not a plain mean: a window's first and last samples do not fall on its
    edges in phase, and a plain mean leaks 1/(samples a window) of the strong orders into the
    weak ones (on the Duffing run-up, order 3 came out 2-200 times the harmonic-balance value;
    with Hann within 3 % where the ramp is quasi-static, tests/test_sweeps.py)."""
    cycles = phase / (2 * np.pi)
    edges = np.arange(np.floor(cycles[0]), np.floor(cycles[-1]) - N + 1, N / 2)
    X = X.reshape(len(phase), -1)
    op, rows = [], []
    for e in edges:
        sel = (cycles >= e) & (cycles < e + N)
        if sel.sum() < 4:
            continue
        ph = phase[sel]
        w = 0.5 * (1 - np.cos((ph - 2 * np.pi * e) / N))
        mean = w @ X[sel] / np.sum(w)
        # the other orders of the signal less its mean: a static mean (a train's deflection)
        # would show in the orders next to 0 through the window's main lobe
        z = np.exp(-1j * np.outer(orders, ph)) @ (w[:, None] * (X[sel] - mean)) / np.sum(w)
        a = 2 * np.abs(z)
        a[orders == 0] = np.abs(mean)
        op.append(param[sel].mean())
        rows.append(a)
    if not rows:
        return np.zeros(0), np.zeros((0, len(orders), X.shape[1]))
    return np.array(op), np.array(rows)


@dataclasses.dataclass
class OrderSpectra:
    """Order spectra along a ramp (:func:`order_spectra`): ``amplitude[i, m]`` is the
    amplitude of order ``orders[m]`` (multiples of the reference frequency, in steps of
    1 / window_periods) in window i, centred at the parameter ``param[i]``."""

    name: str
    param: np.ndarray
    orders: np.ndarray
    amplitude: np.ndarray
    window_periods: int


def order_spectra(r: Ramp, name: str, max_order: float = 4.0,
                  window_periods: int | None = None) -> OrderSpectra:
    """The order spectra of signal `name` of ramp `r` (the data of an order map and a
    waterfall): on windows of `window_periods` whole reference periods (default: the ramp's
    tracking windows), half overlapping, the Hann-windowed Fourier transform over the phase at
    orders 0, 1/N, 2/N, ... `max_order` (N = window_periods), amplitude-corrected.

    A stationary order k in a window is exact at its bin (its neighbours 1/N away show half of
    it, the Hann window's main lobe), so at whole orders these are the tracked orders of
    :func:`ramp` while the speed changes slowly; content at other orders (a resonance passing,
    a subharmonic) appears between them."""
    N = int(window_periods or r.window_periods)
    if N < 1:
        raise InputError(f"window_periods {N}: give at least 1")
    if not max_order > 0:
        raise InputError(f"max_order {max_order}: give a positive order")
    orders = np.arange(0, int(np.floor(max_order * N)) + 1) / N
    params, amp = _order_windows(r.phase, r.param, r.signal(name), orders, N)
    if not len(params):
        raise InputError(f"the ramp is shorter than one window of {N} reference periods: "
                         "ramp longer or take shorter windows")
    return OrderSpectra(name=name, param=params, orders=orders, amplitude=amp[:, :, 0],
                        window_periods=N)


#: A jump of a sweep (:func:`jumps`) is a change between two neighbouring points that
#:
#: * is at least JUMP_RATIO times each neighbouring change (not the steep end of a smooth
#:   trend: a fold's approach grows towards the jump) and JUMP_TYPICAL times the sweep's median
#:   change (not the ripple of small resonances), and that persists: the JUMP_PERSISTS points
#:   after it stay away from the level before it, those before it away from the level after
#:   it, by half the change (not a resonance peak narrower than the sweep step, which rises
#:   and falls within a few points); or
#: * where the opposite sweep is known and differs at the point before the change by more
#:   than half of it (hysteresis: two states coexist there), is at least HYSTERESIS_RATIO
#:   and HYSTERESIS_TYPICAL times those changes.
#:
#: The evidence (docs/timeint.md, "Jumps of a sweep"): on the 41-point run-up and run-down of
#: the Table 1 pair (exact model) the four jumps score 2.1-8.7 and 5.2-20 and all show
#: hysteresis, the superharmonic resonances below omega = 0.37 at most 2.4 and 4.1 and none; a
#: linear resonance (zeta 0.005-0.02) sampled at steps of 0.01-0.05 gave a false jump at
#: 22-43 % of the grid offsets without the persistence test, none with it.
JUMP_RATIO, JUMP_TYPICAL, JUMP_PERSISTS = 2.0, 5.0, 2
HYSTERESIS_RATIO, HYSTERESIS_TYPICAL = 1.5, 3.0


@dataclasses.dataclass(frozen=True)
class Jump:
    """A jump of a quasi-static sweep, between two neighbouring sweep points.

    direction: "up" (run-up: the parameter increases) or "down"; before, after: the parameter
    at the last point before the jump and at the first after it (the jump happens between);
    amplitude_before, amplitude_after: the swept amplitude there; ratio: the change over the
    larger neighbouring change; typical: the change over the sweep's median change;
    hysteresis: whether the opposite sweep's amplitude differs at `before` by more than half
    the jump (two coexisting states: None where no opposite sweep was given or it has no point
    there)."""

    direction: str
    before: float
    after: float
    amplitude_before: float
    amplitude_after: float
    ratio: float
    typical: float
    hysteresis: bool | None = None

    @property
    def change(self) -> float:
        return self.amplitude_after - self.amplitude_before

    def describe(self, what: str = "", unit: str = "", scale: float = 1.0, x=None,
                 xunit: str = "") -> str:
        """One line: "run-up: jump up between 0.833 and 0.859, max |x(t)| 2.14 -> 2.88 um,
        hysteresis ..."; `what` names the amplitude, `scale` and `unit` give its unit, `x`
        maps the parameter to another unit `xunit` shown beside it (e.g. GearModel.rpm)."""
        a, b = self.amplitude_before * scale, self.amplitude_after * scale
        # enough digits to show the change on a large mean (an absolute angle)
        digits = 6 if a == b else max(6, int(np.ceil(np.log10(max(abs(a), abs(b))
                                                              / abs(b - a)))) + 3)
        run = "run-up" if self.direction == "up" else "run-down"
        way = "up" if self.change > 0 else "down"
        where = f"between {self.before:.6g} and {self.after:.6g}"
        if x is not None:
            where += f" ({float(x(self.before)):.6g} and {float(x(self.after)):.6g} {xunit})"
        seen = {True: ", hysteresis (the other sweep differs before it)",
                False: ", no hysteresis at this step", None: ""}[self.hysteresis]
        return (f"{run}: jump {way} {where}, {what + ' ' if what else ''}{a:.{digits}g} -> "
                f"{b:.{digits}g}{' ' + unit if unit else ''}{seen}")


def jumps(values, amplitude, other=None) -> list[Jump]:
    """The jumps of one sweep: `values` (the parameter, in sweep order) and `amplitude` (the
    swept amplitude at each, e.g. the peak of an unknown); `other`: (values, amplitude) of the
    opposite sweep over the same grid, for the hysteresis test.  A change between neighbours
    is a jump when it is much larger than the local trend and than the typical change, and
    persists (JUMP_RATIO, JUMP_TYPICAL, JUMP_PERSISTS), or, where the opposite sweep shows two
    coexisting states before it, when it is larger (HYSTERESIS_RATIO, HYSTERESIS_TYPICAL).
    With one sweep only, a jump followed within JUMP_PERSISTS points by a fall of the branch
    it lands on back to the level before it reads as a resonance peak and is not reported:
    run both sweeps."""
    v = np.asarray(values, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if v.shape != a.shape or v.ndim != 1:
        raise ValueError("values and amplitude: one value each per sweep point")
    if len(v) < 3:
        return []
    direction = "up" if v[-1] > v[0] else "down"
    d = np.diff(a)
    size = np.abs(d)
    median = float(np.median(size))
    floor = 1e-9 * max(float(np.max(np.abs(a))), 1e-300)   # below: the steady state's noise
    ov = oa = None
    if other is not None:
        ov, oa = (np.asarray(x, dtype=float) for x in other)
    span = float(np.ptp(v)) or 1.0
    out = []
    for j in np.flatnonzero(size > floor):
        nb = [size[k] for k in (j - 1, j + 1) if 0 <= k < len(d)]
        ratio = size[j] / max(max(nb), floor)
        typical = size[j] / max(median, floor)
        hyst = None
        if ov is not None and ov.size:
            k = int(np.argmin(np.abs(ov - v[j])))
            if abs(ov[k] - v[j]) <= 1e-9 * span:
                hyst = bool(abs(oa[k] - a[j]) > 0.5 * size[j])
        persists = all(abs(a[i] - a[j]) >= 0.5 * size[j]
                       for i in range(j + 2, min(j + 2 + JUMP_PERSISTS, len(a)))) and \
            all(abs(a[i] - a[j + 1]) >= 0.5 * size[j]
                for i in range(max(j - JUMP_PERSISTS, 0), j))
        if (ratio >= JUMP_RATIO and typical >= JUMP_TYPICAL and persists) or (
                hyst and ratio >= HYSTERESIS_RATIO and typical >= HYSTERESIS_TYPICAL):
            out.append(Jump(direction=direction, before=float(v[j]), after=float(v[j + 1]),
                            amplitude_before=float(a[j]), amplitude_after=float(a[j + 1]),
                            ratio=float(ratio), typical=float(typical), hysteresis=hyst))
    return out


def swept_amplitude(states: Sequence[SteadyState], var: str, measure: str = "peak") -> np.ndarray:
    """The amplitude of `var` along a sweep: its peak max |var(t)| (``"peak"``), its RMS
    (``"rms"``, mean included) or the RMS of its alternating part (``"ac"``, the mean removed,
    from the harmonics)."""
    if measure == "peak":
        return np.array([s.peak[var] for s in states])
    if measure == "rms":
        return np.array([s.rms[var] for s in states])
    if measure == "ac":
        return np.array([ac_rms(s.coefficients[var]) for s in states])
    raise ValueError(f"measure {measure!r}: peak, rms or ac")


def ac_rms(coefficients) -> np.ndarray:
    """RMS of the alternating part (the mean removed) of a signal of Fourier coefficients
    [c0, c1, s1, ...] (..., 2H+1)."""
    c = np.asarray(coefficients, dtype=float)
    return np.sqrt(0.5 * np.sum(c[..., 1:] ** 2, axis=-1))


def sweep_jumps(states: Sequence[SteadyState], var: str, other: Sequence[SteadyState] = None,
                measure: str = "peak") -> list[Jump]:
    """:func:`jumps` of a sweep's states (`other`: the opposite sweep's)."""
    v = [s.value for s in states]
    o = None if not other else ([s.value for s in other], swept_amplitude(other, var, measure))
    return jumps(v, swept_amplitude(states, var, measure), other=o)


def compare(branch, states: Sequence[SteadyState], var: str | None = None, other=None,
            measure: str = "peak") -> dict:
    """Sweep points against a branch: per point, the relative distance of the alternating RMS
    (the mean removed: a large static mean would hide any difference) of `var` to that of the
    nearest *stable* branch point at the same parameter value (the RMS of a sampled period is
    spectrally accurate, unlike a sampled peak); the sweep's jumps (:func:`sweep_jumps` of
    `measure`, `other` the opposite sweep) and the branch folds."""
    from .floquet import floquet

    var = var or branch.variables[0]
    rows = []
    for s in states:
        pts = [U for U in branch.at(s.value) if floquet(branch, U).stable]
        ac = ac_rms(branch.coefficients(var, U=np.array(pts))) if pts else np.array([])
        a = float(ac_rms(s.coefficients[var]))
        d = float(np.min(np.abs(ac - a)) / max(a, 1e-300)) if ac.size else np.nan
        rows.append({"value": s.value, "peak": s.peak[var], "rms": s.rms[var], "ac_rms": a,
                     "distance": d, "periodic": s.periodic})
    return {"points": rows, "jumps": sweep_jumps(states, var, other, measure),
            "folds": [f["param"] for f in branch.folds()]}
