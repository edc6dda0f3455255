"""Idler bearing-force ellipse (thesis ch. 5, eqs. 66-85): the trajectory of the oscillating
meshing force on an idler gear, from the amplitudes A, B of one harmonic of the two meshing
forces, the mounting half-angle alpha between the lines of action and the meshing phase Gamma.

Quadrant-correct throughout (atan2 where the thesis writes arctan): eq. 76's phases and the
orientation of eq. 81, which alone is ambiguous by pi/2 (it does not say which semi-axis it
gives). Degenerate cases (sin delta = 0: the force oscillates along a line; K = J = 0: no force)
are handled. Several harmonics superpose: :func:`trajectory` sums them, each harmonic having its
own ellipse (:func:`ellipse`).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Ellipse:
    """One harmonic's force ellipse: f_x = a cos + b sin, f_y = c cos - d sin (eq. 75).

    K, J: amplitudes of the two components (eq. 76); delta: their phase difference;
    major, minor: semi-axes (p, q of eqs. 83-85, major >= minor); theta: angle of the major
    axis from x
    (in (-pi/2, pi/2]); line: whether the ellipse degenerates to a segment.
    """

    a: float
    b: float
    c: float
    d: float
    K: float
    J: float
    delta: float
    theta: float
    major: float
    minor: float
    line: bool

    def points(self, n: int = 200):
        """(f_x, f_y) over one period of the harmonic."""
        wt = np.linspace(0, 2 * np.pi, n)
        return self.a * np.cos(wt) + self.b * np.sin(wt), self.c * np.cos(wt) - self.d * np.sin(wt)


def coefficients(A, B, alpha, Gamma):
    """a, b, c, d of eqs. 71-74 (angles in radians)."""
    a = A * np.cos(alpha) + B * np.cos(alpha) * np.cos(Gamma)
    b = B * np.cos(alpha) * np.sin(Gamma)
    c = A * np.sin(alpha) - B * np.sin(alpha) * np.cos(Gamma)
    d = B * np.sin(alpha) * np.sin(Gamma)
    return a, b, c, d


def ellipse(A: float, B: float, alpha: float, Gamma: float, tol: float = 1e-12) -> Ellipse:
    """The force ellipse of one harmonic (eqs. 71-85)."""
    a, b, c, d = coefficients(A, B, alpha, Gamma)
    K, J = np.hypot(a, b), np.hypot(c, d)
    phi, gamma = np.arctan2(b, a), np.arctan2(-d, c)           # eq. 76, quadrant-correct
    delta = phi - gamma
    # eq. 81 with atan2: the angle of the *major* axis
    theta = 0.5 * np.arctan2(2 * K * J * np.cos(delta), K**2 - J**2)
    # eqs. 84-85 in an equivalent form free of cancellation: with the major-axis theta, the
    # denominators are the eigenvalues lambda+- of [[K^2, KJ cos d], [KJ cos d, J^2]] times
    # (K J sin d)^2 / (lambda+ lambda-); so major = sqrt(lambda+), and major * minor = K J |sin d|
    # (the area), which gives the minor axis without subtracting nearly equal numbers
    lam = 0.5 * (K**2 + J**2 + np.hypot(K**2 - J**2, 2 * K * J * np.cos(delta)))
    major = float(np.sqrt(lam))
    area = K * J * abs(np.sin(delta))
    scale = max(K, J, 1e-300)
    line = bool(area <= tol * scale * scale)
    minor = 0.0 if line or major == 0.0 else float(area / major)
    return Ellipse(a=float(a), b=float(b), c=float(c), d=float(d), K=float(K), J=float(J),
                   delta=float(delta), theta=float(theta), major=major, minor=minor, line=line)


def trajectory(harmonics, alpha: float, omega_t) -> tuple[np.ndarray, np.ndarray]:
    """The superposed force (f_x, f_y) at phases omega_t, from a list of
    (n, A_n, B_n, Gamma_n[, phi_n]) for harmonics n of the mesh frequency (eqs. 66-68)."""
    wt = np.asarray(omega_t, dtype=float)
    fx = np.zeros_like(wt)
    fy = np.zeros_like(wt)
    for h in harmonics:
        n, A, B, G = h[:4]
        ph = h[4] if len(h) > 4 else 0.0
        f12 = A * np.cos(n * wt + ph)
        f23 = B * np.cos(n * wt + ph - G)
        fx += (f12 + f23) * np.cos(alpha)
        fy += (f12 - f23) * np.sin(alpha)
    return fx, fy


def parametric_study(path=None, A: float = 10.0, B: float = 7.0, alpha_deg: float = 30.0,
                     Gamma_deg: float = 45.0):
    """Figs. 42-45 style: the ellipse as alpha, Gamma, A and B vary about the base case."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 9), dpi=110)
    studies = [("alpha", [15, 30, 45, 60]), ("Gamma", [0, 45, 90, 135]), ("A", [5, 10, 15]),
               ("B", [3.5, 7, 10.5])]
    for ax, (name, values) in zip(axes.ravel(), studies):
        for v in values:
            kw = {"A": A, "B": B, "alpha": np.radians(alpha_deg), "Gamma": np.radians(Gamma_deg)}
            kw[name] = np.radians(v) if name in ("alpha", "Gamma") else v
            e = ellipse(**kw)
            x, y = e.points()
            unit = " deg" if name in ("alpha", "Gamma") else " N"
            ax.plot(x, y, label=f"{name} = {v}{unit}")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("f_x [N]")
        ax.set_ylabel("f_y [N]")
        ax.legend(fontsize=8)
        ax.set_title(f"{name} varied, the others at the base case")
    fig.suptitle("Idler bearing-force ellipse (eqs. 66-85): base case alpha = "
                 f"{alpha_deg:g} deg, Gamma = {Gamma_deg:g} deg, A = {A:g} N, B = {B:g} N",
                 fontsize=11)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig
