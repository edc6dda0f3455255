"""Branch diagrams and the other figures of anm (matplotlib, imported only when plotting).

Every figure follows the same rules (checked by tests/test_figures.py): axis labels with their
unit in brackets (``[-]`` for the dimensionless quantities of a system file), a title that says
what is shown, legends of at least :data:`LEGEND_FONTSIZE` points without repeated entries
(:func:`legend`), and no step markers unless asked for (``markers=True``, ``--markers``).
"""

from __future__ import annotations

import re

import numpy as np

#: the smallest legend font size [pt] of the figures
LEGEND_FONTSIZE = 8


def branch_diagram(branch, var: str | None = None, harmonic: int | None = None, ax=None,
                   path=None, per_step: int = 12, overlays=(), measure: str = "peak",
                   x=None, xlabel: str | None = None, yscale: float = 1.0,
                   ylabel: str | None = None, markers: bool = False, label: str | None = None,
                   color: str = "C0", title: str | None = None):
    """Continuation parameter against the amplitude of `var` (max |var(t)|, the magnitude of
    `harmonic`, with ``measure="rms"`` the RMS over a period, or ``measure(U)`` of the points'
    vectors U).  The curve is drawn from the
    step series (stable solid, unstable dashed, special points marked); ``markers=True`` marks
    the step end points too.  `x` maps parameter values to the abscissa (e.g. a gear model's
    ``rpm``), `yscale` multiplies the ordinate (e.g. to physical units): give `xlabel` and
    `ylabel` with their units then (the defaults are the system's dimensionless quantities,
    ``[-]``).  `label` names the branch in the legend (default "ANM branch"; give one per
    branch when several share the axes) and `color` its colour; `title` replaces the default
    (the system, what is drawn against what, the harmonics); a title already on `ax` is kept.
    Returns the matplotlib Axes; saves to `path` if given."""
    var = check_arguments(branch, var, harmonic)
    for sim in overlays:
        check_overlay(sim, var)
    own = ax is None
    ax = _axes(ax, path)
    s_dense, U = branch.dense(per_step)
    xmap = x or (lambda v: v)

    def measure_of(U_):
        if callable(measure):            # a function of the points (anm.units' norms)
            return measure(U_) * yscale
        if measure == "rms":
            return branch.rms(var, U=U_) * yscale
        return branch.amplitude(var, harmonic, U=U_) * yscale

    amp = measure_of(U)
    name = label or "ANM branch"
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
            ax.plot(xmap(U[:, -1]), y, style, lw=1.4, color=color, label=f"{name}, {label}")
    else:
        ax.plot(xmap(U[:, -1]), amp, "-", lw=1.4, color=color, label=name)
    if markers:
        ax.plot(xmap(branch.param), measure_of(branch.points), "o", ms=3, color=color,
                alpha=0.6, label=f"{name}: step ends")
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
    xlabel = xlabel or f"{branch.parameter} [-]"
    ylabel = ylabel or ((f"RMS {var}" if measure == "rms" else
                         f"max |{var}(t)|" if harmonic is None else f"|{var}| harmonic {harmonic}")
                        + " [-]")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title or not ax.get_title():
        ax.set_title(title or f"{branch.system.name}: {quantity(ylabel)} against "
                     f"{quantity(xlabel)} (harmonic balance, H = {branch.harmonics})")
    return _finish(ax, path, own)


def quantity(label: str) -> str:
    """An axis label without its unit: ``"shaft speed [rpm]"`` -> ``"shaft speed"``."""
    return re.sub(r"\s*\[[^\]]*\]\s*$", "", label)


def legend(ax, fontsize: float = LEGEND_FONTSIZE, **kwargs):
    """The legend of `ax` with one entry per label (the first artist drawn with it), in at
    least :data:`LEGEND_FONTSIZE` points; None when nothing is labelled.  For figures with
    several branches or repeated overlays on one axes."""
    handles, labels = ax.get_legend_handles_labels()
    seen = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    if not seen:
        return None
    return ax.legend(list(seen.values()), list(seen), fontsize=max(fontsize, LEGEND_FONTSIZE),
                     **kwargs)


def check_arguments(branch, var: str | None = None, harmonic: int | None = None,
                    source=None, option: str = "") -> str:
    """The unknown a branch diagram draws (`var`, default the branch's first), or an InputError
    before anything is drawn: `var` not an unknown of the branch (the unknowns listed, a close
    one suggested), `harmonic` outside 0..H.  `source`: the branch's file, for the message;
    `option`: the prefix of the argument names in it (``"--"`` for the command line)."""
    from .errors import InputError
    from .system import suggest

    where = None if source is None else str(source)
    torus = getattr(branch, "torus", None)
    var = (branch.variables[0] if torus is None else torus.names[0]) if var is None else var
    if var not in branch.variables and not (torus is not None and var in torus.names):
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
    """Grid and legend, then :func:`_finish_saved`."""
    ax.grid(alpha=0.3)
    legend(ax)
    return _finish_saved(ax, path, own)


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
        ax.set_ylabel(f"|{var}| of order k [-]")
    else:
        overlay_simulation(ax, sim, var)
        ax.set_ylabel(f"max |{var}(t)| [-]")
    ax.set_xlabel(f"{sim['parameter']} [-]")
    what = "tracked orders of the ramp" if sim["kind"] == "ramp" else \
        SWEEP_TITLES.get(sim["kind"], sim["kind"])
    ax.set_title(f"{sim.get('system_name', '')}: {what} (RK4)")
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
    ax.figure.colorbar(sc, ax=ax, label=f"{branch.parameter} [-]")
    for p in branch.special or []:
        mm = np.asarray(p["multipliers"])
        ax.plot(mm.real, mm.imag, "x", color="C3", ms=7, label="at the special points")
    ax.set_aspect("equal")
    ax.set_xlabel("Re(multiplier) [-]")
    ax.set_ylabel("Im(multiplier) [-]")
    ax.set_title(f"{branch.system.name}: Floquet multipliers along the branch")
    return _finish(ax, path, own)


def rattle_plot(ri, te: dict, backlash: dict, path=None, t_from: float = 0.0,
                title: str | None = None):
    """Transmission error of every mesh with its rattle index below (thesis figs. 28-30).

    `ri`: an :class:`anm.gears.rattle.RattleIndex`; `te`: mesh -> transmission error [m] at
    ``ri.t``; `backlash`: mesh -> backlash [m] (the lines at +-x_b/2).  The rattle index is
    drawn on a logarithmic axis (:func:`rattle_axis`): contact below RI = 1, impacts decades
    above.  Returns the figure; saves to `path` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(ri.ri)
    fig, axes = plt.subplots(2 * len(names), 1, figsize=(8, 2.2 * 2 * len(names) + 0.4),
                             sharex=True, dpi=110, squeeze=False)
    sel = ri.t >= t_from
    for k, name in enumerate(names):
        a, b = axes[2 * k, 0], axes[2 * k + 1, 0]
        a.plot(ri.t[sel], te[name][sel] * 1e6, lw=0.8, color="C0", label="transmission error")
        for s in (1, -1):
            a.axhline(s * backlash[name] / 2 * 1e6, color="C3", ls=":", lw=0.8,
                      label="±x_b/2 (half the backlash)")
        a.set_ylabel(f"x_r {name} [um]")
        b.plot(ri.t[sel], ri.ri[name][sel], lw=0.8, color="C1", label="rattle index")
        rattle_axis(b, ri.ri[name][sel])
        b.set_ylabel(f"RI {name} [-]")
        b.set_title(f"mesh {name}: RMS RI {ri.rms[name]:.3g} ({ri.db[name]:.1f} dB)",
                    fontsize=9, loc="right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title or "Transmission error and rattle index of every mesh (RK4, exact model)",
                 fontsize=11)
    figure_legend(fig)
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig


def figure_legend(fig, columns: int = 4):
    """One legend for the whole figure below its panels, where it hides no data: each label of
    its axes once, in `columns` columns of at least :data:`LEGEND_FONTSIZE` points; then the
    layout (``tight_layout`` above it)."""
    seen = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    rows = -(-len(seen) // columns)
    fig.tight_layout(rect=(0, (0.22 * rows + 0.1) / fig.get_figheight(), 1, 1))
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=columns,
                   fontsize=LEGEND_FONTSIZE, frameon=False)


def rattle_axis(ax, values=()):
    """A rattle-index axis that reads well: logarithmic (contact below RI = 1, impacts decades
    above; zeros, the samples the authenticity threshold removes, left out), decade ticks
    written as plain numbers (0.01, 0.1, 1, 10, ...), limits from the decades of `values`, and
    the line RI = 1 (contact loss possible above it)."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    lo = np.floor(np.log10(np.percentile(v, 1))) if v.size else -2.0
    hi = np.ceil(np.log10(v.max())) if v.size else 1.0
    ax.set_yscale("log", nonpositive="mask")
    ax.set_ylim(10.0 ** min(max(lo, -4.0), -1.0), 10.0 ** max(hi, 1.0))
    ax.yaxis.set_major_locator(LogLocator(base=10, numticks=8))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="RI = 1 (rattle threshold)")
    return ax


def rattle_threshold_plot(raw, kept, path=None, title: str | None = None):
    """The authenticity threshold of eq. 62 at work (thesis figs. 34-35): for every mesh, the
    rattle index without it (`raw`, eq. 50, grey) behind the index with it (`kept`, colour),
    and a red dot on each sample above RI = 1 that the threshold removes (|F_D| below it): the
    spurious peaks stay visible instead of hidden under the other curve.  `raw` and `kept` are
    :class:`anm.gears.rattle.RattleIndex` of the same record.  Returns the figure; saves to
    `path` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(raw.ri)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.3 * len(names) + 0.5), sharex=True,
                             dpi=110, squeeze=False)
    for ax, k in zip(axes[:, 0], names):
        r, q = np.asarray(raw.ri[k]), np.asarray(kept.ri[k])
        ax.plot(raw.t, r, lw=0.8, color="0.6", label="eq. 50, no threshold")
        ax.plot(kept.t, q, lw=0.8, color="C0", label="eq. 62, with the threshold")
        removed = (q == 0) & (r > 1)
        ax.plot(raw.t[removed], r[removed], ".", ms=3, color="C3",
                label="removed by the threshold (RI > 1, |F_D| small)")
        rattle_axis(ax, r)
        ax.set_ylabel(f"RI {k} [-]")
        ax.set_title(f"mesh {k}: {int(removed.sum())} samples above 1 removed", fontsize=9,
                     loc="right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title or "Rattle index with and without the authenticity threshold (eq. 62)",
                 fontsize=11)
    figure_legend(fig, columns=2)
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig


# --- sweeps, ramps and spectra of `anm simulate` ----------------------------------------------

def train_units(gm, var: str) -> tuple[float, str]:
    """(factor, unit) that turn unknown `var` of geartrain model `gm` (an
    :class:`anm.gears.GearModel`) into the unit shown: transmission errors and translations in
    um, rotations in rad, their rates in rad/s and m/s."""
    base = var[2:] if var.startswith("v_") else var
    try:
        s = gm.scale(var)
    except (ValueError, IndexError):          # not a coordinate of the model
        return 1.0, ""
    if base.startswith("th_"):
        return s, "rad/s" if var.startswith("v_") else "rad"
    if var.startswith("v_"):
        return s, "m/s"
    return s * 1e6, "um"


def speed_axis(gm, parameter: str = "omega"):
    """(map, label) of the abscissa: the reference gear's speed in rpm for a geartrain model
    `gm` (GearModel.rpm), else the parameter itself."""
    if gm is None:
        return (lambda v: np.asarray(v)), f"{parameter} [-]"
    return gm.rpm, f"speed of {gm.train.speed_gear} [rpm]"


def _with_unit(text: str, unit: str) -> str:
    """The label with its unit; ``[-]`` for a dimensionless one (no unit)."""
    return f"{text} [{unit or '-'}]"


#: what each kind of simulation file shows, for titles
SWEEP_TITLES = {"sweep-up": "run-up", "sweep-down": "run-down", "steady": "steady states"}


def sweep_plot(sims, var: str | None = None, branch=None, jumps=(), x=None,
               xlabel: str | None = None, yscale: float = 1.0, unit: str = "", path=None,
               ax=None):
    """The RK4 sweeps and steady states of `sims` (dicts of :func:`anm.io.load_simulation`):
    the peak max |var(t)| against the parameter, over the ANM `branch` where one is given
    (stable solid, unstable dashed, folds: :func:`branch_diagram` without its step points; its
    stability is computed, once, where the branch lacks it), the detected `jumps`
    (:class:`anm.timeint.Jump`) as arrows from the last point before to the first after.  `x` maps the parameter to the abscissa (e.g. GearModel.rpm), `yscale` and
    `unit` the amplitude to its unit.  The title says what is drawn ("run-up and run-down
    (RK4) over the ANM branch")."""
    from matplotlib.lines import Line2D

    sims = list(sims)
    if not sims:
        raise ValueError("sweep_plot needs at least one simulation")
    var = var or sims[0]["variables"][0]
    for sim in sims:
        check_overlay(sim, var, overlay=False)
    own = ax is None
    ax = _axes(ax, path)
    xmap = x or (lambda v: np.asarray(v))
    parameter = str(sims[0]["parameter"])
    if branch is not None:
        var = check_arguments(branch, var)
        if not branch.has_stability() and branch.parameter in branch.system.parameters:
            try:                    # stable and unstable segments: computed once if missing
                branch.stability()
            except Exception:  # noqa: BLE001 - then the branch is drawn as one curve
                branch.floquet = None
        branch_diagram(branch, var=var, ax=ax, x=xmap, yscale=yscale)
        # the sweep is the subject here: the branch without its step markers
        for line in list(ax.lines):
            if line.get_label() == "step end points" or \
                    line.get_label().startswith("under-resolved"):
                line.remove()
    for sim in sims:
        marker, color, label = SWEEP_MARKERS.get(sim["kind"], ("x", "k", sim["kind"]))
        ax.plot(xmap(sim["points/value"]), np.asarray(sim[f"points/peak/{var}"]) * yscale,
                marker, ms=5, mfc="none", color=color, ls="none", label=f"RK4 {label}",
                zorder=3)
    for j in jumps:
        color = SWEEP_MARKERS["sweep-up" if j.direction == "up" else "sweep-down"][1]
        ax.annotate("", xy=(float(xmap(j.after)), j.amplitude_after * yscale),
                    xytext=(float(xmap(j.before)), j.amplitude_before * yscale),
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=1.2, shrinkA=3,
                                    shrinkB=3), zorder=4)
    ax.set_xlabel(xlabel or f"{parameter} [-]")
    ax.set_ylabel(_with_unit(f"max |{var}(t)|", unit))
    kinds = [SWEEP_TITLES.get(s["kind"], s["kind"]) for s in sims]
    what = " and ".join(dict.fromkeys(kinds))
    name = sims[0].get("system_name", "")
    ax.set_title(f"{name + ': ' if name else ''}{what} (RK4)"
                 + (" over the ANM branch" if branch is not None else ""))
    _finish(ax, None, False)
    if jumps:
        handles, labels = ax.get_legend_handles_labels()
        handles.append(Line2D([], [], color="0.3", lw=1.2, marker=">", ms=5))
        labels.append(f"jumps found ({len(jumps)})")
        ax.legend(handles, labels, fontsize=8)
    return _finish_saved(ax, path, own)


def _finish_saved(ax, path, own):
    """Save the figure of `ax` to `path` (if given), closing it where this call made it."""
    import matplotlib.pyplot as plt

    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path)
        if own:
            plt.close(ax.figure)
    return ax


def ramp_plot(r, var: str, x=None, xlabel: str | None = None, yscale: float = 1.0,
              unit: str = "", order_scale: float = 1.0, order_of: str = "omega", path=None,
              ax=None, title: str | None = None):
    """The tracked orders of ramp `r` (:class:`anm.timeint.Ramp`): amplitude of order k of
    `var` against the parameter (mapped by `x`); orders labelled as multiples of `order_of`
    (k times `order_scale`, e.g. a geartrain's mesh order)."""
    own = ax is None
    ax = _axes(ax, path)
    xmap = x or (lambda v: np.asarray(v))
    for k in sorted(r.orders):
        ax.plot(xmap(r.order_param), r.orders[k][var] * yscale, "-", lw=1.2,
                label=f"order {_order_text(k * order_scale)}")
    ax.set_xlabel(xlabel or f"{r.parameter} [-]")
    ax.set_ylabel(_with_unit(f"|{var}| of the order", unit))
    ax.set_title(title or f"{var}: tracked orders of the ramp (RK4), multiples of {order_of}")
    return _finish(ax, path, own)


def _order_text(o: float) -> str:
    return f"{o:.6g}"


def order_map(spectra, x=None, xlabel: str | None = None, yscale: float = 1.0, unit: str = "",
              order_scale: float = 1.0, order_of: str = "omega", floor: float = 1e-3,
              path=None, ax=None, title: str | None = None):
    """Order map of a ramp: the amplitude of every order (``spectra``, an
    :class:`anm.timeint.OrderSpectra`) against the speed (`x` of its parameter) as a colour map
    on a log scale from `floor` times the largest amplitude, with its labelled colour bar; the
    mean (order 0) is left out.  Whole orders show as horizontal lines, a resonance at a fixed
    frequency as a curve of falling order.  Orders are multiples of `order_of` (times
    `order_scale`)."""
    import matplotlib.colors as mcolors

    own = ax is None
    ax = _axes(ax, path)
    xmap = x or (lambda v: np.asarray(v))
    keep = spectra.orders > 0                   # the mean apart: it would set the scale
    A = np.asarray(spectra.amplitude)[:, keep] * yscale
    top = float(np.max(A)) if A.size and np.max(A) > 0 else 1.0
    norm = mcolors.LogNorm(vmin=top * floor, vmax=top)
    mesh = ax.pcolormesh(xmap(spectra.param), spectra.orders[keep] * order_scale,
                         np.maximum(A, top * floor).T, norm=norm, cmap="viridis",
                         shading="nearest", rasterized=True)
    ax.figure.colorbar(mesh, ax=ax, label=_with_unit(f"|{spectra.name}| of the order", unit))
    ax.set_xlabel(xlabel or "parameter [-]")
    ax.set_ylabel(f"order [-] (multiples of {order_of})")
    ax.set_title(title or f"{spectra.name}: order map of the ramp (RK4, Hann windows of "
                 f"{spectra.window_periods} periods)")
    return _finish_saved(ax, path, own)


def waterfall(spectra, x=None, xlabel: str | None = None, yscale: float = 1.0,
              unit: str = "", order_scale: float = 1.0, order_of: str = "omega",
              lines: int = 30, path=None, title: str | None = None):
    """Waterfall of a ramp: order spectra (``spectra``, an :class:`anm.timeint.OrderSpectra`)
    at `lines` speeds evenly along it, drawn in 3-D (order, speed, amplitude) from the back,
    coloured by speed; the mean (order 0) is left out."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    xmap = x or (lambda v: np.asarray(v))
    fig = plt.figure(figsize=(8, 5.5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    keep = spectra.orders > 0                   # the mean apart: it would set the scale
    A = np.asarray(spectra.amplitude)[:, keep] * yscale
    idx = np.unique(np.linspace(0, len(spectra.param) - 1, min(lines, len(spectra.param)))
                    .round().astype(int))
    speeds = np.asarray(xmap(spectra.param), dtype=float)
    cmap = plt.get_cmap("viridis")
    lo, hi = speeds[idx].min(), speeds[idx].max()
    orders = spectra.orders[keep] * order_scale
    for i in idx[::-1]:
        c = cmap(0.0 if hi == lo else (speeds[i] - lo) / (hi - lo))
        ax.plot(orders, np.full_like(orders, speeds[i]), A[i], color=c, lw=1.0)
    ax.set_xlabel(f"order [-] (multiples of {order_of})", fontsize=9)
    ax.set_ylabel(xlabel or "parameter [-]", fontsize=9)
    ax.set_zlabel(_with_unit(f"|{spectra.name}|", unit), fontsize=9)
    ax.view_init(elev=28, azim=-60)
    ax.set_title(title or f"{spectra.name}: waterfall of the ramp's order spectra (RK4)",
                 fontsize=10)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.1, label=xlabel or "parameter [-]")
    if path is not None:
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
    return ax


def spectrum_plot(spectra, order_scale: float = 1.0, order_of: str = "omega", path=None,
                  title: str | None = None):
    """Spectra of steady states: one panel per signal of ``spectra`` (a list of
    :class:`anm.timeint.Spectrum`, one per speed), the amplitude of every harmonic as bars
    (one colour per speed), at its order (harmonic times `order_scale`), with the signal's
    unit on a log axis down to 1e-4 of the largest; the mean is left out (the summary lists
    it)."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    spectra = list(spectra)
    names = list(spectra[0].amplitude)
    cols = 1 if len(names) == 1 else 2
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7 * cols / 1.4, 2.6 * rows + 0.6), dpi=120,
                             squeeze=False)
    width = 0.8 / len(spectra)
    for ax, name in zip(axes.flat, names):
        for i, sp in enumerate(spectra):
            k = sp.harmonics
            ax.bar((k + (i - (len(spectra) - 1) / 2) * width) * order_scale,
                   sp.amplitude[name], width=width * order_scale, color=f"C{i}",
                   label=sp.label)
        top = max((float(np.max(sp.amplitude[name])) for sp in spectra
                   if sp.amplitude[name].size), default=0.0)
        if top > 0:                 # harmonics span decades: a log scale, 1e-4 of the largest
            ax.set_yscale("log")
            ax.set_ylim(top * 1e-4, top * 2)
        ax.set_ylabel(_with_unit(f"|{name}|", spectra[0].units.get(name, "")))
        ax.set_xlabel(f"order [-] (multiples of {order_of})")
        ax.grid(alpha=0.3)
        if len(spectra) > 1 or spectra[0].label:
            ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    fig.suptitle(title or "amplitude per harmonic of the steady state (RK4)", fontsize=11)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig


def physical_diagram(branch, var: str | None = None, norm: str | None = None,
                     harmonic: int | None = None, ax=None, path=None, overlays=(),
                     markers: bool = False):
    """The branch diagram in the system's units (:mod:`anm.units`): the norm `norm` of `var`
    (``rms``: alternating RMS, the mean removed; ``p2p``; ``max``: max |x(t)|; ``mean``; or the
    amplitude of `harmonic`) in its unit, against the speed [rpm] where the system has a speed
    scale and the branch is continued in omega, else against the parameter.  Defaults: the
    first quantity the system shows (a train: its first transmission error) and the system's
    norm; a system without units is drawn in model units (default norm max |x(t)|).  With
    the alternating RMS the static mean's range is said apart, on the figure.  `overlays`:
    simulation files (:func:`anm.io.load_simulation`) of the same system, drawn in the same
    units and norm; `markers`: the step end points too.  Returns the Axes; saves to `path`
    if given."""
    from .units import DIMENSIONLESS_NORM, norm as norm_of, quantity_label, simulation_values, \
        speed_label

    system = branch.system
    u = getattr(system, "units", None)
    if var is None and u is not None and u.show:
        var = u.show[0]
    var = check_arguments(branch, var, harmonic)
    for sim in overlays:
        check_overlay(sim, var)
    which = norm or (u.norm if u is not None else DIMENSIONLESS_NORM)
    scale = u.unknowns[var].scale if u is not None and var in u.unknowns else 1.0
    on_torus = branch.torus is not None and var in branch.torus.names
    i, w = (None if on_torus else branch.variables.index(var)), 2 * branch.H + 1
    in_rpm = u is not None and u.speed is not None and branch.parameter == "omega"

    def measure(U):
        if harmonic is not None:
            return branch.amplitude(var, harmonic, U=U)
        if on_torus:
            return norm_of(branch.coefficients(var, U), which, torus=True)
        return norm_of(np.asarray(U)[..., i * w:(i + 1) * w], which)

    own = ax is None
    ax = _axes(ax, path)
    xlabel = speed_label(system) if in_rpm else branch.parameter
    ylabel = quantity_label(system, var, which, harmonic)
    # a quantity without a unit is dimensionless: said as [-] (the figure rules)
    xlabel, ylabel = (lab if "[" in lab else f"{lab} [-]" for lab in (xlabel, ylabel))
    branch_diagram(branch, var=var, ax=ax, measure=measure, yscale=scale,
                   x=u.rpm if in_rpm else None, xlabel=xlabel, ylabel=ylabel, markers=markers)
    for sim in overlays:
        marker, color, label = SWEEP_MARKERS.get(sim["kind"], ("x", "k", sim["kind"]))
        xs, ys = simulation_values(sim, system, var, which, harmonic, in_rpm)
        if sim["kind"] == "ramp":
            ax.plot(xs, ys, "-", color="C5", lw=1, label=f"RK4 ramp, {label}")
        else:
            ax.plot(xs, ys, marker, ms=5, mfc="none", color=color, label=f"RK4 {label}")
    if which == "rms" and harmonic is None:      # the static mean, said in the legend
        mean = norm_of(branch.coefficients(var), "mean", torus=on_torus) * scale
        unit = f" {u.unknowns[var].unit}" if u is not None and var in u.unknowns else ""
        ax.plot([], [], " ", label=f"static mean (not drawn): {np.min(mean):.4g} .. "
                f"{np.max(mean):.4g}{unit}")
    what = ylabel.split(" [")[0]
    ax.set_title(f"{system.name}: {what} against {xlabel.split(' [')[0]} "
                 f"(ANM, H = {branch.harmonics})", fontsize=10)
    return _finish(ax, path, own)


def fold_curve_plot(curves, ax=None, path=None, per_step: int = 24, x=None,
                    xlabel: str | None = None, ylabel: str | None = None,
                    labels=None, title: str | None = None, crossings=()):
    """Two-parameter diagram of fold and period-doubling curves (:class:`anm.twoparam.Curve`):
    the special point's
    value of the first parameter (abscissa; `x` maps it, e.g. to rpm, with `xlabel`) against
    the second (ordinate), drawn from the series; the region between the two folds of a curve
    through a cusp (where the one-parameter branches have three solutions and jump) shaded;
    cusps and the curve's other limit points marked, and the codimension-two points
    `crossings` (:meth:`anm.twoparam.Curve.crossings`, computed by the caller: they cost a
    Floquet computation per sample).  The curves of one kind share a colour and a legend
    entry unless `labels` names each.  Returns the Axes; saves to `path`."""
    curves = list(curves) if isinstance(curves, (list, tuple)) else [curves]
    own = ax is None
    ax = _axes(ax, path)
    xmap = x or (lambda v: v)
    colors = {"fold": "C0", "period_doubling": "C3", "neimark_sacker": "C2"}
    filled = []
    for k, c in enumerate(curves):
        color = f"C{k}" if labels else colors.get(c.kind, "C2")   # one colour per kind
        lam, mu = c.dense(per_step)
        name = (labels[k] if labels else None) or c.label
        ax.plot(xmap(lam), mu, "-", color=color, lw=1.6, label=name)
        limits = c.limit_points()
        cusps = [p for p in limits if p.cusp]
        seen = len(cusps) == 1 and any(abs(cusps[0].lam - x) <= 1e-6 * abs(x) and
                                       abs(cusps[0].mu - y) <= 1e-6 * max(abs(y), 1e-300)
                                       for x, y in filled)
        if len(cusps) == 1 and not seen:     # (a cusp reached from both its folds: once)
            filled.append((cusps[0].lam, cusps[0].mu))
            # the region between the curve's two arms from the cusp, each arm extended by the
            # curves of the plot that start where it ends (the same folds continued further)
            i = np.searchsorted(c.dense_s(per_step), cusps[0].s)
            others = [o for o in curves if not o.cusps]
            arms = [_extended(lam[:i][::-1], mu[:i][::-1], others, per_step),
                    _extended(lam[i:], mu[i:], others, per_step)]
            x_poly = np.r_[arms[0][0][::-1], cusps[0].lam, arms[1][0]]
            y_poly = np.r_[arms[0][1][::-1], cusps[0].mu, arms[1][1]]
            ax.fill(xmap(x_poly), y_poly, color=color, alpha=0.15, lw=0,
                    label="multiple solutions (jumps)")
        for p in limits:
            ax.plot(xmap(p.lam), p.mu, "*" if p.cusp else "o", ms=10 if p.cusp else 6,
                    color="k" if p.cusp else color, mfc="none" if not p.cusp else "k",
                    label="cusp" if p.cusp else f"{c.free} turns back")
    for p in crossings:
        ax.plot(xmap(p.lam), p.mu, "D", ms=7, color="C1", mfc="none",
                label=p.name.split(" (")[0])
    c = curves[0]
    ax.set_xlabel(xlabel or f"{c.parameter} [-]")
    ax.set_ylabel(ylabel or f"{c.free} [-]")
    if ax.get_title() == "":
        what = " and ".join(dict.fromkeys(cc.label for cc in curves))
        ax.set_title(title or f"{c.system.name}: {what} in the ({c.parameter}, {c.free}) "
                     "plane")
    return _finish(ax, path, own)


def _extended(lam, mu, curves, per_step):
    """An arm of a curve (lam, mu from its cusp outwards) followed by the curve of `curves`
    (those without a cusp) that starts where it ends (to 1e-6), if any: the same fold
    continued further."""
    if len(lam) == 0:
        return lam, mu
    for other in curves:
        if not len(other.lam):
            continue
        if abs(other.lam[0] - lam[-1]) <= 1e-6 * abs(lam[-1]) and \
                abs(other.mu[0] - mu[-1]) <= 1e-6 * max(abs(mu[-1]), 1e-300):
            ol, om = other.dense(per_step)
            return np.r_[lam, ol], np.r_[mu, om]
    return lam, mu


def torus_plot(branch, i: int = -1, var: str | None = None, path=None, lines: int = 12,
               overlay=None):
    """The quasi-periodic solution at point `i` of a quasi-periodic branch, in three panels:
    `var` (default: the first unknown) over the torus (theta1 = omega t/period against theta2 =
    omega2 t), the torus' section at theta1 = 0 (var against its rate: the closed curve a
    stroboscopic RK4 record fills), and its largest `lines` spectral lines k1 omega + k2 omega2
    (labelled k1, k2).  `overlay`: an :class:`anm.timeint.Record` of the same system, its
    stroboscopic samples (one a period of omega) drawn on the section.  Returns the Figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .fourier import torus_values
    from .torus import grid
    from .torus import lines as spectral_lines

    t = branch.torus
    if t is None:
        raise ValueError("torus_plot draws a quasi-periodic branch (system.quasi_periodic)")
    var = var or t.names[0]
    i = int(i) % len(branch)
    C = branch.coefficients(var)[i]
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(13, 4.2), dpi=120)
    th1, th2, X = grid(C, 96, 96)
    m = a1.pcolormesh(th1, th2, X.T, shading="auto", cmap="viridis")
    fig.colorbar(m, ax=a1).set_label(f"{var} [-]")
    a1.set_xlabel("theta1 = omega t / period [rad]")
    a1.set_ylabel(f"theta2 = {t.frequency} t [rad]")
    a1.set_title(f"{var} on the torus")
    # the section theta1 = 0: var and its time derivative along theta2
    rate = None
    for cand in (var + "_dot", "v_" + var):
        if cand in t.names:
            rate = cand
    th = np.linspace(0, 2 * np.pi, 361)
    x = torus_values(C, np.zeros_like(th), th)
    y = None if rate is None else torus_values(branch.coefficients(rate)[i], np.zeros_like(th),
                                               th)
    a2.plot(x, y if y is not None else th, "-", color="C0", lw=1.6, label="torus (balance)")
    if overlay is not None:
        names = list(overlay.names)
        sx = overlay.signal(var)
        sy = overlay.signal(rate) if rate in names else None
        a2.plot(sx, sy if sy is not None else np.mod(branch.omega2[i] * overlay.t, 2 * np.pi),
                ".", ms=3, color="C1", label="RK4, once a period")
    a2.set_xlabel(f"{var} [-]")
    a2.set_ylabel(f"{rate} [-]" if rate else "theta2 [rad]")
    a2.set_title("section at theta1 = 0")
    spec = [r for r in spectral_lines(C, branch.omega[i] / branch.period, branch.omega2[i])
            if (r[0], r[1]) != (0, 0)][:lines]
    f = np.array([r[2] for r in spec])
    amp = np.array([r[3] for r in spec])
    floor = 0.3 * float(np.min(amp)) if amp.size else 1e-3
    a3.vlines(f, floor, amp, color="C2", lw=2, label=f"lines of {var}")
    a3.set_ylim(bottom=floor)
    for (k1, k2, fk, ak) in spec[:8]:
        a3.annotate(f"({k1},{k2})", (fk, ak), textcoords="offset points", xytext=(2, 3),
                    fontsize=8)
    a3.set_yscale("log")
    a3.set_xlabel("angular frequency k1 omega1 + k2 omega2 [rad/time]")
    a3.set_ylabel(f"amplitude of {var} [-]")
    a3.set_title("spectral lines")
    for ax in (a2, a3):
        ax.grid(alpha=0.3)
        legend(ax)
    fig.suptitle(f"{branch.system.name}: the quasi-periodic solution at {branch.parameter} = "
                 f"{branch.param[i]:.6g}, {t.frequency} = {branch.omega2[i]:.6g}")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
        plt.close(fig)
    return fig
