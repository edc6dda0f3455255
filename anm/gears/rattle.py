"""Generalised rattle index of every mesh of a geartrain (thesis ch. 4, eqs. 39-62).

The thesis writes each mesh force from the torsional equations of the gears beyond it (eq. 49
for one branch, eqs. 51-57 with hub gears), with alternating signs.  Here the same bookkeeping
comes from the train's topology as linear algebra: the rotational equation of every gear but the
driver (the reference gear of ``speed``),

    sum_m G_m[theta_g] f_m + sum_shafts (+-) tau_l = T_g - J_g theta_g'' - alpha J_g theta_g'

is a square system for the internal forces of the tree (mesh forces f_m and shaft torques
tau_l), so each mesh force splits into an inertial part F_N (from -J theta'') and a part F_D
from the drag and the external torques (alpha J theta' absolute, T_g, motor links of other
gears).  The rattle index is ``RI_m = |F_N / F_D|`` (eqs. 50, 55-57): the mesh force
``F_N + F_D`` can only change sign (contact loss) where RI >= 1.  For loaded trains the
denominator can vanish with no rattle; eq. 62 sets RI = 0 where ``|F_D|`` is below a threshold
(default 5 % of its maximum, eq. 61).  Any tree of meshes and shafts is handled (any number of
branches and hub gears); a loop of meshes is refused.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from .spec import GROUND


@dataclasses.dataclass
class RattleIndex:
    """RI of every mesh over a time record.

    t: time [s]; ri: mesh -> RI(t); inertial, drive: mesh -> F_N(t), F_D(t) [N] (the mesh force
    is their sum); threshold: mesh -> the |F_D| threshold used; rms, db: mesh -> RMS of RI and
    20 log10 of it (0 dB = the rattle threshold RI = 1).
    """

    t: np.ndarray
    ri: dict
    inertial: dict
    drive: dict
    threshold: dict
    rms: dict
    db: dict

    def force(self, mesh: str) -> np.ndarray:
        return self.inertial[mesh] + self.drive[mesh]


def _tree_matrix(gm):
    """Rows: rotational equations of the non-driver gears; columns: internal edges (meshes,
    then shafts between gears).  Square and invertible for a tree."""
    tr = gm.train
    gears = [g for g in tr.gears if g != tr.speed_gear]
    shafts = [ln for ln in tr.links if GROUND not in ln.gears]
    ix = {c: i for i, c in enumerate(gm.coords)}
    A = np.zeros((len(gears), len(tr.meshes) + len(shafts)))
    for r, g in enumerate(gears):
        col = ix[f"th_{g}"]
        for k, mesh in enumerate(tr.meshes):
            A[r, k] = gm.G[mesh.name][0][col]
        for k, ln in enumerate(shafts):
            A[r, len(tr.meshes) + k] = 1.0 if ln.gears[0] == g else -1.0 if ln.gears[1] == g else 0
    if A.shape[0] != A.shape[1] or np.linalg.matrix_rank(A) < A.shape[0]:
        raise InputError("the rattle index needs a tree of meshes and shafts (no loops)",
                         source=tr.source)
    return gears, A


def rattle_index(gm, t, q, qd, qdd, torques, threshold: float = 0.05) -> RattleIndex:
    """RI from physical signals: q, qd, qdd (coordinates x samples, SI) at times t [s];
    `torques`: generalized external forces over q at those times (``anm.gears.exact.forcing``:
    torques, the drag of the nominal rotation, motor motions)."""
    tr = gm.train
    gears, A = _tree_matrix(gm)
    ix = {c: i for i, c in enumerate(gm.coords)}
    rows = [ix[f"th_{g}"] for g in gears]
    J = np.array([tr.gears[g].inertia for g in gears])[:, None]
    bN = -J * qdd[rows]
    bD = torques[rows] - tr.alpha * J * qd[rows]
    for ln in tr.links:   # motor links of gears other than the driver act from outside
        g = ln.gears[0]
        if ln.gears[1] == GROUND and g != tr.speed_gear:
            i = ix[f"th_{g}"]
            bD[gears.index(g)] -= ln.stiffness * q[i] + ln.damping * qd[i]
    FN = np.linalg.solve(A, bN)
    FD = np.linalg.solve(A, bD)
    out = {k: {} for k in ("ri", "inertial", "drive", "threshold", "rms", "db")}
    for k, mesh in enumerate(tr.meshes):
        n, d = FN[k], FD[k]
        thr = threshold * np.max(np.abs(d)) if threshold else 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            ri = np.where(np.abs(d) > thr, np.abs(n / d), 0.0)
        rms = float(np.sqrt(np.mean(ri**2)))
        out["ri"][mesh.name], out["inertial"][mesh.name], out["drive"][mesh.name] = ri, n, d
        out["threshold"][mesh.name] = thr
        out["rms"][mesh.name] = rms
        out["db"][mesh.name] = float(20 * np.log10(rms)) if rms > 0 else -np.inf
    return RattleIndex(t=np.asarray(t), **out)


def from_states(gm, o, t, Y, threshold: float = 0.05, exact: bool = True) -> RattleIndex:
    """RI from a time record of the model's state (``anm.timeint`` output: model time t and
    states Y of the ODE `o`, e.g. ``gm.ode()``)."""
    import jax.numpy as jnp

    from ..timeint import vmapped
    from .exact import forcing

    names = o.names
    pos = [names.index(c) for c in gm.reduced]
    vel = [names.index("v_" + c) for c in gm.reduced]
    p = o.p()
    dY = np.asarray(vmapped(o.f)(jnp.asarray(t), jnp.asarray(Y), p))   # compiled once per ODE
    SB = gm.S[:, None] * gm.B
    wr = gm.omega_r
    q = SB @ Y[:, pos].T
    qd = SB @ Y[:, vel].T * wr
    qdd = SB @ dY[:, vel].T * wr**2
    params = dict(zip(o.params, np.asarray(p)))
    T = forcing(gm, np.asarray(t), params["omega"] * np.asarray(t), params, exact=exact)
    return rattle_index(gm, np.asarray(t) / wr, q, qd, qdd, T, threshold)


def from_branch(gm, branch, U, n: int = 1024, threshold: float = 0.05) -> RattleIndex:
    """RI over one period of the branch point U (signals rebuilt from its Fourier series)."""
    from ..branch import synthesize
    from .exact import forcing

    params = dict(gm.equations.parameters)
    params[branch.parameter] = float(U[-1])
    omega = params["omega"] / branch.period
    phi = 2 * np.pi * np.arange(n) / n
    t = phi / omega
    P = np.array([synthesize(branch.coefficients(c, U), phi) for c in gm.reduced])
    V = np.array([synthesize(branch.coefficients("v_" + c, U), phi) for c in gm.reduced])
    A = np.array([synthesize(branch.coefficients("v_" + c, U), phi, deriv=1) * omega
                  for c in gm.reduced])
    SB = gm.S[:, None] * gm.B
    wr = gm.omega_r
    T = forcing(gm, t, params["omega"] * t, params, exact=False)
    return rattle_index(gm, t / wr, SB @ P, SB @ V * wr, SB @ A * wr**2, T, threshold)


def simulate(gm, duration: float, dt: float = 1e-6, every: int = 10, y0=None,
             progress: bool = False, chunks: int = 20):
    """RK4 of the exact model from rest at the static deflection (or `y0`) for `duration` [s]
    with step `dt` [s], keeping every `every`-th state: (o, t [model time], Y)."""
    from .. import timeint as ti
    from ..errors import InputError

    o = gm.ode()
    # RK4 of the stiffest linearisation: every mode's amplification at most 1, else the run
    # blows up (anm.timeint.max_rk4_step is the step anm takes itself)
    lam = gm.stiffest_eigenvalues()
    z = dt * lam
    if np.max(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)) > 1.0 + 1e-12:
        raise InputError(f"--dt {dt:g} s: RK4 is unstable on this train's fastest modes (rates "
                         f"up to {np.max(np.abs(lam)):.3g} 1/s, gm.stiffest_eigenvalues); take "
                         f"a step of at most {ti.max_rk4_step(lam):.3g} s", source=gm.train.source)
    if y0 is None:
        g = gm.equations.initial_guess
        y0 = np.array([g.get(n, 0.0) for n in o.names])
    h = dt * gm.omega_r
    n_out = max(1, int(round(duration / dt / every)))
    per = max(1, -(-n_out // chunks))
    ts, Ys, y, t0 = [], [], np.asarray(y0, dtype=float), 0.0
    it = range(-(-n_out // per))
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="anm rattle", unit="chunk", leave=False)
    for _ in it:
        t, Y = ti.rk4(o, y, t0, h, per * every, every=every)
        ts.append(t)
        Ys.append(Y)
        y, t0 = Y[-1], t[-1]
    return o, np.concatenate(ts), np.concatenate(Ys)


def save(path, gm, ri: RattleIndex, te: dict, settings: dict) -> None:
    """HDF5: time, transmission errors [m] and RI per mesh, with the train text and settings."""
    import json

    import h5py

    from ..writer import header, replacing

    with replacing(path) as tmp, h5py.File(tmp, "w") as f:
        a = header(f, "anm-rattle-1", gm.equations)
        a["train"] = gm.train.text or ""
        a["settings"] = json.dumps(settings)
        f["t"] = ri.t
        f["t"].attrs["units"] = "s"
        for k in ri.ri:
            g = f.create_group(f"meshes/{k}")
            g["transmission_error"] = te[k]
            g["transmission_error"].attrs["units"] = "m"
            g["ri"] = ri.ri[k]
            g["inertial"], g["drive"] = ri.inertial[k], ri.drive[k]
            g.attrs.update({"rms": ri.rms[k], "db": ri.db[k], "threshold": ri.threshold[k]})
