"""Branch diagrams (matplotlib, imported only when plotting)."""

from __future__ import annotations

import numpy as np


def branch_diagram(branch, var: str | None = None, harmonic: int | None = None, ax=None,
                   path=None, per_step: int = 12, overlays=(), measure: str = "peak",
                   x=None, xlabel: str | None = None, yscale: float = 1.0,
                   ylabel: str | None = None):
    """Continuation parameter against the amplitude of `var` (max |var(t)|, the magnitude of
    `harmonic`, or with ``measure="rms"`` the RMS over a period).  The curve is drawn from the
    step series, the step end points are marked.  `x` maps parameter values to the abscissa
    (e.g. a gear model's ``rpm``), `yscale` multiplies the ordinate (e.g. to physical units).
    Returns the matplotlib Axes; saves to `path` if given."""
    var = check_arguments(branch, var, harmonic)
    for sim in overlays:
        check_overlay(sim, var)
    own = ax is None
    ax = _axes(ax, path)
    s_dense, U = branch.dense(per_step)
    xmap = x or (lambda v: v)

    def measure_of(U_):
        if measure == "rms":
            return branch.rms(var, U=U_) * yscale
        return branch.amplitude(var, harmonic, U=U_) * yscale

    amp = measure_of(U)
    if branch.has_stability() and len(branch) > 1:
        # each dense sample takes the stability of its step; a step whose ends differ is split
        # at the fold it contains
        stable_pts = branch.stable
        fold_s = [f["s"] for f in branch.folds()]
        seg = np.searchsorted(branch.s, s_dense, side="right") - 1
        seg = np.clip(seg, 0, len(branch) - 2)
        st = stable_pts[seg].copy()
        change = stable_pts[seg] != stable_pts[seg + 1]
        for k in np.flatnonzero(change):
            inside = [f for f in fold_s if branch.s[seg[k]] <= f <= branch.s[seg[k] + 1]]
            cut = inside[0] if inside else 0.5 * (branch.s[seg[k]] + branch.s[seg[k] + 1])
            st[k] = stable_pts[seg[k]] if s_dense[k] < cut else stable_pts[seg[k] + 1]
        for flag, style, label in ((True, "-", "stable"), (False, "--", "unstable")):
            y = np.where(st == flag, amp, np.nan)
            # keep the curve connected where stability changes
            edge = np.flatnonzero(np.diff(st.astype(int)) != 0)
            y[edge + (0 if flag else 1)] = amp[edge + (0 if flag else 1)]
            y[edge + (1 if flag else 0)] = amp[edge + (1 if flag else 0)]
            ax.plot(xmap(U[:, -1]), y, style, lw=1.4, color="C0", label=f"ANM branch, {label}")
    else:
        ax.plot(xmap(U[:, -1]), amp, "-", lw=1.4, color="C0", label="ANM branch (series)")
    ax.plot(xmap(branch.param), measure_of(branch.points), "o", ms=3, color="C0", alpha=0.6,
            label="step end points")
    acc = getattr(branch, "accuracy", None)
    if acc is not None and len(acc.error) == len(branch):
        from .accuracy import UNDER_RESOLVED

        bad = acc.error > UNDER_RESOLVED
        if bad.any():
            ax.plot(xmap(branch.param[bad]), measure_of(branch.points[bad]), "x", ms=6,
                    color="C3", label=f"under-resolved (estimated error > {UNDER_RESOLVED:g})")
    special = branch.special
    if special is None:
        special = branch.folds() if branch.steps else []
    styles = {"fold": ("s", "C3", "fold"), "period_doubling": ("D", "C1", "period doubling"),
              "neimark_sacker": ("h", "C2", "Neimark-Sacker"),
              "branch_point": ("*", "C4", "branch point")}
    for kind, (marker, color, label) in styles.items():
        pts = [p for p in special if p["kind"] == kind]
        if pts:
            fU = np.array([p["U"] for p in pts])
            ax.plot(xmap(fU[:, -1]), measure_of(fU), marker, ms=7, mfc="none",
                    color=color, label=label)
    for sim in overlays:
        overlay_simulation(ax, sim, var)
    ax.set_xlabel(xlabel or branch.parameter)
    default = (f"RMS {var}" if measure == "rms" else
               f"max |{var}(t)|" if harmonic is None else f"|{var}| harmonic {harmonic}")
    ax.set_ylabel(ylabel or default)
    ax.set_title(f"{branch.system.name}: H = {branch.H}, {len(branch.steps)} ANM steps")
    return _finish(ax, path, own)


def check_arguments(branch, var: str | None = None, harmonic: int | None = None,
                    source=None, option: str = "") -> str:
    """The unknown a branch diagram draws (`var`, default the branch's first), or an InputError
    before anything is drawn: `var` not an unknown of the branch (the unknowns listed, a close
    one suggested), `harmonic` outside 0..H.  `source`: the branch's file, for the message;
    `option`: the prefix of the argument names in it (``"--"`` for the command line)."""
    from .errors import InputError
    from .system import suggest

    where = None if source is None else str(source)
    var = branch.variables[0] if var is None else var
    if var not in branch.variables:
        raise InputError(f"{option}var {var!r} is not an unknown of the branch"
                         f"{suggest(var, branch.variables)}; its unknowns: "
                         f"{', '.join(branch.variables)}", source=where)
    if harmonic is not None and not 0 <= harmonic <= branch.H:
        raise InputError(f"{option}harmonic {harmonic}: the branch has the harmonics 0 to "
                         f"H = {branch.H}; give one of them", source=where)
    return var


def check_overlay(sim: dict, var: str, source=None, overlay: bool = True) -> None:
    """An InputError if the simulation `sim` (:func:`anm.io.load_simulation`) has no unknown
    `var` to draw (`overlay`: on a branch diagram); `source`: its file, for the message."""
    from .errors import InputError
    from .system import suggest

    names = [str(n) for n in sim.get("variables", ())]
    if var not in names:
        raise InputError(("cannot overlay it: " if overlay else "") + "the simulation has no "
                         f"unknown {var!r}{suggest(var, names)} (its unknowns: "
                         f"{', '.join(names)})" + ("; is it of another system?" if overlay
                                                   else ""),
                         source=None if source is None else str(source))


def _axes(ax, path):
    import matplotlib

    if ax is None and path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    return ax


def _finish(ax, path, own):
    import matplotlib.pyplot as plt

    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path)
        if own:
            plt.close(ax.figure)
    return ax


SWEEP_MARKERS = {"sweep-up": ("^", "C2", "run-up"), "sweep-down": ("v", "C1", "run-down"),
                 "steady": ("o", "C4", "steady states")}


def overlay_simulation(ax, sim: dict, var: str):
    """Add the points of a simulation file (load_simulation) to a branch diagram."""
    check_overlay(sim, var)
    marker, color, label = SWEEP_MARKERS.get(sim["kind"], ("x", "k", sim["kind"]))
    if sim["kind"] == "ramp":
        for key in sorted(k for k in sim if k.startswith("orders/order_1/")):
            if key.endswith("/" + var):
                ax.plot(sim["order_param"], sim[key], "-", color="C5", lw=1,
                        label=f"ramp, order 1 of {var}")
        return ax
    ax.plot(sim["points/value"], sim[f"points/peak/{var}"], marker, ms=5, mfc="none",
            color=color, label=f"RK4 {label}")
    return ax


def simulation_plot(sim: dict, var: str | None = None, path=None, ax=None):
    """Peak of `var` against the parameter for sweeps / steady states; order amplitudes for a
    ramp."""
    var = var or sim["variables"][0]
    check_overlay(sim, var, overlay=False)
    own = ax is None
    ax = _axes(ax, path)
    if sim["kind"] == "ramp":
        for key in sorted(k for k in sim if k.startswith("orders/order_") and k.endswith("/" + var)):
            k = key.split("/")[1].split("_")[1]
            ax.plot(sim["order_param"], sim[key], "-", lw=1.2, label=f"order {k}")
        ax.set_ylabel(f"|{var}| of order k")
    else:
        overlay_simulation(ax, sim, var)
        ax.set_ylabel(f"max |{var}(t)|")
    ax.set_xlabel(str(sim["parameter"]))
    ax.set_title(f"{sim.get('system_name', '')}: {sim['kind']} (RK4)")
    return _finish(ax, path, own)


def multipliers_plot(branch, ax=None, path=None):
    """Floquet multipliers of every point in the complex plane, coloured by the parameter,
    against the unit circle (special points marked)."""
    own = ax is None
    ax = _axes(ax, path)
    m = np.asarray(branch.multipliers)
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8, label="unit circle")
    pc = np.repeat(branch.param, m.shape[1])
    sc = ax.scatter(m.real.ravel(), m.imag.ravel(), c=pc, s=10, cmap="viridis",
                    label="multipliers")
    ax.figure.colorbar(sc, ax=ax, label=branch.parameter)
    for p in branch.special or []:
        mm = np.asarray(p["multipliers"])
        ax.plot(mm.real, mm.imag, "x", color="C3", ms=7)
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.set_title(f"{branch.system.name}: Floquet multipliers")
    return _finish(ax, path, own)


def rattle_plot(ri, te: dict, backlash: dict, path=None, t_from: float = 0.0):
    """Transmission error of every mesh with its rattle index below (thesis figs. 28-30)."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(ri.ri)
    fig, axes = plt.subplots(2 * len(names), 1, figsize=(8, 2.2 * 2 * len(names)), sharex=True,
                             dpi=110, squeeze=False)
    sel = ri.t >= t_from
    for k, name in enumerate(names):
        a, b = axes[2 * k, 0], axes[2 * k + 1, 0]
        a.plot(ri.t[sel], te[name][sel] * 1e6, lw=0.8)
        for s in (1, -1):
            a.axhline(s * backlash[name] / 2 * 1e6, color="C3", ls=":", lw=0.8)
        a.set_ylabel(f"x_r {name} [um]")
        b.plot(ri.t[sel], ri.ri[name][sel], lw=0.8, color="C1")
        b.axhline(1.0, color="k", ls="--", lw=0.8)
        b.set_ylabel(f"RI {name}")
        b.set_yscale("symlog", linthresh=1.0)
        b.set_title(f"RMS {ri.rms[name]:.3g} ({ri.db[name]:.1f} dB)", fontsize=8, loc="right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig
