"""The exact (non-smooth) geartrain model for time integration, in JAX, and the pieces of the
smoothed one that the power balance needs.

The exact model follows thesis ch. 2: eq. 2 (backlash, Rayleigh beta damping only in contact),
eqs. 3-4 (planar: the drive and back flanks act along their own lines of action), eqs. 5-7
(squeeze force of the lubricant while the teeth approach inside the backlash; the meatus height
is the gap to the approached flank, floored at 1e-6 m as eq. 7 does), a load-dependent mesh
stiffness k(delta, mesh position) from a 2-D table, bearing stiffness k(|u|) from a 1-D table,
torques and motor fluctuations given in Hz, and start times.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import jaxconfig  # noqa: F401  (float64, the compilation cache)


def mesh_stiffness(gm, mesh, phase, derivative=False, xp=np):
    """k_m at fundamental phase(s) `phase` (and dk/dphase)."""
    h = gm.orders[mesh.name]
    ph = math.radians(mesh.phase)
    k = 1.0
    dk = 0.0
    for j, (c, s) in enumerate(zip(mesh.cos, mesh.sin), start=1):
        a = j * (h * phase - ph)
        k = k + c * xp.cos(a) + s * xp.sin(a)
        dk = dk + j * h * (-c * xp.sin(a) + s * xp.cos(a))
    return (mesh.mean * k, mesh.mean * dk) if derivative else mesh.mean * k


def _F(s, e, xp=np):
    """Antiderivative of sqrt(s^2 + e^2)."""
    r = xp.sqrt(s * s + e * e)
    return (s * r + e * e * xp.arcsinh(s / e)) / 2


def smooth_parts(gm, mesh, delta, eta, flank):
    """(Phi, g, H) of the smoothed contact on `flank` at physical delta [m]: the force per unit
    stiffness g (eq. 25 / smooth_max, smooth_min), its potential Phi (dPhi/ddelta = g) and the
    in-contact weight H of the beta damping."""
    h = mesh.backlash / 2
    e = 2 * eta * h

    def ss(s):
        return s / np.sqrt(s * s + e * e)

    if gm.level != "planar":
        x = delta
        g = x + (np.sqrt((x - h) ** 2 + e * e) - np.sqrt((x + h) ** 2 + e * e)) / 2
        Phi = x * x / 2 + (_F(x - h, e) - _F(x + h, e)) / 2
        H = (2 + ss(x - h) - ss(x + h)) / 2
        return Phi, g, H
    if flank == "drive":
        s = delta - h
        return (s * s / 2 + _F(s, e)) / 2, (s + np.sqrt(s * s + e * e)) / 2, (1 + ss(s)) / 2
    s = delta + h
    return (s * s / 2 - _F(s, e)) / 2, (s - np.sqrt(s * s + e * e)) / 2, (1 - ss(s)) / 2


def flanks(gm) -> tuple[str, ...]:
    """The flanks with a line of action of their own: both in the planar model; one line in
    the torsional and lateral models, whose "drive" flank carries both sides of the backlash."""
    return ("drive", "back") if gm.level == "planar" else ("drive",)


def flank_force(gm, mesh, flank, k, delta, rate, eta=None, exact=False):
    """The force [N] `mesh` transmits on `flank`'s line of action (positive on the drive
    flank) at stiffness k [N/m], deflection delta [m] and its rate [m/s] along that line:
    the contact past the backlash, smoothed as harmonic balance solves it (:func:`smooth_parts`
    at smoothing `eta`) or, with `exact`, on or off exactly (thesis eq. 2), with the Rayleigh
    beta damping in contact; plus the constant mesh damping c_m delta' on the drive line.
    Every mesh force of anm.gears (spectra, bearing forces, the dynamic factor) is this one."""
    tr = gm.train
    if exact:
        h = mesh.backlash / 2
        f = 0.0
        if flank == "drive":
            f = np.where(delta > h, k * (delta - h) + tr.beta * k * rate, 0.0)
        if flank == "back" or gm.level != "planar":
            f = f + np.where(delta < -h, k * (delta + h) + tr.beta * k * rate, 0.0)
    else:
        _, g, H = smooth_parts(gm, mesh, delta, eta, flank)
        f = k * g + tr.beta * k * H * rate
    return f + mesh.damping * rate if flank == "drive" else f


def forcing(gm, t, phase, params, exact=True, xp=np):
    """Generalized external forces over q [N, N m] at model time(s) t (phase: fundamental
    phase): torques and the forces of links to a moving motor.  ``exact=False`` is the
    harmonic-balance form (no start times)."""
    tr = gm.train
    n = len(gm.coords)
    ix = {c: i for i, c in enumerate(gm.coords)}
    t_phys = t / gm.omega_r
    rows = [0.0 * phase for _ in range(n)]
    omega = params["omega"]
    for tq in tr.torques:
        i = ix[f"th_{tq.gear}"]
        val = params[f"T_{tq.gear}"] + 0.0 * phase
        if tq.amplitude:
            if tq.order is not None:
                h = float(tq.order / gm.fundamental_order)
                arg = h * phase + math.radians(tq.phase)
            else:
                arg = 2 * math.pi * tq.frequency * t_phys + math.radians(tq.phase)
            osc = tq.amplitude * xp.sin(arg)
            if exact and tq.start:
                osc = xp.where(t_phys >= tq.start, osc, 0.0)
            val = val + osc
        if exact and tq.slope:
            val = val + tq.slope * xp.maximum(t_phys - tq.start, 0.0)
        rows[i] = rows[i] + val
    for g, c in gm.drag().items():   # drag of the nominal rotation
        i = ix[f"th_{g}"]
        rows[i] = rows[i] + c * omega
    for ln in tr.links:
        if ln.motion is None:
            continue
        mo = ln.motion
        A = mo["acceleration"]
        if mo["order"] is not None:
            h = float(mo["order"] / gm.fundamental_order)
            W = h * omega * gm.omega_r
            arg = h * phase
        else:
            W = 2 * math.pi * mo["frequency"]
            arg = W * t_phys
        th_p = -A / W**2 * xp.sin(arg)
        thd_p = -A / W * xp.cos(arg)
        val = ln.stiffness * th_p + ln.damping * thd_p
        if exact and mo["start"]:
            val = xp.where(t_phys >= mo["start"], val, 0.0)
        i = ix[f"th_{ln.gears[0]}"]
        rows[i] = rows[i] + val
    return xp.stack([xp.broadcast_to(xp.asarray(r, dtype=float), xp.shape(phase)) for r in rows])


def exact_ode(gm):
    """The exact model as an :class:`anm.timeint.ODE` over the same state as the smoothed
    system (reduced coordinates and their velocities, in the model's units)."""
    from ..timeint import ODE

    tr = gm.train
    system = gm.equations
    names = tuple(v for v in system.equations if not v.startswith(("d_", "b_")))
    params = tuple(system.parameters)
    if "omega" not in params:
        params = (*params, "omega")
    pos = jnp.asarray([names.index(c) for c in gm.reduced])
    vel = jnp.asarray([names.index("v_" + c) for c in gm.reduced])
    SB = gm.S[:, None] * gm.B
    Wm = np.linalg.solve(SB.T @ gm.M @ SB, SB.T) / gm.omega_r**2
    SBj, Wj = jnp.asarray(SB), jnp.asarray(Wm)
    Cj, Kj = jnp.asarray(gm.C), jnp.asarray(gm.K)
    ix = {c: i for i, c in enumerate(gm.coords)}
    meshes = []
    for mesh in tr.meshes:
        gd, gb = (jnp.asarray(g) for g in gm.G[mesh.name])
        table = None
        if mesh.load_table is not None:
            lt = mesh.load_table
            table = (jnp.asarray(lt["te"]), jnp.asarray(lt["angle"]),
                     jnp.asarray(lt["stiffness"]), 360.0 / tr.gears[mesh.gears[0]].teeth)
        meshes.append((mesh, gd, gb, table))
    bearings = []
    for g, gear in tr.gears.items():
        if gear.bearing_table is None or gm.level == "torsional":
            continue
        x, k = (jnp.asarray(v) for v in gear.bearing_table)
        for c in ([f"u_{g}"] if gm.level == "lateral" else [f"x_{g}", f"y_{g}"]):
            bearings.append((ix[c], x, k, gear.bearing_stiffness))

    def stiffness(mesh, table, phase, delta):
        """k_m; from a load table at the compression |delta| - b/2 of the flank in contact."""
        if table is None:
            return mesh_stiffness(gm, mesh, phase, xp=jnp)
        te, ang, kk, period = table
        a = (gm.orders[mesh.name] * phase - math.radians(mesh.phase)) % (2 * math.pi)
        angle = a / (2 * math.pi) * period
        col = jax.vmap(lambda row: jnp.interp(angle, ang, row, period=period))(kk)
        return jnp.interp(jnp.abs(delta) - mesh.backlash / 2, te, col)

    def contact(mesh, k, delta, rate, g, side):
        h = mesh.backlash / 2
        if side > 0:
            on = delta > h
            f = k * (delta - h) + tr.beta * k * rate
        else:
            on = delta < -h
            f = k * (delta + h) + tr.beta * k * rate
        return jnp.where(on, f, 0.0)

    def squeeze(mesh, delta_d, rate_d, delta_b, rate_b):
        sq = mesh.squeeze
        h = mesh.backlash / 2
        inside = (delta_d < h) & (delta_b > -h)
        c0 = 12 * math.pi * sq["viscosity"] * sq["thickness"]

        def force(gap, rate):
            gap = jnp.maximum(gap, 1e-6)
            return c0 * (sq["radius"] / (2 * gap)) ** 1.5 * rate

        fd = jnp.where(inside & (rate_d > 0), force(h - delta_d, rate_d), 0.0)
        fb = jnp.where(inside & (rate_b < 0), force(delta_b + h, rate_b), 0.0)
        return fd, fb

    def f_phase(t, y, p, phi):
        pv = {k: p[i] for i, k in enumerate(params)}
        q = SBj @ y[pos]
        qd = SBj @ y[vel] * gm.omega_r
        force = forcing(gm, t, phi, pv, exact=True, xp=jnp) - Cj @ qd - Kj @ q
        for mesh, gd, gb, table in meshes:
            dd, rd = gd @ q, gd @ qd
            db, rb = gb @ q, gb @ qd
            k = stiffness(mesh, table, phi, dd)
            fd = contact(mesh, k, dd, rd, gd, +1)
            fb = contact(mesh, k if gm.level != "planar" else stiffness(mesh, table, phi, db),
                         db, rb, gb, -1)
            if mesh.squeeze is not None:
                sd, sb = squeeze(mesh, dd, rd, db, rb)
                fd, fb = fd + sd, fb + sb
            force = force - gd * fd - gb * fb
        for i, x, kk, kb in bearings:
            u = q[i]
            force = force.at[i].add(-(jnp.interp(jnp.abs(u), x, kk) - kb) * u)
        acc = Wj @ force
        out = jnp.zeros(len(names))
        out = out.at[pos].set(y[vel])
        return out.at[vel].set(acc)

    w_index = params.index("omega")

    def f(t, y, p):
        return f_phase(t, y, p, p[w_index] * t)

    elim = {}
    for mesh in tr.meshes:
        for pre, g in (("d_", gm.G[mesh.name][0]), ("b_", gm.G[mesh.name][1])):
            if pre == "b_" and gm.level != "planar":
                continue
            row = jnp.asarray(g @ SB / gm.L)
            elim[pre + mesh.name] = (lambda r: lambda t, y, p: jnp.atleast_1d(r @ y[pos]))(row)
    # the transmission errors are linear in the positions: the same in a ramp (any phase)
    elim_phase = {k: (lambda g: lambda t, y, p, phi: g(t, y, p))(g) for k, g in elim.items()}
    return ODE(system=system, names=names, params=params, f=f, eliminated=elim, exact=True,
               f_phase=f_phase, eliminated_phase=elim_phase)
