"""From a :class:`~anm.gears.spec.Train` to equations: one assembly, three model levels.

The train is linear except at its meshes, so it is assembled once as matrices over the
coordinates q (rotations ``th_<gear>``, and ``u_<gear>`` or ``x_<gear>, y_<gear>`` for the
lateral and planar levels):

    M q'' + C q' + K q + sum_m G_m^T f_m(G_m q, G_m q', t) = T(t)

M: inertias and masses; C: Rayleigh alpha*M, bearing, link and constant mesh dampers; K:
bearings and links (shafts, springs to the motor); G_m: the gradient of mesh m's transmission
error on its drive (and, planar, back) line of action (thesis eqs. 3-4); f_m the mesh force,
eq. 2 (backlash, stiffness k_m(t), Rayleigh beta damping in contact).  A train with no link to
the frame has a rigid rotation; its coordinate (the momentum-weighted mean rotation) is
removed, which is exact for mass-proportional damping (q = B p).  With ``dimensionless`` the
unknowns are scaled as in the thesis: lengths by half the backlash L, rotations so that R*theta
is in units of L, time by the highest natural frequency omega_r.

Two forms come from this one assembly:

* :attr:`GearModel.system` -- the equations as text in anm's language (``p' = v``, ``v' = ...``)
  with the smoothed contact (eq. 25/32: ``deadzone``, ``smooth_max``/``smooth_min`` per flank)
  and the transmission errors ``d_<mesh>`` as unknowns: harmonic balance + ANM continue it,
  the recast is automatic; ``exact=True`` in :mod:`anm.timeint` integrates its exact twin.
* :meth:`GearModel.ode` -- the exact non-smooth model for time integration, written directly
  in JAX from the matrices: piecewise backlash, contact-side switching between the drive and
  back lines of action, squeeze force (eqs. 5-7), load-dependent mesh and bearing stiffness
  tables, torques and motor fluctuations in Hz with start times.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np

from ..errors import InputError
from ..system import System
from .spec import GROUND, Train


def _num(v: float) -> str:
    return repr(float(v))


def _lin(coef: dict[str, float], tol: float = 1e-15) -> str:
    """Text of a linear combination sum c_k * name_k (terms below tol*max dropped)."""
    big = max((abs(c) for c in coef.values()), default=0.0)
    parts = []
    for n, c in coef.items():
        if abs(c) <= tol * big or c == 0.0:
            continue
        parts.append(("- " if c < 0 else "+ ") + (f"{_num(abs(c))}*{n}" if abs(c) != 1 else n))
    if not parts:
        return "0"
    s = " ".join(parts)
    return s[2:] if s.startswith("+ ") else "-" + s[2:]


@dataclasses.dataclass
class GearModel:
    """A train's assembled model (see the module docstring).  Build with :func:`model`."""

    train: Train
    level: str
    coords: list[str]            # full coordinates q
    reduced: list[str]           # coordinates p kept (q = B p); velocities v_<name>
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    S: np.ndarray                # scales of q (q = S B p_bar)
    G: dict                      # mesh name -> (G_drive, G_back)  rows over q
    L: float                     # length scale [m] (1 if dimensional)
    omega_r: float               # time scale [rad/s] (1 if dimensional)
    orders: dict                 # mesh name -> harmonic of the fundamental
    fundamental_order: Fraction  # fundamental frequency over the reference shaft speed
    equations: System = None     # the smoothed equations (time-only excitations left out)
    hbm_issues: tuple = ()       # why harmonic balance cannot take this train as it is

    @property
    def system(self) -> System:
        """The smoothed equations as an :class:`anm.System`, for harmonic balance + ANM and
        for smoothed time integration."""
        if self.hbm_issues:
            raise InputError("; ".join(self.hbm_issues), source=self.train.source)
        return self.equations

    # ---- units ---------------------------------------------------------------------------
    def omega(self, rpm) -> np.ndarray:
        """The continuation parameter omega at reference shaft speed(s) `rpm`."""
        return np.asarray(rpm) * 2 * np.pi / 60 * float(self.fundamental_order) / self.omega_r

    def rpm(self, omega) -> np.ndarray:
        """Reference shaft speed [rpm] at omega."""
        return np.asarray(omega) * self.omega_r / float(self.fundamental_order) * 60 / (2 * np.pi)

    def scale(self, name: str) -> float:
        """Physical value per unit of unknown `name` (m, rad; velocities m/s, rad/s)."""
        if name.startswith("d_") or name.startswith("b_"):
            return self.L
        if name.startswith("v_"):
            return self.S[self.coords.index(name[2:])] * self.omega_r
        return self.S[self.coords.index(name)]

    def drag(self) -> dict:
        """gear -> c_g: Rayleigh alpha*J acts on the absolute speed, so the nominal rotation
        gives the drag torque c_g * omega on each gear (eqs. 1, 46),
        c_g = -alpha J_g ratio_g omega_r / fundamental (empty without alpha)."""
        tr = self.train
        if not tr.alpha:
            return {}
        ratios = tr.speed_ratios()
        return {g: -tr.alpha * gear.inertia * float(ratios[g]) * self.omega_r
                / float(self.fundamental_order) for g, gear in tr.gears.items()}

    @property
    def meshes(self) -> list[str]:
        return [m.name for m in self.train.meshes]

    # ---- physical signals from a solution -----------------------------------------------
    def physical(self, signals: dict) -> dict:
        """q(t), q'(t) [SI] and the transmission errors from reduced signals ``{p, v_p}``
        (arrays of samples in the dimensionless time of the model)."""
        p = np.array([signals[n] for n in self.reduced])
        v = np.array([signals["v_" + n] for n in self.reduced])
        SB = self.S[:, None] * self.B
        q, qd = SB @ p, SB @ v * self.omega_r
        out = {"q": q, "qd": qd}
        for m, (gd, gb) in self.G.items():
            out["d_" + m] = gd @ q
            out["b_" + m] = gb @ q
        return out

    def modes(self) -> dict:
        """Linear modes at mean mesh stiffness, teeth in contact on the drive flank.

        Returns ``{"frequency": Hz (ascending, rigid modes 0), "shapes": columns over
        `coords`, rotations scaled by base radius (R*theta, fig. 47), each normalised to unit
        largest entry}``."""
        from scipy.linalg import eigh

        Km = self.K.copy()
        for mesh in self.train.meshes:
            gd = self.G[mesh.name][0]
            Km += mesh.mean * np.outer(gd, gd)
        w2, V = eigh(Km, self.M)
        w2 = np.where(np.abs(w2) < 1e-9 * np.max(np.abs(w2)), 0.0, w2)
        f = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
        radius = np.array([self.train.gears[c[3:]].base_radius if c.startswith("th_") else 1.0
                           for c in self.coords])
        shapes = V * radius[:, None]
        shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
        return {"frequency": f, "shapes": shapes, "coords": list(self.coords)}

    def stiffest_eigenvalues(self) -> np.ndarray:
        """The eigenvalues [1/s] of the train linearised at its stiffest: every mesh in contact
        (planar: on both flanks' lines of action) at its peak stiffness over the mesh cycle (a load table's largest
        entry) with the Rayleigh beta damping of that stiffness, the squeeze film at its floor
        gap (eq. 7), bearings at their table's largest tangent stiffness.  They bound the rates of the
        exact and the smoothed model: an explicit integrator's step follows from them
        (:meth:`ode`'s ``max_step``, :func:`anm.timeint.max_rk4_step`)."""
        from .exact import mesh_stiffness

        tr = self.train
        K, C = self.K.copy(), self.C.copy()
        phase = np.linspace(0.0, 2 * np.pi, 721)
        for mesh in tr.meshes:
            if mesh.load_table is not None:    # k(compression, mesh position)
                k = _tangent(mesh.load_table["te"], mesh.load_table["stiffness"])
            else:
                k = float(np.max(np.abs(mesh_stiffness(self, mesh, phase))))
            c = tr.beta * k
            if mesh.squeeze is not None:
                sq = mesh.squeeze
                c += (12 * math.pi * sq["viscosity"] * sq["thickness"]
                      * (sq["radius"] / 2e-6) ** 1.5)
            # one flank in contact at a time; planar: each on its own line of action
            for g in self.G[mesh.name][:2 if self.level == "planar" else 1]:
                K += k * np.outer(g, g)
                C += c * np.outer(g, g)
        ix = {c: i for i, c in enumerate(self.coords)}
        for name, gear in tr.gears.items():
            if gear.bearing_table is None or self.level == "torsional":
                continue
            extra = _tangent(*gear.bearing_table) - gear.bearing_stiffness
            for c in ([f"u_{name}"] if self.level == "lateral" else [f"x_{name}", f"y_{name}"]):
                K[ix[c], ix[c]] += max(extra, 0.0)
        n = len(self.coords)
        Minv = np.linalg.inv(self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
        return np.linalg.eigvals(A)

    # ---- the exact model -------------------------------------------------------------------
    def ode(self, exact: bool = True):
        """The model for :mod:`anm.timeint` (``steady_state``, ``sweep``, ``ramp`` take it in
        place of a system).  ``exact=False`` is the smoothed natural form of :attr:`system`
        (``anm.timeint.ode(model.system)``), ``exact=True`` the exact model; both with
        ``max_step``, the RK4 step the train's fastest modes allow
        (:meth:`stiffest_eigenvalues`)."""
        from ..timeint import max_rk4_step
        from ..timeint import ode as natural_ode

        if not exact:
            o = natural_ode(self.system)
        else:
            from .exact import exact_ode

            o = exact_ode(self)
        # the fastest modes bound the RK4 step, in the model's time (tau = omega_r t)
        step = max_rk4_step(self.stiffest_eigenvalues()) * self.omega_r
        return dataclasses.replace(o, max_step=step)

    def sample(self, branch, U, n: int = 1024) -> tuple[dict, np.ndarray, dict]:
        """(signals, t, parameters) of branch point U: every unknown over one period, n samples
        (model time), and the parameter values there."""
        from ..branch import synthesize

        params = dict(self.equations.parameters)
        params[branch.parameter] = float(U[-1])
        omega = params["omega"]
        tau = 2 * np.pi * np.arange(n) / n
        sig = {v: synthesize(branch.coefficients(v, U), tau) for v in branch.variables}
        return sig, tau * branch.period / omega, params

    def power_balance(self, branch, U, n: int = 2048) -> dict:
        """Mean input and dissipated power [W] over one period of branch point U (smoothed
        model): input = external torques and motor motion (T.q') + the parametric variation of
        the mesh stiffness (k'(t) Phi(delta)); dissipated = q'.C.q' + beta k H delta'^2.
        They balance on a periodic solution."""
        from .exact import forcing, mesh_stiffness, smooth_parts

        signals, t, params = self.sample(branch, U, n)
        ph = self.physical(signals)
        q, qd = ph["q"], ph["qd"]
        omega = params["omega"]
        phase = omega * t
        T = forcing(self, t, phase, params, exact=False)
        p_in = np.mean(np.sum(T * qd, axis=0))
        p_diss = np.mean(np.einsum("it,ij,jt->t", qd, self.C, qd))
        dphase = omega * self.omega_r     # d(phase)/dt in physical time
        for mesh in self.train.meshes:
            k, kdot = mesh_stiffness(self, mesh, phase, derivative=True)
            kdot = kdot * dphase
            for flank, g in zip(("drive", "back"), self.G[mesh.name]):
                if self.level != "planar" and flank == "back":
                    continue
                Phi, _, H = smooth_parts(self, mesh, g @ q, params["eta"], flank)
                p_in += np.mean(kdot * Phi)
                p_diss += np.mean(self.train.beta * k * H * (g @ qd) ** 2)
        return {"input": float(p_in), "dissipated": float(p_diss)}


# --------------------------------------------------------------------------------------------


def _tangent(x, k) -> float:
    """The largest |d(k(x) x)/dx| of a stiffness table k(x) interpolated linearly in x (rows
    of `k` over `x`, columns: other arguments, e.g. the mesh position)."""
    x = np.asarray(x, dtype=float)
    k = np.asarray(k, dtype=float).reshape(len(x), -1)
    slope = np.diff(k, axis=0) / np.diff(x)[:, None]     # linear pieces: extremes at their ends
    ends = (k[:-1] + slope * x[:-1, None], k[1:] + slope * x[1:, None])
    return float(max(np.max(np.abs(k)), *(np.max(np.abs(e), initial=0.0) for e in ends)))


def model(train: Train, level: str | None = None, *, dimensionless: bool | None = None,
          harmonics: int | None = None, fundamental: str | None = None) -> GearModel:
    """Assemble `train` at `level` (default: the train's ``model``) and write its equations."""
    level = level or train.model
    if level not in ("torsional", "lateral", "planar"):
        raise InputError(f"unknown model level {level!r}: torsional, lateral or planar")
    dimensionless = train.dimensionless if dimensionless is None else dimensionless
    fundamental = fundamental or train.fundamental
    gears = train.gears
    coords: list[str] = []
    for g in gears:
        coords.append(f"th_{g}")
        if level == "lateral":
            coords.append(f"u_{g}")
        elif level == "planar":
            coords += [f"x_{g}", f"y_{g}"]
    n = len(coords)
    ix = {c: i for i, c in enumerate(coords)}
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for g, gear in gears.items():
        M[ix[f"th_{g}"], ix[f"th_{g}"]] = gear.inertia
        trans = {"lateral": [f"u_{g}"], "planar": [f"x_{g}", f"y_{g}"]}.get(level, [])
        for c in trans:
            M[ix[c], ix[c]] = gear.mass
            if gear.bearing_stiffness is None:
                raise InputError(f"gear {g!r} has no bearing stiffness: the {level} model needs "
                                 "`bearing: {stiffness: ..., damping: ...}`",
                                 source=train.source, line=train.lines.get(f"gears.{g}"))
            K[ix[c], ix[c]] += gear.bearing_stiffness
            C[ix[c], ix[c]] += gear.bearing_damping
    C += train.alpha * M
    # lateral: one translation per gear along its (common) line of action
    if level == "lateral":
        dirs: dict[str, float] = {}
        for mesh in train.meshes:
            for g in mesh.gears:
                if g in dirs and abs(dirs[g] - mesh.drive) > 1e-9:
                    raise InputError(f"gear {g!r} meshes along two lines of action ({dirs[g]:g} "
                                     f"and {mesh.drive:g} deg): the lateral model has one "
                                     "translation per gear; use model: planar",
                                     source=train.source)
                dirs[g] = mesh.drive
    G = {}
    ratios = train.speed_ratios()
    for mesh in train.meshes:
        i, j = mesh.gears
        # the drive flank is the one that carries power from gears[0] to gears[1] under the
        # nominal rotation: its sign follows the driving gear's direction of rotation
        s = (1.0 if mesh.drive_side == "front" else -1.0) * (1.0 if ratios[i] > 0 else -1.0)
        rows = []
        for angle, ny in ((mesh.drive, 1.0), (mesh.back, -1.0)):
            g = np.zeros(n)
            g[ix[f"th_{i}"]] = gears[i].base_radius
            g[ix[f"th_{j}"]] = gears[j].base_radius
            if level == "lateral":
                g[ix[f"u_{i}"]], g[ix[f"u_{j}"]] = -1.0, 1.0
            elif level == "planar":
                a = math.radians(angle)
                nx, nyy = (math.sin(a), math.cos(a)) if ny > 0 else (-math.sin(a), math.cos(a))
                g[ix[f"x_{i}"]], g[ix[f"y_{i}"]] = -nx, -nyy
                g[ix[f"x_{j}"]], g[ix[f"y_{j}"]] = nx, nyy
            rows.append(s * g)
        if level != "planar":
            rows[1] = rows[0]
        G[mesh.name] = tuple(rows)
        C += mesh.damping * np.outer(rows[0], rows[0])
    for ln in train.links:
        g = np.zeros(n)
        g[ix[f"th_{ln.gears[0]}"]] = 1.0
        if ln.gears[1] != GROUND:
            g[ix[f"th_{ln.gears[1]}"]] = -1.0
        K += ln.stiffness * np.outer(g, g)
        C += ln.damping * np.outer(g, g)
    # rigid modes: the null space of the structure (links, bearings and meshes)
    Ks = K.copy()
    for gd, gb in G.values():
        Ks += np.outer(gd, gd) * np.max(np.abs(K) + 1) + np.outer(gb, gb) * np.max(np.abs(K) + 1)
    Ms = np.sqrt(np.diag(M))
    A = Ks / np.outer(Ms, Ms)
    w, V = np.linalg.eigh(A)
    null = V[:, np.abs(w) < 1e-10 * np.max(np.abs(w))] / Ms[:, None]
    keep = list(range(n))
    B = np.eye(n)
    if null.shape[1]:
        Cn = C @ null - train.alpha * M @ null
        if np.max(np.abs(Cn)) > 1e-9 * max(np.max(np.abs(C @ null)), 1e-300):
            raise InputError("the train turns freely (no link to the motor) and its damping is "
                             "not mass-proportional, so its rigid rotation does not decouple: "
                             "add a link to the motor or use Rayleigh `damping: {alpha}`",
                             source=train.source)
        An = null.T @ M                       # r x n: momentum of the rigid modes
        drop = []
        for r_ in range(An.shape[0]):         # eliminate the best-conditioned rotations
            cand = [k for k in reversed(range(n)) if coords[k].startswith("th_") and k not in drop]
            drop.append(max(cand, key=lambda k: abs(An[r_, k]) * M[k, k] ** -0.5))
        keep = [k for k in range(n) if k not in drop]
        B = np.zeros((n, len(keep)))
        B[keep, range(len(keep))] = 1.0
        B[drop, :] = -np.linalg.solve(An[:, drop], An[:, keep])
    reduced = [coords[k] for k in keep]
    # scaling
    L = min(m.backlash for m in train.meshes) / 2 if dimensionless else 1.0
    S = np.array([L / gears[c[3:]].base_radius if c.startswith("th_") else L for c in coords]) \
        if dimensionless else np.ones(n)
    SB = S[:, None] * B
    Mr = SB.T @ M @ SB
    if dimensionless:
        Km = SB.T @ K @ SB
        for mesh in train.meshes:
            gd = G[mesh.name][0] @ SB
            Km += mesh.mean * np.outer(gd, gd)
        omega_r = float(np.sqrt(np.max(np.linalg.eigvalsh(np.linalg.solve(Mr, Km)).real)))
    else:
        omega_r = 1.0
    # frequencies: orders of the reference shaft speed, then of the fundamental
    orders_ref = {m.name: train.mesh_order(m) for m in train.meshes}
    base = orders_ref[train.meshes[0].name] if fundamental == "mesh" else Fraction(1)
    gm = GearModel(train=train, level=level, coords=coords, reduced=reduced, M=M, C=C, K=K, B=B,
                   S=S, G=G, L=L, omega_r=omega_r, orders={}, fundamental_order=base)
    harm = {}
    for name, o in orders_ref.items():
        h = o / base
        if h.denominator != 1:
            raise InputError(f"mesh {name}: its frequency is {h} times the fundamental, not a "
                             "whole multiple; choose `speed.gear` or `fundamental: shaft` so "
                             "that every excitation is a harmonic", source=train.source)
        harm[name] = int(h)
    gm.orders = harm
    gm.equations = _system(gm, harmonics or train.harmonics)
    return gm


def _order_harmonic(gm: GearModel, order: Fraction, what: str, issues: list) -> int | None:
    """The harmonic of the fundamental an excitation of `order` is, or None (with the reason
    added to `issues`: harmonic balance refuses it, time integration takes it)."""
    h = order / gm.fundamental_order
    if h.denominator != 1:
        issues.append(f"{what}: order {order} is not a whole multiple of the fundamental "
                      f"(order {gm.fundamental_order}); harmonic balance needs harmonics: use "
                      "`fundamental: shaft` or another reference gear")
        return None
    return int(h)


def _system(gm: GearModel, harmonics: int) -> System:
    """The smoothed equations as an :class:`anm.System`."""
    tr = gm.train
    SB = gm.S[:, None] * gm.B
    W = np.linalg.solve(SB.T @ gm.M @ SB, SB.T) / gm.omega_r**2      # n_p x n
    P = [f"{c}" for c in gm.reduced]
    V = [f"v_{c}" for c in gm.reduced]
    Kp = W @ gm.K @ SB
    Cp = W @ gm.C @ SB * gm.omega_r
    L = gm.L
    params = {"omega": float(gm.omega(tr.rpm[0])), "eta": tr.smoothing}
    forcing_terms = [[] for _ in P]   # per v-equation: text terms of W T(t)
    issues = []

    def add_forcing(w, text):         # the generalized force w * (text) on every v-equation
        for k in range(len(P)):
            if w[k] != 0:
                forcing_terms[k].append(f"{_num(w[k])}*{text}")

    ix = {c: i for i, c in enumerate(gm.coords)}
    hz = []        # the frequency [Hz] of the excitations given in Hz (one: a two-torus)

    def second(f, what) -> bool:
        """An excitation at `f` Hz, unrelated to the speed: the second base frequency omega2
        of a quasi-periodic balance (anm.torus; `start` times are a transient's, the balance
        is the steady state with the excitation on).  Only one such frequency is balanced."""
        if hz and abs(hz[0] - f) > 1e-12 * f:
            issues.append(f"{what}: a second frequency in Hz ({f:g} besides {hz[0]:g}): the "
                          "balance takes one frequency unrelated to the speed (a two-torus); "
                          "give the others as orders, or integrate in time")
            return False
        if not hz:
            hz.append(float(f))
            params["omega2"] = 2 * math.pi * float(f) / gm.omega_r
        return True

    for tq in tr.torques:
        pname = f"T_{tq.gear}"
        params[pname] = tq.mean
        if tq.slope:
            issues.append(f"torque on {tq.gear}: a ramp (`slope`) is for time integration only "
                          "(harmonic balance needs a periodic excitation)")
        w = W[:, ix[f"th_{tq.gear}"]]
        osc = ""
        if tq.amplitude:
            ph = math.radians(tq.phase)
            a = tq.amplitude
            if tq.order is None:       # a frequency in Hz: the second base frequency omega2
                if not second(tq.frequency, f"torque on {tq.gear}"):
                    continue
                osc = (f" + {_num(a * math.cos(ph))}*sin(omega2*t)"
                       f" + {_num(a * math.sin(ph))}*cos(omega2*t)")
            else:
                h = _order_harmonic(gm, tq.order, f"torque on {tq.gear}", issues)
                if h is None:
                    continue
                osc = (f" + {_num(a * math.cos(ph))}*sin({h}*omega*t)"
                       f" + {_num(a * math.sin(ph))}*cos({h}*omega*t)")
        add_forcing(w, f"({pname}{osc})")
    for g, c in gm.drag().items():
        add_forcing(W[:, ix[f"th_{g}"]] * c, "omega")
    for ln in tr.links:
        if ln.motion is None:
            continue
        mo = ln.motion
        if mo["order"] is None:      # theta_p'' = A sin(Wf t), Wf = 2 pi f: omega2 = Wf/omega_r
            if not second(mo["frequency"], f"link {ln.gears[0]}-{GROUND}"):
                continue
            A, Wf = mo["acceleration"], 2 * math.pi * mo["frequency"]
            add_forcing(W[:, ix[f"th_{ln.gears[0]}"]],
                        f"(-{_num(ln.stiffness * A / Wf**2)}*sin(omega2*t)"
                        f" - {_num(ln.damping * A / Wf)}*cos(omega2*t))")
            continue
        h = _order_harmonic(gm, mo["order"], "motor motion", issues)
        if h is None:
            continue
        # theta_p = -A/W^2 sin(W t), W = h*omega*omega_r (physical), theta_p' = -A/W cos(W t)
        A = mo["acceleration"]
        w = W[:, ix[f"th_{ln.gears[0]}"]]
        wr = gm.omega_r
        term = (f"(-{_num(ln.stiffness * A / wr**2 / h**2)}/omega**2*sin({h}*omega*t)"
                f" - {_num(ln.damping * A / wr / h)}/omega*cos({h}*omega*t))")
        add_forcing(w, term)
    equations: dict[str, str] = {}
    mesh_force = {}   # mesh -> (text of f_drive/L, text of f_back/L, G rows over p)
    for mesh in tr.meshes:
        h = mesh.backlash / 2 / L
        gd, gb = (g @ SB / L for g in gm.G[mesh.name])
        harm = gm.orders[mesh.name]
        kt = [_num(mesh.mean)]
        ph = math.radians(mesh.phase)
        for j, (c, s) in enumerate(zip(mesh.cos, mesh.sin), start=1):
            # cos(j (h w t - ph)), sin(j (h w t - ph)) expanded
            cc = c * math.cos(j * ph) - s * math.sin(j * ph)
            ss = c * math.sin(j * ph) + s * math.cos(j * ph)
            if cc:
                kt.append(f"{_num(mesh.mean * cc)}*cos({j * harm}*omega*t)")
            if ss:
                kt.append(f"{_num(mesh.mean * ss)}*sin({j * harm}*omega*t)")
        k = "(" + " + ".join(kt).replace("+ -", "- ") + ")"
        d = f"d_{mesh.name}"
        e = f"2*eta*{_num(h)}"
        rate_d = _lin({v: c for v, c in zip(V, gd)})
        if gm.level == "planar":
            b = f"b_{mesh.name}"
            fd = f"{k}*smooth_max({d} - {_num(h)}, 0, {e})"
            fb = f"{k}*smooth_min({b} + {_num(h)}, 0, {e})"
            if tr.beta:
                rate_b = _lin({v: c for v, c in zip(V, gb)})
                bw = _num(tr.beta * gm.omega_r)
                fd += f" + {bw}*{k}*({rate_d})*(1 + smooth_sign({d} - {_num(h)}, {e}))/2"
                fb += f" + {bw}*{k}*({rate_b})*(1 - smooth_sign({b} + {_num(h)}, {e}))/2"
            mesh_force[mesh.name] = [(fd, gd), (fb, gb)]
        else:
            fd = f"{k}*deadzone({d}, {_num(h)}, eta*{_num(h)})"
            if tr.beta:
                bw = _num(tr.beta * gm.omega_r)
                fd += (f" + {bw}*{k}*({rate_d})*(2 + smooth_sign({d} - {_num(h)}, {e})"
                       f" - smooth_sign({d} + {_num(h)}, {e}))/2")
            mesh_force[mesh.name] = [(fd, gd)]
    for kq, (p, v) in enumerate(zip(P, V)):
        equations[p] = f"{p}' = {v}"
        terms = [_lin({**{vv: -Cp[kq, j] for j, vv in enumerate(V)},
                       **{pp: -Kp[kq, j] for j, pp in enumerate(P)}})]
        terms += forcing_terms[kq]
        equations[v] = f"{v}' = " + " + ".join(t for t in terms if t != "0").replace("+ -", "- ")
    # mesh forces f = L * (text) [N]: generalized force W G_q^T f on each v-equation
    for mesh in tr.meshes:
        rows = gm.G[mesh.name] if gm.level == "planar" else gm.G[mesh.name][:1]
        for (text, _), gq in zip(mesh_force[mesh.name], rows):
            wg = W @ gq * L
            for kq, v in enumerate(V):
                if abs(wg[kq]) > 1e-15 * np.max(np.abs(wg)):
                    equations[v] += f" - {_num(wg[kq])}*({text})"
    for mesh in tr.meshes:
        gd, gb = (g @ SB / L for g in gm.G[mesh.name])
        equations[f"d_{mesh.name}"] = f"0 = d_{mesh.name} - ({_lin(dict(zip(P, gd)))})"
        if gm.level == "planar":
            equations[f"b_{mesh.name}"] = f"0 = b_{mesh.name} - ({_lin(dict(zip(P, gb)))})"
    guess = _static_guess(gm, params, W)
    settings = {"parameter": "omega", "start": float(gm.omega(tr.rpm[0])),
                "end": float(gm.omega(tr.rpm[1]))}
    settings.update(_rpm_settings(gm, dict(tr.continuation or {})))
    units = (f"lengths in units of L = {L:.6g} m (half the backlash), rotations as R*theta/L, "
             f"time tau = {gm.omega_r:.6g} rad/s * t" if L != 1.0 else "SI units")
    desc = (f"{tr.description.strip()}\n[{gm.level} model of train {tr.name}, generated by "
            f"anm.gears: {units}; omega = reference shaft speed"
            f"{' x ' + str(gm.fundamental_order) if gm.fundamental_order != 1 else ''}"
            f"{' / omega_r' if L != 1.0 else ''}; d_<mesh> = transmission error. Mesh stiffness: "
            + "; ".join(f"{m.name}: {m.stiffness_source}" for m in tr.meshes) + "]")
    gm.hbm_issues = tuple(issues)
    data = {"name": tr.name, "description": desc.strip(), "parameters": params,
            "equations": equations, "harmonics": harmonics, "continuation": settings,
            "initial_guess": guess, "units": physical_units(gm)}
    if hz:
        data["quasi_periodic"] = {"frequency": "omega2", "harmonics": tr.harmonics2}
        data["description"] += (f" [quasi-periodic: omega2 = 2 pi {hz[0]:g} Hz / omega_r, the "
                                "frequency of the excitation given in Hz]")
    system = System.from_dict(data, source=tr.source)
    # the train file it came from, stored in result files (model_of_branch finds it there),
    # unless the train was changed after reading it (dataclasses.replace keeps the old text)
    object.__setattr__(system, "subsystem_text", tr.text if _as_read(tr) else None)
    return system


def _as_read(tr: Train) -> bool:
    """Whether `tr` is the train its text describes."""
    if not tr.text:
        return False
    from ..system import load_yaml
    from .spec import train_from_dict

    try:
        data, lines = load_yaml(tr.text, tr.source or "<train>")
        return train_from_dict(data, source=tr.source, text=tr.text, lines=lines) == tr
    except InputError:
        return False


def parameter_label(name: str) -> str | None:
    """An axis label with its unit for a parameter of a generated train system: ``T_<gear>``
    (the mean torque on a gear, N m, as the train file gives it) and ``eta`` (the smoothing,
    relative to half the backlash); None for the others (omega: the speed, in rpm by the
    system's units)."""
    if name.startswith("T_"):
        return f"mean torque on {name[2:]} [N m]"
    if name == "eta":
        return "smoothing eta (relative to half the backlash) [-]"
    return None


def physical_units(gm: GearModel) -> dict:
    """The physical units of the generated system (the ``units`` of :mod:`anm.units`): speed
    in rpm of the reference gear, time in s, transmission errors and translations in um,
    rotations in rad, their rates in rad/s and m/s (as anm.plot.train_units); the
    transmission errors are shown."""
    tr = gm.train
    quantities = {}
    for c in gm.reduced:
        gear = c.split("_", 1)[1]
        if c.startswith("th_"):
            quantities[c] = {"unit": "rad", "scale": float(gm.scale(c)),
                             "label": f"vibratory rotation of {gear}"}
            quantities["v_" + c] = {"unit": "rad/s", "scale": float(gm.scale("v_" + c)),
                                    "label": f"vibratory rotation speed of {gear}"}
        else:
            axis = c.split("_", 1)[0]
            quantities[c] = {"unit": "um", "scale": float(gm.scale(c)) * 1e6,
                             "label": f"{axis} displacement of {gear}"}
            quantities["v_" + c] = {"unit": "m/s", "scale": float(gm.scale("v_" + c)),
                                    "label": f"{axis} velocity of {gear}"}
    for m in tr.meshes:
        quantities[f"d_{m.name}"] = {"unit": "um", "scale": float(gm.L) * 1e6,
                                     "label": f"transmission error {'-'.join(m.gears)}"}
        if gm.level == "planar":
            quantities[f"b_{m.name}"] = {
                "unit": "um", "scale": float(gm.L) * 1e6,
                "label": f"back-flank transmission error {'-'.join(m.gears)}"}
    return {"speed": {"unit": "rpm", "scale": float(gm.rpm(1.0)),
                      "label": f"speed of {tr.speed_gear}"},
            "time": {"unit": "s", "scale": 1.0 / float(gm.omega_r)},
            "unknowns": quantities, "show": [f"d_{m.name}" for m in tr.meshes], "norm": "rms"}


def _rpm_settings(gm: GearModel, settings: dict) -> dict:
    """A train's `continuation` settings with `start` and `end` given in rpm (``3000rpm``)
    converted to omega; bare numbers are omega."""
    from ..units import split_value

    for key in ("start", "end"):
        v = settings.get(key)
        if isinstance(v, str):
            parsed = split_value(v)
            if parsed is None or parsed[1].lower() != "rpm":
                raise InputError(f"`continuation.{key}` {v!r}: give a speed such as 3000rpm "
                                 "(or omega as a bare number; `speed.rpm` sets the range too)",
                                 source=gm.train.source,
                                 line=gm.train.lines.get(f"continuation.{key}"))
            settings[key] = float(gm.omega(parsed[0]))
    return settings


def _static_guess(gm: GearModel, params, W) -> dict:
    """Mean values: the static deflection under the mean torques, drive flanks in contact."""
    tr = gm.train
    SB = gm.S[:, None] * gm.B
    n_p = SB.shape[1]
    Kp = SB.T @ gm.K @ SB
    f = np.zeros(n_p)
    ix = {c: i for i, c in enumerate(gm.coords)}
    for tq in tr.torques:
        f += SB[ix[f"th_{tq.gear}"]] * tq.mean
    for g, c in gm.drag().items():    # the drag of the nominal rotation at the start speed
        f += SB[ix[f"th_{g}"]] * c * params["omega"]
    sides = {m.name: 1.0 for m in tr.meshes}
    p = np.zeros(n_p)
    for _ in range(4):   # pick the loaded flank of each mesh, then solve again
        Km, fm = Kp.copy(), f.copy()
        for m in tr.meshes:
            g = gm.G[m.name][0] @ SB
            Km += m.mean * np.outer(g, g)
            fm += m.mean * g * sides[m.name] * m.backlash / 2
        try:
            p = np.linalg.solve(Km, fm)
        except np.linalg.LinAlgError:
            break
        new = {m.name: (1.0 if gm.G[m.name][0] @ SB @ p >= 0 else -1.0) for m in tr.meshes}
        if new == sides:
            break
        sides = new
    guess = {c: float(v) for c, v in zip(gm.reduced, p)}
    for m in tr.meshes:
        guess[f"d_{m.name}"] = float(gm.G[m.name][0] @ SB @ p / gm.L)
        if gm.level == "planar":
            guess[f"b_{m.name}"] = float(gm.G[m.name][1] @ SB @ p / gm.L)
    return guess
