"""A step of the branch as a Taylor series in the path parameter (pure numpy).

``U(a) = sum_p series[p] a**p`` for ``0 <= a <= length``: :class:`Step` holds one ANM step
(:mod:`anm.series` computes it), :func:`horner` evaluates a series, :func:`series_derivative`
differentiates one; :func:`geometric_tail` and :func:`without_geometric` find and remove the
geometric part a simple branch point ahead puts in a step's series.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .fourier import scatter


def horner(series: np.ndarray, a):
    """Evaluate ``sum_p series[p] a**p`` (a scalar or an array of path parameters)."""
    a = np.asarray(a, dtype=float)
    out = np.zeros(a.shape + series.shape[1:])
    for c in series[::-1]:
        out = out * a[..., None] + c
    return out


#: a series' last terms are geometric (Cochelin & Medale 2013) where each of the last
#: GEOMETRIC_ORDERS is the one before times one ratio alpha to GEOMETRIC_TOL relative
GEOMETRIC_ORDERS = 4
GEOMETRIC_TOL = 1e-3


def geometric_tail(series: np.ndarray, tol: float = GEOMETRIC_TOL):
    """(alpha, v) where the series' last terms are geometric, U_p = alpha^p v for the last
    :data:`GEOMETRIC_ORDERS` orders to `tol` relative, else None.

    Near a simple branch point the step's linear operator [J; t^T] is nearly singular, and its
    near-null direction, amplified at every order, becomes the whole of the last terms: the
    series is a regular one plus a geometric one sum (alpha a)^p v, whose pole at a = 1/alpha
    is the branch point (alpha > 0: ahead of the step; Cochelin and Medale, J. Comput. Phys.
    236, 2013).  The steps then shrink towards it one after another and may slide onto the
    other branch."""
    N = series.shape[0] - 1
    if N < GEOMETRIC_ORDERS + 2:
        return None
    last, before = series[N], series[N - 1]
    nb = before @ before
    if not (nb > 0 and np.isfinite(nb)):
        return None
    alpha = float(last @ before / nb)
    if alpha == 0.0:
        return None
    for p in range(N - GEOMETRIC_ORDERS + 1, N + 1):
        if np.linalg.norm(series[p] - alpha * series[p - 1]) > tol * np.linalg.norm(series[p]):
            return None
    return alpha, last / alpha ** N


def without_geometric(series: np.ndarray, alpha: float, v: np.ndarray) -> np.ndarray:
    """The series less its geometric part sum_{p>=1} (alpha a)^p v: the series of the branch
    through the branch point at a = 1/alpha, valid across it.  Order N, all geometric, is
    zero; the shape is kept."""
    p = np.arange(1, series.shape[0])
    out = series.copy()
    out[1:] -= (alpha ** p)[:, None] * v[None, :]
    out[-1] = 0.0
    return out


def series_derivative(series: np.ndarray) -> np.ndarray:
    """Coefficients of d/da of a Taylor series."""
    p = np.arange(1, series.shape[0])
    return series[1:] * p[:, None]


@dataclasses.dataclass
class Step:
    """One ANM step: ``U(a) = sum_p series[p] a**p`` for ``0 <= a <= length``.

    `s0` is the arclength of the step start along the branch, `corrected` whether its end point
    needed a Newton correction, `residual` the residual norm of the series at its end (before any
    correction), `U_end` the (corrected) end point from which the next step starts.

    On a harmonic lattice (:func:`anm.hbm.lattice`) `series` holds only the solved entries and
    `slots` their positions in the full vector of `full_size` (the others are exactly zero);
    :meth:`evaluate`, :meth:`derivative`, :attr:`U0` and `U_end` are full vectors either way.
    """

    series: np.ndarray
    length: float
    s0: float
    corrected: bool
    residual: float
    U_end: np.ndarray
    slots: np.ndarray | None = None
    full_size: int = 0
    #: sign of det [J(U0); t] from the step's own factorisation (NaN where unknown): a simple
    #: branch point between two steps changes it, a fold does not
    det_sign: float = np.nan

    def expand(self, x) -> np.ndarray:
        """Entries of the solved vector(s) as full vectors (identity without `slots`)."""
        return scatter(x, self.slots, self.full_size)

    @property
    def full_series(self) -> np.ndarray:
        return self.expand(self.series)

    @property
    def U0(self) -> np.ndarray:
        return self.expand(self.series[0])

    @property
    def order(self) -> int:
        return self.series.shape[0] - 1

    def evaluate(self, a):
        return self.expand(horner(self.series, a))

    def derivative(self, a):
        return self.expand(horner(series_derivative(self.series), a))
