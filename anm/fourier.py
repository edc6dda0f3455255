"""The Fourier layout of one period and what is computed on it (pure numpy).

An unknown's coefficients are ``[c0, c1, s1, ..., cH, sH]``: ``x(tau) = c0 + sum_k ck cos(k tau)
+ sk sin(k tau)`` (:func:`slot_harmonics`: the harmonic of each slot); a vector of unknowns
stacks them, the continuation parameter last.  :func:`synthesize` samples series (by one
inverse FFT on a uniform grid), :func:`max_abs` and :func:`max_value` find their extrema to
round-off, :func:`scatter` places a harmonic lattice's entries in the full layout.
"""

from __future__ import annotations

import numpy as np


def slot_harmonics(H: int) -> np.ndarray:
    """The harmonic of each coefficient of the layout [c0, c1, s1, ..., cH, sH]."""
    return np.r_[0, np.repeat(np.arange(1, H + 1), 2)]


def synthesis_matrices(H: int, tau, scale: float = 1.0):
    """E (m, 2H+1) and Ed: ``E @ X`` samples the series X at the phases `tau`, ``Ed @ X`` its
    tau-derivative times `scale` (a lattice's stride g: d/dtau of harmonic k is g k)."""
    tau = np.asarray(tau, dtype=float)
    k = np.arange(1, H + 1)
    ct, st = np.cos(np.outer(tau, k)), np.sin(np.outer(tau, k))
    E = np.empty((tau.size, 2 * H + 1))
    E[:, 0], E[:, 1::2], E[:, 2::2] = 1.0, ct, st
    Ed = np.zeros_like(E)
    Ed[:, 1::2], Ed[:, 2::2] = -st * k * scale, ct * k * scale
    return E, Ed


def stretch(X, factor: int) -> np.ndarray:
    """Series X (..., 2H+1) as series of factor*H harmonics whose harmonic factor*k is X's k:
    the same function of time written on a base frequency `factor` times lower."""
    X = np.asarray(X)
    H = (X.shape[-1] - 1) // 2
    out = np.zeros(X.shape[:-1] + (2 * factor * H + 1,))
    out[..., 0] = X[..., 0]
    k = np.arange(1, H + 1)
    out[..., 2 * factor * k - 1] = X[..., 2 * k - 1]
    out[..., 2 * factor * k] = X[..., 2 * k]
    return out


def harmonic_amplitudes(X) -> np.ndarray:
    """max(|ck|, |sk|) of each harmonic k = 1..H of series X (..., 2H+1)."""
    X = np.abs(np.asarray(X))
    return np.maximum(X[..., 1::2], X[..., 2::2])


def scatter(x, slots: np.ndarray | None, size: int) -> np.ndarray:
    """Entries `x` (last axis) placed at `slots` of vectors of `size` zeros (x itself when
    `slots` is None): a harmonic-lattice vector in the full layout."""
    if slots is None:
        return x
    x = np.asarray(x)
    out = np.zeros(x.shape[:-1] + (size,))
    out[..., slots] = x
    return out


def _period_grid(tau: np.ndarray) -> bool:
    """Whether the phases are m uniform samples of one period, tau_0 + 2 pi j / m (to the
    rounding of phases computed as omega t)."""
    m = tau.size
    ideal = tau[0] + (2 * np.pi / m) * np.arange(m)
    return bool(np.max(np.abs(tau - ideal)) <= 1e-13 * max(1.0, float(np.max(np.abs(tau)))))


def _synthesize_grid(X: np.ndarray, tau0: float, m: int, deriv: int) -> np.ndarray:
    """:func:`synthesize` at tau_0 + 2 pi j / m, j < m (m >= 2H + 1), by one inverse FFT."""
    H = (X.shape[-1] - 1) // 2
    k = np.arange(1, H + 1)
    # x(tau_0 + s) = sum Re[(c_k - i s_k) e^{i k tau_0} (i k)^deriv e^{i k s}] (+ c_0)
    spec = np.zeros(X.shape[:-1] + (m // 2 + 1,), dtype=complex)
    spec[..., 1:H + 1] = ((X[..., 1::2] - 1j * X[..., 2::2]) * np.exp(1j * k * tau0)
                          * (1j * k) ** deriv * (m / 2))
    if deriv == 0:
        spec[..., 0] = X[..., 0] * m
    return np.fft.irfft(spec, n=m, axis=-1)


def synthesize(X: np.ndarray, tau: np.ndarray, deriv: int = 0) -> np.ndarray:
    """Values (or `deriv`-th tau-derivatives) of Fourier series ``X[..., 2H+1]`` at phases `tau`.

    Returns an array of shape ``X.shape[:-1] + tau.shape``.  Phases that sample one period
    uniformly (at least 2H + 1 and 64 of them) are done by one inverse FFT, the others term by
    term.
    """
    X = np.asarray(X, dtype=float)
    H = (X.shape[-1] - 1) // 2
    tau = np.asarray(tau, dtype=float)
    if tau.ndim == 1 and tau.size >= max(64, 2 * H + 1) and _period_grid(tau):
        return _synthesize_grid(X, tau[0], tau.size, deriv)
    k = np.arange(1, H + 1)
    ang = np.multiply.outer(tau, k)       # (..tau, H)
    c, s = X[..., 1::2], X[..., 2::2]
    # d^j/dtau^j of cos(k tau) = k^j cos(k tau + j pi/2)
    kj = k ** deriv
    shift = deriv * np.pi / 2
    cos_part = np.cos(ang + shift) * kj
    sin_part = np.sin(ang + shift) * kj
    out = np.einsum("...h,th->...t", c, cos_part.reshape(-1, H)) + \
        np.einsum("...h,th->...t", s, sin_part.reshape(-1, H))
    out = out.reshape(X.shape[:-1] + np.shape(tau))
    if deriv == 0:
        out = out + X[..., :1].reshape(X.shape[:-1] + (1,) * np.ndim(tau))
    return out


# -- series on a two-torus (anm.torus: an unknown's slots in theta2, each a series in tau) ------


def torus_values(C: np.ndarray, tau, theta2) -> np.ndarray:
    """X(tau, theta2) = sum_j sum_l C[..., j, l] phi_j(theta2) psi_l(tau) at the pairs
    (tau[i], theta2[i]) (the points of a trajectory: theta2 = omega2 t, tau = omega t/period),
    C (..., 2 H2 + 1, 2H + 1) in the layout [c0, c1, s1, ...] in both angles."""
    C = np.asarray(C, dtype=float)
    E1, _ = synthesis_matrices((C.shape[-1] - 1) // 2, tau)
    E2, _ = synthesis_matrices((C.shape[-2] - 1) // 2, theta2)
    return np.einsum("ij,...jk,ik->...i", E2, C, E1)


def torus_grid(C: np.ndarray, n1: int | None = None, n2: int | None = None):
    """(tau, theta2, X[..., tau, theta2]) of coefficients C (..., 2 H2 + 1, 2H + 1) on an
    n1 x n2 grid (default: four samples a coefficient in each angle, at least 64 and 32)."""
    C = np.asarray(C, dtype=float)
    n1 = n1 or max(4 * C.shape[-1], 64)
    n2 = n2 or max(4 * C.shape[-2], 32)
    tau = 2 * np.pi * np.arange(n1) / n1
    th = 2 * np.pi * np.arange(n2) / n2
    E1, _ = synthesis_matrices((C.shape[-1] - 1) // 2, tau)
    E2, _ = synthesis_matrices((C.shape[-2] - 1) // 2, th)
    return tau, th, np.einsum("aj,...jk,bk->...ba", E2, C, E1)


def torus_mean_square(C: np.ndarray) -> np.ndarray:
    """The mean over both angles of X^2 (Parseval in both), C (..., 2 H2 + 1, 2H + 1)."""
    C = np.asarray(C, dtype=float)
    w1 = np.r_[1.0, np.full(C.shape[-1] - 1, 0.5)]
    w2 = np.r_[1.0, np.full(C.shape[-2] - 1, 0.5)]
    return np.einsum("...ij,i,j->...", C ** 2, w2, w1)


def _rows(X, t, deriv):
    """Row p of X evaluated at its own phase t[p] (deriv-th derivative)."""
    H = (X.shape[-1] - 1) // 2
    k = np.arange(1, H + 1)
    ang = t[:, None] * k + deriv * np.pi / 2
    val = np.sum((X[:, 1::2] * np.cos(ang) + X[:, 2::2] * np.sin(ang)) * k ** deriv, axis=1)
    return val + (X[:, 0] if deriv == 0 else 0.0)


def max_abs(X: np.ndarray, start=None) -> np.ndarray:
    """max over one period of |x(tau)| for Fourier series ``X[..., 2H+1]``, accurate to round-off
    (dense sampling, then Newton on x'(tau) = 0 from the best sample).  `start`: the phases to
    refine from instead (one per series), where the caller already has dense samples."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    H = (X.shape[-1] - 1) // 2
    if start is None:
        m = max(64, 16 * H)
        tau = 2 * np.pi * np.arange(m) / m
        # samples by a zero-padded inverse FFT: O(m log m) time and O(m) memory per series
        vals = _synthesize_grid(X, 0.0, m, 0)
        j = np.argmax(np.abs(vals), axis=-1)
        t = tau[j]
        best = np.abs(np.take_along_axis(vals, j[..., None], -1)[..., 0])
    else:
        t = np.broadcast_to(np.asarray(start, dtype=float), X.shape[:-1]).copy()
        best = np.abs(_rows(X, t, 0))
    for _ in range(8):
        d2 = _rows(X, t, 2)
        ok = np.abs(d2) > 1e-300
        dt = np.where(ok, _rows(X, t, 1) / np.where(ok, d2, 1.0), 0.0)
        t = t - dt
        if np.all(np.abs(dt) <= 1e-15):            # converged (quadratically) to round-off
            break
    refined = np.abs(_rows(X, t, 0))
    return np.maximum(best, refined)


def max_value(X: np.ndarray) -> np.ndarray:
    """max over one period of x(tau) (signed; ``-max_value(-X)`` is the minimum) for Fourier
    series ``X[..., 2H+1]``, accurate to round-off as :func:`max_abs` (dense samples by an
    inverse FFT, then Newton on x'(tau) = 0 from the best one)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    H = (X.shape[-1] - 1) // 2
    m = max(64, 16 * H)
    tau = 2 * np.pi * np.arange(m) / m
    vals = _synthesize_grid(X, 0.0, m, 0)
    j = np.argmax(vals, axis=-1)
    t = tau[j]
    best = np.take_along_axis(vals, j[..., None], -1)[..., 0]
    for _ in range(8):
        d2 = _rows(X, t, 2)
        ok = np.abs(d2) > 1e-300
        dt = np.where(ok, _rows(X, t, 1) / np.where(ok, d2, 1.0), 0.0)
        t = t - dt
        if np.all(np.abs(dt) <= 1e-15):
            break
    return np.maximum(best, _rows(X, t, 0))
