"""The rules every figure of anm follows, as one check of a matplotlib figure (used by
tests/test_figures.py on the plot functions and by tests/test_notebooks.py on every figure a
notebook draws).  Self-contained (matplotlib only): the notebook test runs this file's text
in the kernel.

- every axis that shows data has a label (its own, a shared axis' or the figure's
  supxlabel/supylabel) with a unit in brackets, ``[-]`` or "dimensionless" where there is none;
  a colour bar's label too; an axis whose tick labels name categories (a mode shape's
  coordinates) needs none;
- the figure says what it shows: a suptitle, or a title on every panel; no title of the
  "<name>: H = 16, 193 ANM steps" kind (which says how, not what);
- legends: at least 8 pt, no label twice.
"""

import re

from matplotlib.ticker import FixedLocator

UNIT = re.compile(r"\[[^\]]+\]|\bdimensionless\b")
HOW_NOT_WHAT = re.compile(r"\d+\s+ANM steps")
MIN_LEGEND_PT = 8


def _is_colorbar(ax) -> bool:
    return ax.get_label() == "<colorbar>"


def _shows_data(ax) -> bool:
    return ax.get_visible() and ax.axison and bool(ax.lines or ax.collections or ax.patches
                                                   or ax.images)


def _categorical(ax, which: str) -> bool:
    """Whether the axis names categories by its tick labels (``set_xticks(x, names)``: the
    coordinates of a mode shape): it needs no label and has no unit."""
    axis = ax.xaxis if which == "x" else ax.yaxis
    if not isinstance(axis.get_major_locator(), FixedLocator):
        return False
    texts = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
    number = re.compile(r"[-+\u2212]?[\d.]+(e[-+]?\d+)?")
    return bool(texts) and not all(number.fullmatch(s) for s in texts)


def _label(ax, which: str) -> str:
    """The label that names `ax`'s x or y axis: its own, a shared sibling's, the figure's."""
    own = ax.get_xlabel() if which == "x" else ax.get_ylabel()
    if own:
        return own
    group = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    for other in group.get_siblings(ax):
        lab = other.get_xlabel() if which == "x" else other.get_ylabel()
        if lab:
            return lab
    sup = getattr(ax.figure, "_supxlabel" if which == "x" else "_supylabel", None)
    return sup.get_text() if sup is not None else ""


def _titles(ax) -> list[str]:
    return [t for t in (ax.get_title(loc) for loc in ("left", "center", "right")) if t]


def problems(fig) -> list[str]:
    """What in `fig` breaks the rules, in words (empty: none)."""
    out = []
    name = (fig._suptitle.get_text() if getattr(fig, "_suptitle", None) is not None else "") \
        or next((t for ax in fig.axes for t in _titles(ax)), "") or f"figure {fig.number}"
    panels = [ax for ax in fig.axes if not _is_colorbar(ax) and _shows_data(ax)]
    for ax in fig.axes:
        if _is_colorbar(ax):
            lab = ax.get_ylabel() or ax.get_xlabel()
            if not UNIT.search(lab):
                out.append(f"{name}: colour bar label {lab!r} has no unit")
            continue
        if ax not in panels:
            continue
        for which in "xy":
            if _categorical(ax, which):
                continue
            lab = _label(ax, which)
            if not lab:
                out.append(f"{name}: an axes has no {which} label")
            elif not UNIT.search(lab):
                out.append(f"{name}: {which} label {lab!r} has no unit in brackets")
    legends = [ax.get_legend() for ax in panels] + list(fig.legends)
    for leg in legends:
        if leg is None:
            continue
        texts = [t.get_text() for t in leg.get_texts()]
        dup = sorted({t for t in texts if texts.count(t) > 1})
        if dup:
            out.append(f"{name}: legend entries repeated: {dup}")
        small = [t.get_fontsize() for t in leg.get_texts() if t.get_fontsize() < MIN_LEGEND_PT]
        if small:
            out.append(f"{name}: legend text of {min(small):g} pt (at least {MIN_LEGEND_PT})")
    sup = fig._suptitle.get_text() if getattr(fig, "_suptitle", None) is not None else ""
    if panels and not sup and not all(_titles(ax) for ax in panels):
        out.append(f"{name}: neither a suptitle nor a title on every panel")
    for t in [sup] + [t for ax in fig.axes for t in _titles(ax)]:
        if HOW_NOT_WHAT.search(t):
            out.append(f"title {t!r} says how it was computed, not what is shown")
    return out
