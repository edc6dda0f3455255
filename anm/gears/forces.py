"""Forces on a gear's bearing from a periodic solution (thesis ch. 5.3.1, eq. 64).

For a gear with planar (or lateral) DOFs, its translational equations read
``m u'' + f_m + f_b = 0``: f_m, the sum over its meshes of the mesh force terms (``G_m^T f_m``
restricted to the gear's x, y), and f_b, the bearing force (``k_b u + c_b u' + alpha m u'``).
At low speed inertia is negligible and ``f_b ~ -f_m`` (eq. 65): the bearing force follows the
meshing forces' ellipse of :mod:`anm.gears.ellipse`.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class GearForces:
    """Samples over one period (t, model time) of the forces [N] on one gear, as (2, n) arrays
    of x, y components: ``mesh[name]`` per mesh, ``meshing`` their sum, ``bearing``."""

    t: np.ndarray
    mesh: dict
    meshing: np.ndarray
    bearing: np.ndarray

    def harmonic(self, which: str, k: int = 1) -> np.ndarray:
        """The 2x2 map [[a_x, b_x], [a_y, b_y]] of harmonic k: f = a cos(k phi) + b sin(k phi)."""
        f = self.meshing if which == "meshing" else self.bearing if which == "bearing" \
            else self.mesh[which]
        n = f.shape[-1]
        phi = 2 * np.pi * np.arange(n) / n
        c, s = np.cos(k * phi), np.sin(k * phi)
        return np.array([[2 * np.mean(f[i] * c), 2 * np.mean(f[i] * s)] for i in range(2)])


def gear_forces(gm, branch, U, gear: str, n: int = 1024) -> GearForces:
    """Mesh and bearing forces on `gear` over one period of branch point U (smoothed model)."""
    from .exact import flank_force, flanks, mesh_stiffness

    if gm.level != "planar":
        raise ValueError("bearing-force trajectories need the planar model")
    signals, t, params = gm.sample(branch, U, n)
    ph = gm.physical(signals)
    q, qd = ph["q"], ph["qd"]
    ix = {c: i for i, c in enumerate(gm.coords)}
    rows = [ix[f"x_{gear}"], ix[f"y_{gear}"]]
    phase = params["omega"] * t
    eta = params["eta"]
    tr = gm.train
    per_mesh = {}
    for mesh in tr.meshes:
        if gear not in mesh.gears:
            continue
        k = mesh_stiffness(gm, mesh, phase)
        total = np.zeros((2, len(t)))
        for flank, g in zip(flanks(gm), gm.G[mesh.name]):
            total += np.outer(g[rows], flank_force(gm, mesh, flank, k, g @ q, g @ qd, eta))
        per_mesh[mesh.name] = total
    gr = tr.gears[gear]
    u, ud = q[rows], qd[rows]
    bearing = gr.bearing_stiffness * u + (gr.bearing_damping + tr.alpha * gr.mass) * ud
    return GearForces(t=t, mesh=per_mesh, meshing=sum(per_mesh.values()), bearing=bearing)


def train_signals(gm, signals: dict, t, params: dict, exact: bool = False) -> tuple[dict, dict]:
    """The quantities of a spectrum over one period of a solution, in physical units: returns
    (samples, units), name -> array and name -> unit:

    * ``d_<mesh>`` the transmission error [um] (planar: ``b_<mesh>`` on the back line too);
    * ``F_<mesh>`` the mesh force [N] on its drive line of action: contact (stiffness k(t)
      times the deflection past the backlash, smoothed as harmonic balance solves it or, with
      `exact`, the exact twin ``anm simulate --exact`` integrates; Rayleigh beta damping in
      contact) and the mesh damper; planar: ``Fback_<mesh>`` on the back line.  In a torsional
      model the bearings are rigid and carry these forces;
    * ``Fb_<gear>`` (lateral, along the line of action) or ``Fbx_<gear>``, ``Fby_<gear>``
      (planar) the bearing force [N], k_b u + (c_b + alpha m) u'.

    `signals`: the reduced coordinates and their velocities ``v_<coordinate>`` (model units,
    as the generated system names them) over one period, `t` its model time, `params` the
    parameters (omega, eta)."""
    from .exact import flank_force, flanks, mesh_stiffness

    ph = gm.physical(signals)
    q, qd = ph["q"], ph["qd"]
    tr = gm.train
    phase = params["omega"] * np.asarray(t)
    eta = params.get("eta", tr.smoothing)
    out, units = {}, {}
    for mesh in tr.meshes:
        out["d_" + mesh.name] = ph["d_" + mesh.name] * 1e6
        units["d_" + mesh.name] = "um"
        if gm.level == "planar":
            out["b_" + mesh.name] = ph["b_" + mesh.name] * 1e6
            units["b_" + mesh.name] = "um"
    for mesh in tr.meshes:
        k = mesh_stiffness(gm, mesh, phase)
        for flank, g in zip(flanks(gm), gm.G[mesh.name]):
            key = ("F_" if flank == "drive" else "Fback_") + mesh.name
            out[key] = flank_force(gm, mesh, flank, k, g @ q, g @ qd, eta, exact)
            units[key] = "N"
    ix = {c: i for i, c in enumerate(gm.coords)}
    for g, gear in tr.gears.items():
        comps = {"lateral": [("Fb_", f"u_{g}")],
                 "planar": [("Fbx_", f"x_{g}"), ("Fby_", f"y_{g}")]}.get(gm.level, [])
        for pre, c in comps:
            u, ud = q[ix[c]], qd[ix[c]]
            f = gear.bearing_stiffness * u + (gear.bearing_damping + tr.alpha * gear.mass) * ud
            out[pre + g], units[pre + g] = f, "N"
    return out, units


def train_spectrum(gm, source, U=None, harmonics: int | None = None, exact: bool = False,
                   n: int = 1024, label: str = ""):
    """The :class:`anm.timeint.Spectrum` of :func:`train_signals` (transmission errors [um],
    mesh and bearing forces [N]) of a steady state: an RK4 ``SteadyState`` of the train's
    system (`source`; `exact` as it was integrated), or point `U` of a harmonic-balance branch
    (`source` the branch, smoothed contact, `n` samples of its period).  `harmonics`: of the
    fundamental (default: the system's)."""
    from ..timeint import spectrum_of

    H = harmonics or gm.equations.harmonics
    if U is None:
        st = source
        signals = {name: st.Y[:, i] for i, name in enumerate(st.names)}
        params = dict(gm.equations.parameters)
        cont = gm.equations.continuation
        params[cont.parameter if cont is not None else "omega"] = st.value
        samples, units = train_signals(gm, signals, st.t, params, exact=exact)
        value = st.value
    else:
        signals, t, params = gm.sample(source, U, n)
        samples, units = train_signals(gm, signals, t, params, exact=False)
        value = float(U[-1])
    return spectrum_of(samples, value, H, units=units, label=label)


def physical_table(gm, branch, n: int | None = None):
    """The physical quantities of a branch of `gm` (:func:`anm.units.table`: speed, the
    transmission errors and the other unknowns in their units) with the forces [N] of every
    point (:func:`train_signals`, smoothed contact): ``F_<mesh>`` the mesh force on its drive
    line of action (planar: ``Fback_<mesh>`` on the back line), ``Fb_<gear>`` or
    ``Fbx_<gear>``, ``Fby_<gear>`` the bearing forces of the lateral and planar models; columns
    ``<name>.mean`` (a mesh's static force), ``.rms`` (alternating), ``.p2p``, ``.max``
    (max |F|), from `n` samples a period (default 32 per harmonic)."""
    from ..units import NORMS, column, table

    t = table(branch)
    n = n or max(256, 32 * branch.H)
    forces = []
    for U in branch.points:
        signals, tt, params = gm.sample(branch, U, n)
        samples, units = train_signals(gm, signals, tt, params)
        forces.append({k: v for k, v in samples.items() if units[k] == "N"})
    meshes = {m.name: "-".join(m.gears) for m in gm.train.meshes}
    for name in forces[0] if forces else ():
        f = np.array([p[name] for p in forces])
        kind, _, what = name.partition("_")
        label = {"F": f"mesh force {meshes.get(what, what)}",
                 "Fback": f"back-flank mesh force {meshes.get(what, what)}",
                 "Fb": f"bearing force of {what}", "Fbx": f"bearing force of {what}, x",
                 "Fby": f"bearing force of {what}, y"}.get(kind, name)
        values = {"mean": f.mean(axis=1), "rms": f.std(axis=1), "p2p": np.ptp(f, axis=1),
                  "max": np.max(np.abs(f), axis=1)}
        for which in NORMS:
            t.add(column(name, which), values[which], "N", f"{label}: {NORMS[which]}")
    return t


def physical_of_branch(branch):
    """:func:`physical_table` of a geartrain's branch, from the train its system was generated
    from (``System.subsystem_text``: the train file, stored in branch files too, so a branch
    continued ``--from`` a file and a study's member have it), or None for any other system
    (its table, without forces, is made where the branch is written)."""
    from ..system import load_yaml
    from .dynamic import model_of_branch
    from .spec import train_from_dict

    text = branch.system.subsystem_text
    if getattr(branch.system, "units", None) is None or not text:
        return None
    data, lines = load_yaml(text, str(branch.system.source))
    if not (isinstance(data, dict) and "gears" in data):
        return None             # another subsystem's (the pump's)
    train = train_from_dict(data, source=branch.system.source, text=text, lines=lines)
    return physical_table(model_of_branch(branch, train), branch)

