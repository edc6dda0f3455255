"""Campbell (interference) diagram of a geartrain: its linear modes against the excitation orders
over a speed range, the critical speeds where they cross, and the mode shapes.

The train is linearised as in :meth:`anm.gears.GearModel.modes` (and thesis ch. 5.3.1, fig. 47):
every mesh at its mean stiffness k_m0 with the teeth in contact on the drive flank, the links
and bearings as they are,

    (K + sum_m k_m0 g_m g_m^T) phi = omega_n^2 M phi,

with M, K and the mesh gradients g_m of :func:`anm.gears.model` (physical units).  The natural
frequencies do not depend on the speed, so in the diagram they are horizontal lines.  An
excitation of *order* o (o cycles per revolution of the reference gear) is the line
f = o n / 60 (n in rpm): the mesh orders z_i |Omega_i / Omega_ref| and their harmonics (the
harmonics of the mesh stiffness k_m(t)), the orders of the train's torques and motor motions
given as `order`, and on request the shaft orders (once per revolution of each shaft).
Excitations given in Hz are horizontal lines.  Each crossing of an order line with a mode inside
the speed range is a critical speed, n_c = 60 f_n / o.

Which crossings matter: the stiffness fluctuation of mesh m drives mode phi through the modal
force (g_m . phi) k_m(t) delta_static, so each mode's share of strain energy stored in mesh m,
k_m0 (g_m . phi)^2 / (phi^T K_m phi), says how strongly that mesh's orders excite it
(:attr:`CriticalSpeed.energy`).  The shares of the meshes, links and bearings sum to one.

::

    from anm import gears
    c = gears.campbell(gears.model(gears.load_train("systems/trains/table1_pair.yaml")))
    print(c.table())                      # modes [Hz], orders, critical speeds [rpm]
    gears.campbell_plot(c, path="campbell.png")
    gears.mode_shapes_plot(c, path="modes.png")
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np

from ..errors import InputError
from .spec import GROUND


@dataclasses.dataclass(frozen=True)
class Order:
    """An excitation line of the diagram: frequency = ``order`` x the reference shaft speed.

    kind: ``"mesh"`` (harmonic ``harmonic`` of the mesh frequency of `meshes`), ``"shaft"``
    (once per revolution of the shaft of `gears`), ``"excitation"`` (a torque or motor motion
    of the train given as an order).  label: in words, for tables and legends."""

    order: float
    kind: str
    label: str
    harmonic: int = 1
    meshes: tuple[str, ...] = ()
    gears: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class CriticalSpeed:
    """A crossing of an order line with a mode inside the speed range.

    rpm: reference shaft speed [rpm]; frequency: the mode's [Hz]; mode: its index in
    :attr:`Campbell.frequencies` (0 = lowest elastic mode); order: the :class:`Order`;
    energy: for a mesh order, the share of the mode's strain energy in the order's meshes
    (how strongly they excite it, 0..1); NaN for other orders."""

    rpm: float
    frequency: float
    mode: int
    order: Order
    energy: float


@dataclasses.dataclass(frozen=True)
class Campbell:
    """The Campbell diagram of a train (see the module docstring).

    frequencies: the elastic modes [Hz], ascending (rigid rotations left out); shapes: their
    columns over `coords`, rotations as base radius x angle (R theta, thesis fig. 47) counted
    in each gear's running direction (so a rotation of the whole train has one sign; the
    coordinates themselves are counterclockwise-positive), translations as they are, each
    column scaled to a largest entry of +1; energy: element label (``"mesh g1_g2"``, ``"link
    g1-motor"``, ``"bearing g1"``) -> share of each mode's strain energy; orders: the
    :class:`Order` lines; fixed: (label, Hz) of the excitations at a fixed frequency;
    critical: the :class:`CriticalSpeed` inside `rpm`, by speed; rpm: (lowest, highest)
    reference speed [rpm]; speed_gear: the reference gear."""

    name: str
    level: str
    speed_gear: str
    rpm: tuple[float, float]
    coords: list
    frequencies: np.ndarray
    shapes: np.ndarray
    energy: dict
    orders: tuple
    fixed: tuple
    critical: tuple

    @property
    def f_max(self) -> float:
        """The highest mesh order's frequency at the top speed [Hz] (the top of the diagram)."""
        mesh = [o.order for o in self.orders if o.kind == "mesh"] or [o.order for o in self.orders]
        return max(mesh, default=0.0) * self.rpm[1] / 60.0

    def shown_modes(self) -> list[int]:
        """The modes below :attr:`f_max`: those a mesh order of the diagram can cross."""
        return [k for k, f in enumerate(self.frequencies) if f <= self.f_max]

    def dominant(self, mode: int) -> tuple[str, float]:
        """(element, share) holding the largest part of `mode`'s strain energy."""
        name = max(self.energy, key=lambda n: self.energy[n][mode])
        return name, float(self.energy[name][mode])

    def table(self) -> str:
        """The modes, the orders and the critical speeds, as text."""
        lo, hi = self.rpm
        out = [f"{self.name}: {self.level} model, {len(self.coords)} coordinates, speed of "
               f"{self.speed_gear} {lo:g}-{hi:g} rpm",
               "modes (mean mesh stiffness, teeth in contact on the drive flank):",
               "  mode     f [Hz]   largest strain energy"]
        for k, f in enumerate(self.frequencies):
            name, share = self.dominant(k)
            out.append(f"  {k + 1:4d} {f:10.2f}   {name} {100 * share:.1f} %")
        out.append(f"excitation orders (per revolution of {self.speed_gear}):")
        for o in self.orders:
            out.append(f"  {o.order:10.4g}   {o.label}")
        for label, f in self.fixed:
            out.append(f"  {f:8.4g} Hz   {label} (fixed frequency, no critical speed)")
        out.append(f"critical speeds in {lo:g}-{hi:g} rpm:")
        if not self.critical:
            out.append("  none")
        else:
            out.append("       rpm     f [Hz]  mode  order       excitation  (mesh energy)")
        for c in self.critical:
            e = f"  ({100 * c.energy:.1f} %)" if np.isfinite(c.energy) else ""
            out.append(f"  {c.rpm:8.1f} {c.frequency:10.2f}  {c.mode + 1:4d}  {c.order.order:<10.4g}"
                       f"  {c.order.label}{e}")
        return "\n".join(out)


def _model(gm_or_train, level=None):
    from .model import GearModel, model

    if isinstance(gm_or_train, GearModel):
        return gm_or_train
    return model(gm_or_train, level)


def linear_modes(gm) -> tuple[np.ndarray, np.ndarray, dict]:
    """(frequencies [Hz], raw mode vectors over ``gm.coords`` (M-normalised), strain energy
    shares) of the elastic modes of the linearised train (rigid rotations left out)."""
    from scipy.linalg import eigh

    tr = gm.train
    Km = gm.K.copy()
    for mesh in tr.meshes:
        g = gm.G[mesh.name][0]
        Km += mesh.mean * np.outer(g, g)
    w2, V = eigh(Km, gm.M)
    elastic = w2 > 1e-9 * np.max(np.abs(w2))
    w2, V = w2[elastic], V[:, elastic]
    ix = {c: i for i, c in enumerate(gm.coords)}
    parts = {}
    for mesh in tr.meshes:
        parts[f"mesh {mesh.name}"] = mesh.mean * (gm.G[mesh.name][0] @ V) ** 2
    for ln in tr.links:
        r = np.zeros(len(gm.coords))
        r[ix[f"th_{ln.gears[0]}"]] = 1.0
        if ln.gears[1] != GROUND:
            r[ix[f"th_{ln.gears[1]}"]] = -1.0
        parts[f"link {ln.gears[0]}-{ln.gears[1]}"] = ln.stiffness * (r @ V) ** 2
    if gm.level != "torsional":
        for g, gear in tr.gears.items():
            rows = [ix[c] for c in (f"u_{g}", f"x_{g}", f"y_{g}") if c in ix]
            parts[f"bearing {g}"] = gear.bearing_stiffness * np.sum(V[rows] ** 2, axis=0)
    total = np.einsum("ik,ij,jk->k", V, Km, V)
    energy = {k: v / total for k, v in parts.items()}
    return np.sqrt(w2) / (2 * np.pi), V, energy


def excitation_orders(train, mesh_harmonics: int = 3, shaft_orders: bool = False):
    """(orders, fixed): the :class:`Order` lines of `train` (mesh orders and their first
    `mesh_harmonics` harmonics, one line per distinct mesh frequency; the torques' and motor
    motions' orders; with `shaft_orders`, once per revolution of each distinct shaft speed)
    and the (label, Hz) of its fixed-frequency excitations."""
    if isinstance(mesh_harmonics, bool) or not isinstance(mesh_harmonics, (int, np.integer)) \
            or mesh_harmonics < 1:
        raise InputError(f"mesh_harmonics must be a whole number >= 1, got {mesh_harmonics!r}")
    ref = train.speed_gear
    groups: dict[Fraction, list[str]] = {}
    for m in train.meshes:
        groups.setdefault(train.mesh_order(m), []).append(m.name)
    orders = []
    for o, names in sorted(groups.items()):
        which = (f"all {len(names)} meshes" if 3 < len(names) == len(train.meshes)
                 else ", ".join(names))
        for h in range(1, mesh_harmonics + 1):
            orders.append(Order(order=float(o * h), kind="mesh", harmonic=h, meshes=tuple(names),
                                label=f"mesh x{h} ({which})"))
    fixed = []
    for tq in train.torques:
        if not tq.amplitude:
            continue
        if tq.order is not None:
            orders.append(Order(order=float(tq.order), kind="excitation", gears=(tq.gear,),
                                label=f"torque on {tq.gear}, order {tq.order}"))
        else:
            fixed.append((f"torque on {tq.gear}", float(tq.frequency)))
    for ln in train.links:
        if ln.motion is None:
            continue
        mo = ln.motion
        if mo["order"] is not None:
            orders.append(Order(order=float(mo["order"]), kind="excitation", gears=(ln.gears[0],),
                                label=f"motor motion at {ln.gears[0]}, order {mo['order']}"))
        else:
            fixed.append((f"motor motion at {ln.gears[0]}", float(mo["frequency"])))
    if shaft_orders:
        speeds: dict[Fraction, list[str]] = {}
        for g, r in train.speed_ratios().items():
            speeds.setdefault(abs(r), []).append(g)
        for r, gs in sorted(speeds.items()):
            orders.append(Order(order=float(r), kind="shaft", gears=tuple(gs),
                                label=f"shaft x1 ({', '.join(gs)})"))
    return tuple(orders), tuple(fixed)


def campbell(gm_or_train, rpm=None, *, mesh_harmonics: int = 3, shaft_orders: bool = False,
             level: str | None = None) -> Campbell:
    """The Campbell diagram of a :class:`~anm.gears.GearModel` (or a
    :class:`~anm.gears.Train`, assembled at `level`, default its own) over the reference
    speeds `rpm` = (lowest, highest) [rpm] (default: the train's ``speed.rpm``)."""
    gm = _model(gm_or_train, level)
    tr = gm.train
    lo, hi = tr.rpm if rpm is None else rpm
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise InputError(f"rpm must be two speeds [rpm], got {rpm!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise InputError(f"the speed range must be 0 <= lowest < highest rpm, got {lo:g} to "
                         f"{hi:g}", source=tr.source)
    f, V, energy = linear_modes(gm)
    ratios = tr.speed_ratios()
    radius = np.array([tr.gears[c[3:]].base_radius * (1 if ratios[c[3:]] > 0 else -1)
                       if c.startswith("th_") else 1.0 for c in gm.coords])
    shapes = V * radius[:, None]
    if shapes.size:
        shapes = shapes / shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    orders, fixed = excitation_orders(tr, mesh_harmonics, shaft_orders)
    critical = []
    for o in orders:
        for k, fk in enumerate(f):
            n = 60.0 * fk / o.order
            if lo <= n <= hi:
                share = (sum(energy[f"mesh {m}"][k] for m in o.meshes) if o.kind == "mesh"
                         else np.nan)
                critical.append(CriticalSpeed(rpm=float(n), frequency=float(fk), mode=k,
                                              order=o, energy=float(share)))
    critical.sort(key=lambda c: (c.rpm, c.mode))
    return Campbell(name=tr.name, level=gm.level, speed_gear=tr.speed_gear, rpm=(lo, hi),
                    coords=list(gm.coords), frequencies=f, shapes=shapes, energy=energy,
                    orders=orders, fixed=fixed, critical=tuple(critical))


# ---- figures ---------------------------------------------------------------------------------


def _pyplot(path):
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


_STYLE = {"mesh": "-", "excitation": "-.", "shaft": ":"}


def campbell_plot(c: Campbell, ax=None, path=None, annotate: float = 0.1):
    """The diagram: modes (grey horizontal lines, labelled on the right; close ones share a
    label), order lines, fixed frequencies, critical speeds (circles, filled in proportion to
    the mesh energy share; those of a share >= `annotate`, and those of other orders, labelled
    with their speed in rpm; ``annotate=None``: none).  Returns the Axes; saves to `path`."""
    plt = _pyplot(path)
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(8, 5.2), dpi=120)
    lo, hi = c.rpm
    top = 1.1 * max(c.f_max, max((f for _, f in c.fixed), default=0.0), 1e-300)
    n = np.linspace(lo, hi, 2)
    groups = []                               # modes closer than 3 % of the height share a label
    for k, f in enumerate(c.frequencies):
        if f > top:
            continue
        ax.axhline(f, color="0.55", lw=0.9, ls="--", zorder=1)
        if groups and f - c.frequencies[groups[-1][-1]] < 0.03 * top:
            groups[-1].append(k)
        else:
            groups.append([k])
    for g in groups:
        f0, f1 = c.frequencies[g[0]], c.frequencies[g[-1]]
        text = (f" mode {g[0] + 1}: {f0:.0f} Hz" if len(g) == 1 else
                f" modes {g[0] + 1}-{g[-1] + 1}: {f0:.0f}-{f1:.0f} Hz")
        ax.text(hi, (f0 + f1) / 2, text, va="center", ha="left", fontsize=8, color="0.3",
                clip_on=False)
    for i, o in enumerate(c.orders):
        ax.plot(n, o.order * n / 60.0, _STYLE[o.kind], color=f"C{i % 10}", lw=1.4,
                label=f"order {o.order:.4g}: {o.label}")
    for j, (label, f) in enumerate(c.fixed):
        ax.axhline(f, color=f"C{(len(c.orders) + j) % 10}", lw=1.4, ls=(0, (6, 2, 1, 2)),
                   label=f"{label}: {f:.4g} Hz")
    drawn = False
    for cs in c.critical:
        if cs.frequency > top:
            continue
        share = cs.energy if np.isfinite(cs.energy) else np.inf
        ax.plot(cs.rpm, cs.frequency, "o", ms=7, mec="k", mfc=(0, 0, 0, min(max(share, 0), 1) if np.isfinite(share) else 0.0),
                zorder=3, label=None if drawn else "critical speed (fill: mesh energy share)")
        drawn = True
        if annotate is not None and not share < annotate:
            ax.annotate(f"{cs.rpm:.0f}", (cs.rpm, cs.frequency), textcoords="offset points",
                        xytext=(3, 5), fontsize=8)
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, top)
    ax.set_xlabel(f"speed of {c.speed_gear} [rpm]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(f"Campbell diagram of {c.name} ({c.level} model)\nmodes at mean mesh "
                 "stiffness (grey) against the excitation orders", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path)
        if own:
            plt.close(ax.figure)
    return ax


def _coord_label(name: str) -> str:
    kind, _, gear = name.partition("_")
    return f"{gear} R\u03b8" if kind == "th" else f"{gear} {kind}"


def mode_shapes_plot(c: Campbell, modes=None, path=None):
    """Bar charts of the mode shapes (`modes`: indices into ``c.frequencies``, default
    :meth:`Campbell.shown_modes`), one panel per mode.  Returns the Figure; saves to `path`."""
    plt = _pyplot(path)
    modes = c.shown_modes() if modes is None else list(modes)
    if not modes:
        raise InputError(f"{c.name}: no mode below {c.f_max:.4g} Hz (the highest mesh order at "
                         f"{c.rpm[1]:g} rpm) to draw; raise the speed range or the mesh "
                         "harmonics")
    ncol = 1 if len(modes) == 1 else 2
    nrow = -(-len(modes) // ncol)
    width = max(7.0, 0.45 * len(c.coords) * ncol + 2)
    fig, axes = plt.subplots(nrow, ncol, figsize=(width, 2.4 * nrow + 0.8), dpi=110,
                             squeeze=False, sharey=True)
    x = np.arange(len(c.coords))
    labels = [_coord_label(n) for n in c.coords]
    for ax, k in zip(axes.flat, modes):
        ax.bar(x, c.shapes[:, k], color=["C0" if n.startswith("th_") else "C1" for n in c.coords])
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=60 if len(x) > 6 else 0, fontsize=8)
        name, share = c.dominant(k)
        ax.set_title(f"mode {k + 1}: {c.frequencies[k]:.1f} Hz ({name}: {100 * share:.0f} % "
                     "of strain energy)", fontsize=9)
        ax.set_ylim(-1.1, 1.1)
        ax.grid(alpha=0.3, axis="y")
    what = "R\u03b8" if c.level == "torsional" else "R\u03b8 and translations"
    for ax in axes[:, 0]:
        ax.set_ylabel(f"modal displacement\n{what} / largest [-]", fontsize=9)
    for ax in list(axes.flat)[len(modes):]:
        ax.set_visible(False)
    fig.suptitle(f"Mode shapes of {c.name} ({c.level} model) below {c.f_max:.0f} Hz (the highest "
                 f"mesh order at {c.rpm[1]:g} rpm); rotations in each gear's running direction",
                 fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig
