"""The dynamic factor of every mesh along a branch: the largest mesh force over one period
divided by the static mesh force, K_v = max_t |F_m(t)| / |F_m,static|.

The mesh force is the force the mesh transmits along its line of action in the model (thesis
eq. 2; positive on the drive flank), from the same smoothed contact that harmonic balance
solves (:mod:`anm.gears.model`):

    F_m(t) = k_m(t) Phi(delta) + beta k_m(t) H(delta) delta' + c_m delta'

(Phi the smoothed backlash function of eq. 25 or, planar, each flank's smooth_max/smooth_min
along its own line of action, H the smoothed contact indicator of the Rayleigh beta damping,
c_m the constant mesh damping).  The static mesh force is that of the linear static problem
under the mean torques and the drag of the nominal rotation (Rayleigh alpha) at the point's
speed: meshes at their mean stiffness, each in contact on the flank the load presses.  For a
tree of meshes the static forces follow from torque balance alone, and the mean of F_m(t) over a
period equals them exactly (the mean of every gear's inertia and damping torque vanishes), which
the tests check.  A mesh that carries no mean load (static force zero) has no dynamic factor:
its values are infinite.

:func:`dynamic_factor` evaluates the branch on its step series (`per_step` samples a step, the
folds included), :func:`dynamic_factor_of_state` the same quantity from an RK4 steady state of
the exact model (contact switching exactly, ``anm.timeint.steady_state(gm.ode(), ...)``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError


@dataclasses.dataclass
class DynamicFactor:
    """The dynamic factor along a branch.

    s: arclengths of the samples; rpm: reference speed there [rpm]; factor, peak, static:
    mesh -> arrays over the samples (K_v [-], max |F_m(t)| [N], static force [N]); stable:
    stability of each sample (None where the branch has none); folds: (rpm, {mesh: K_v}) at
    the branch's folds; name: the train."""

    name: str
    speed_gear: str
    s: np.ndarray
    rpm: np.ndarray
    factor: dict
    peak: dict
    static: dict
    stable: np.ndarray | None
    folds: list

    def maximum(self, mesh: str) -> tuple[float, float]:
        """(largest K_v of `mesh` along the branch, the speed [rpm] where it is)."""
        j = int(np.argmax(self.factor[mesh]))
        return float(self.factor[mesh][j]), float(self.rpm[j])

    def table(self) -> str:
        """Per mesh: static force, largest dynamic factor and where."""
        out = [f"{self.name}: dynamic factor K_v = max |F_mesh(t)| / F_static along the branch "
               f"({self.rpm.min():.0f}-{self.rpm.max():.0f} rpm of {self.speed_gear})",
               "  mesh          F_static [N]   max K_v   at [rpm]   max F [N]"]
        for m in self.factor:
            kv, at = self.maximum(m)
            j = int(np.argmax(self.factor[m]))
            out.append(f"  {m:12s} {np.median(self.static[m]):13.5g} {kv:9.4g} {at:10.1f} "
                       f"{self.peak[m][j]:11.5g}")
        return "\n".join(out)


def _level_of(variables) -> str:
    if any(v.startswith("x_") for v in variables):
        return "planar"
    if any(v.startswith("u_") for v in variables):
        return "lateral"
    return "torsional"


def model_of_branch(branch, train=None):
    """The :class:`~anm.gears.GearModel` whose equations `branch` continued: from `train` (a
    :class:`~anm.gears.Train` or a train file), else from the branch's own system text when it
    is a train description.  The model level and the fundamental are found from the branch, and
    the generated equations must be the branch's (an :class:`~anm.errors.InputError` says what
    differs otherwise)."""
    from ..system import load_yaml
    from .model import model
    from .spec import Train, load_train, train_from_dict

    where = branch.system.source
    if train is None:
        data = None
        # the train file stored beside the equations (subsystem_yaml), else the system text
        # itself where it is a train description
        for text in (branch.system.subsystem_text, branch.system.text):
            if not text:
                continue
            try:
                data, lines = load_yaml(text, str(where))
            except Exception:   # noqa: BLE001 - not a train description: say so below
                data = None
            if isinstance(data, dict) and "gears" in data:
                break
        if not (isinstance(data, dict) and "gears" in data):
            raise InputError("the branch holds the generated equations of its train, not the "
                             "train description: give the train file (--train FILE, or "
                             "train=...)", source=where)
        train = train_from_dict(data, source=where, text=text, lines=lines)
    elif not isinstance(train, Train):
        train = load_train(train)
    level = _level_of(branch.variables)
    tried = []
    for fundamental in dict.fromkeys((train.fundamental, "mesh", "shaft")):
        try:
            gm = model(train, level, fundamental=fundamental)
        except InputError as exc:
            tried.append(str(exc))
            continue
        if gm.equations.equations == dict(branch.system.equations):
            return gm
        tried.append(f"fundamental {fundamental}: other equations")
    raise InputError(f"train {train.name!r} ({train.source or 'given in Python'}) does not "
                     f"generate the equations of this branch ({level} model; {'; '.join(tried)}):"
                     " is it the train the branch was computed from, with the same gears, meshes, "
                     "links and damping?", source=where)


def _params(gm, branch, U) -> list[dict]:
    base = dict(branch.system.parameters)
    out = []
    for u in np.atleast_2d(U):
        p = dict(base)
        p[branch.parameter] = float(u[-1])
        out.append(p)
    return out


def static_mesh_forces(gm, params: dict | None = None) -> dict:
    """mesh -> static mesh force [N] (positive: drive flank) under the mean torques and the
    drag of the nominal rotation at ``params["omega"]`` (`params`: the generated system's
    parameter values, default its own)."""
    tr = gm.train
    params = dict(gm.equations.parameters) if params is None else params
    n = len(gm.coords)
    ix = {c: i for i, c in enumerate(gm.coords)}
    T = np.zeros(n)
    for tq in tr.torques:
        T[ix[f"th_{tq.gear}"]] += params.get(f"T_{tq.gear}", tq.mean)
    for g, c in gm.drag().items():
        T[ix[f"th_{g}"]] += c * params.get("omega", 0.0)
    B = gm.B
    Kr, fr = B.T @ gm.K @ B, B.T @ T
    sides = {m.name: 1.0 for m in tr.meshes}
    forces = {}
    for _ in range(2 * len(tr.meshes) + 2):      # the loaded flank of each mesh, then again
        Km, fm = Kr.copy(), fr.copy()
        for m in tr.meshes:
            g = gm.G[m.name][0 if sides[m.name] > 0 else 1] @ B
            Km += m.mean * np.outer(g, g)
            fm += m.mean * g * sides[m.name] * m.backlash / 2
        p = np.linalg.solve(Km, fm)
        new, forces = {}, {}
        for m in tr.meshes:
            d = gm.G[m.name][0 if sides[m.name] > 0 else 1] @ B @ p
            forces[m.name] = m.mean * (d - sides[m.name] * m.backlash / 2)
            new[m.name] = 1.0 if forces[m.name] * sides[m.name] >= 0 else -sides[m.name]
        if new == sides:
            break
        sides = new
    return forces


def mesh_forces(gm, branch, U, n: int | None = None) -> tuple[np.ndarray, dict]:
    """(phase tau over one period (n samples), mesh -> F_m [N], shape (points, n)) at the
    branch points `U` (one vector or an array of them), from their Fourier series."""
    from ..fourier import synthesize
    from .exact import flank_force, flanks, mesh_stiffness

    U = np.atleast_2d(np.asarray(U, dtype=float))
    if U.shape[-1] != branch.points.shape[-1]:
        raise InputError(f"mesh_forces takes points of the branch (vectors of "
                         f"{branch.points.shape[-1]} entries), got an array of shape "
                         f"{np.shape(U)}: none, or of another branch?")
    n = n or max(256, 32 * branch.H)
    tau = 2 * np.pi * np.arange(n) / n
    params = _params(gm, branch, U)
    eta = np.array([p["eta"] for p in params])[:, None]
    P = np.array([synthesize(branch.coefficients(c, U), tau) for c in gm.reduced])
    V = np.array([synthesize(branch.coefficients("v_" + c, U), tau) for c in gm.reduced])
    SB = gm.S[:, None] * gm.B
    q = np.einsum("ir,rpt->ipt", SB, P)
    qd = np.einsum("ir,rpt->ipt", SB, V) * gm.omega_r
    phase = tau * branch.period                     # omega t over the period n 2 pi / omega
    tr = gm.train
    out = {}
    for mesh in tr.meshes:
        k = mesh_stiffness(gm, mesh, phase)[None, :]
        out[mesh.name] = sum(flank_force(gm, mesh, flank, k, np.einsum("i,ipt->pt", g, q),
                                         np.einsum("i,ipt->pt", g, qd), eta)
                             for flank, g in zip(flanks(gm), gm.G[mesh.name]))
    return tau, out


def _periodic_max(F: np.ndarray) -> np.ndarray:
    """max over each row of |F| (uniform samples of one period), refined by the parabola
    through the largest sample and its neighbours."""
    a = np.abs(F)
    j = np.argmax(a, axis=-1)
    rows = np.arange(a.shape[0])
    y0, y1, y2 = a[rows, j - 1], a[rows, j], a[rows, (j + 1) % a.shape[1]]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den < 0, 0.5 * (y0 - y2) / den, 0.0)
    return y1 - 0.25 * (y0 - y2) * off


def _ratio(peak, static):
    with np.errstate(divide="ignore"):
        return np.where(static != 0, peak / np.abs(np.where(static != 0, static, 1.0)), np.inf)


def _factors(gm, branch, U, n):
    peaks = {m: [] for m in gm.meshes}
    stat = {m: [] for m in gm.meshes}
    for i in range(0, len(U), 128):             # bounded memory: 128 points at a time
        chunk = U[i:i + 128]
        _, F = mesh_forces(gm, branch, chunk, n)
        for m in gm.meshes:
            peaks[m].append(_periodic_max(F[m]))
        for p in _params(gm, branch, chunk):
            s = static_mesh_forces(gm, p)
            for m in gm.meshes:
                stat[m].append(s[m])
    peaks = {m: np.concatenate(v) for m, v in peaks.items()}
    stat = {m: np.asarray(v) for m, v in stat.items()}
    return peaks, stat, {m: _ratio(peaks[m], stat[m]) for m in gm.meshes}


def _dense_stability(branch, s):
    """Each sample takes its step's stability; a step whose ends differ is split at the fold
    inside it (else at its middle)."""
    if not branch.has_stability() or len(branch) < 2:
        return None
    st_pts = branch.stable
    seg = np.clip(np.searchsorted(branch.s, s, side="right") - 1, 0, len(branch) - 2)
    st = st_pts[seg].copy()
    folds = [f["s"] for f in branch.folds()]
    for k in np.flatnonzero(st_pts[seg] != st_pts[seg + 1]):
        a, b = branch.s[seg[k]], branch.s[seg[k] + 1]
        inside = [f for f in folds if a <= f <= b]
        cut = inside[0] if inside else 0.5 * (a + b)
        st[k] = st_pts[seg[k]] if s[k] < cut else st_pts[seg[k] + 1]
    return st


def dynamic_factor(gm, branch, per_step: int = 8, n: int | None = None) -> DynamicFactor:
    """K_v of every mesh along `branch` (a branch of ``gm.system``, continued in omega),
    sampled `per_step` times per step on the series, with `n` samples a period (default
    max(256, 32 H))."""
    if branch.parameter != "omega":
        raise InputError(f"the dynamic factor against speed needs a branch continued in omega "
                         f"(this one is continued in {branch.parameter!r})",
                         source=branch.system.source)
    if not branch.steps:
        raise InputError("the branch has no steps: nothing to evaluate", source=branch.system.source)
    missing = [c for c in gm.reduced + ["v_" + c for c in gm.reduced] if c not in branch.variables]
    if missing:
        raise InputError(f"the branch has no unknowns {', '.join(missing)}: it is not a branch "
                         f"of the {gm.level} model of {gm.train.name}",
                         source=branch.system.source)
    s, U = branch.dense(per_step)
    peak, static, factor = _factors(gm, branch, U, n)
    folds = []
    for f in branch.folds():
        _, _, ff = _factors(gm, branch, np.asarray(f["U"])[None], n)
        folds.append((float(gm.rpm(f["param"])), {m: float(ff[m][0]) for m in ff}))
    return DynamicFactor(name=gm.train.name, speed_gear=gm.train.speed_gear, s=s,
                         rpm=np.asarray(gm.rpm(U[:, -1]), dtype=float), factor=factor, peak=peak,
                         static=static, stable=_dense_stability(branch, s), folds=folds)


def dynamic_factor_of_state(gm, state, exact: bool = True, params: dict | None = None) -> dict:
    """mesh -> (K_v, max |F_m(t)| [N], static force [N]) of an RK4 steady state
    (``anm.timeint.steady_state(gm.ode(exact), omega)``).  ``exact=True``: the exact model's
    force, contact exactly on or off (thesis eq. 2), Rayleigh beta damping in contact only;
    ``exact=False``: the smoothed force of the harmonic-balance equations (for a state of
    ``gm.ode(exact=False)``).  The constant mesh damping acts always.  Meshes with a load table
    or a squeeze film are refused (their force is not the eq. 2 force)."""
    from .exact import flank_force, flanks, mesh_stiffness

    tr = gm.train
    bad = [m.name for m in tr.meshes if m.load_table is not None or m.squeeze is not None]
    if bad:
        raise InputError(f"meshes {', '.join(bad)}: the dynamic factor of a steady state takes "
                         "the eq. 2 mesh force (no load table, no squeeze film)",
                         source=tr.source)
    names = list(state.names)
    p = dict(gm.equations.parameters) if params is None else dict(params)
    p["omega"] = float(state.value)
    Y = np.asarray(state.Y)
    SB = gm.S[:, None] * gm.B
    q = SB @ Y[:, [names.index(c) for c in gm.reduced]].T
    qd = SB @ Y[:, [names.index("v_" + c) for c in gm.reduced]].T * gm.omega_r
    phase = p["omega"] * np.asarray(state.t)
    static = static_mesh_forces(gm, p)
    out = {}
    for mesh in tr.meshes:
        k = mesh_stiffness(gm, mesh, phase)
        F = sum(flank_force(gm, mesh, flank, k, g @ q, g @ qd, p.get("eta"), exact)
                for flank, g in zip(flanks(gm), gm.G[mesh.name]))
        peak = float(_periodic_max(np.atleast_2d(F))[0])
        out[mesh.name] = (float(_ratio(np.array(peak), np.array(static[mesh.name]))), peak,
                          float(static[mesh.name]))
    return out


def dynamic_factor_plot(df: DynamicFactor, ax=None, path=None, meshes=None):
    """K_v against speed, one curve per mesh (stable solid, unstable dashed), folds marked,
    the static level 1 dotted.  Returns the Axes; saves to `path` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(7.5, 4.6), dpi=120)
    meshes = list(df.factor) if meshes is None else list(meshes)
    for i, m in enumerate(meshes):
        y = df.factor[m]
        color = f"C{i % 10}"
        if df.stable is None:
            ax.plot(df.rpm, y, "-", color=color, lw=1.4, label=f"mesh {m}")
            continue
        for flag, style in ((True, "-"), (False, "--")):
            yy = np.where(df.stable == flag, y, np.nan)
            edge = np.flatnonzero(np.diff(df.stable.astype(int)) != 0)
            yy[edge] = y[edge]
            yy[edge + 1] = y[edge + 1]
            ax.plot(df.rpm, yy, style, color=color, lw=1.4,
                    label=f"mesh {m}" if flag else None)
    if df.stable is not None and not df.stable.all():
        ax.plot([], [], "--", color="0.4", lw=1.4, label="unstable")
    if df.folds:
        for i, m in enumerate(meshes):
            ax.plot([r for r, _ in df.folds], [v[m] for _, v in df.folds], "s", ms=6,
                    mfc="none", color=f"C{i % 10}", label="fold" if i == 0 else None)
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label="static load (K_v = 1)")
    ax.set_xlabel(f"speed of {df.speed_gear} [rpm]")
    ax.set_ylabel("dynamic factor K_v = max F_mesh / F_static [-]")
    ax.set_title(f"Dynamic factor of the meshes of {df.name} along the ANM branch", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=1 + len(meshes) // 6)
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path)
        if own:
            plt.close(ax.figure)
    return ax
