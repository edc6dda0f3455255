"""Branch diagrams (matplotlib, imported only when plotting)."""

from __future__ import annotations

import numpy as np


def branch_diagram(branch, var: str | None = None, harmonic: int | None = None, ax=None,
                   path=None, per_step: int = 12):
    """Continuation parameter against the amplitude of `var` (max |var(t)|, or the magnitude of
    `harmonic`).  The curve is drawn from the step series, the step end points are marked.
    Returns the matplotlib Axes; saves to `path` if given."""
    import matplotlib

    if ax is None and path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    var = var or branch.variables[0]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    _, U = branch.dense(per_step)
    amp = branch.amplitude(var, harmonic, U=U)
    ax.plot(U[:, -1], amp, "-", lw=1.4, color="C0", label="ANM branch (series)")
    ax.plot(branch.param, branch.amplitude(var, harmonic), "o", ms=3, color="C0", alpha=0.6,
            label="step end points")
    folds = branch.folds() if branch.steps else []
    if folds:
        fU = np.array([f["U"] for f in folds])
        ax.plot(fU[:, -1], branch.amplitude(var, harmonic, U=fU), "s", ms=6, mfc="none",
                color="C3", label="folds")
    ax.set_xlabel(branch.parameter)
    ax.set_ylabel(f"max |{var}(t)|" if harmonic is None else f"|{var}| harmonic {harmonic}")
    ax.set_title(f"{branch.system.name}: H = {branch.H}, {len(branch.steps)} ANM steps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if path is not None:
        ax.figure.tight_layout()
        ax.figure.savefig(path)
        if own:
            plt.close(ax.figure)
    return ax
