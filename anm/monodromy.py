"""Floquet multipliers from the monodromy matrix of the harmonic-balance orbit.

The periodic solution U is a truncated Fourier series; along it, the linearised equations of
the quadratic system are a linear DAE with periodic coefficients, in the phase theta of the
solved period (theta = g omega t / period on a harmonic lattice of g, one period = 2 pi):

    Jv(theta) dx + g Jd(theta) dx_theta = 0

Jv and Jd are the multipliers of the value and derivative signals in the terms (the same
multiplication operators the harmonic-balance Jacobian is built from, here as functions of
theta rather than as Fourier operators), with the anchored auxiliaries' relations replaced by
their linearised definitions dz = f'(B(theta)) dB, and omega held fixed (its row and column
dropped) for an autonomous system.  The algebraic unknowns are eliminated pointwise, leaving
``dx_C' = A(theta) dx_C`` for the m unknowns whose derivative is a signal; its monodromy matrix
over one period has the m Floquet multipliers as eigenvalues.

This is Hill's eigenproblem (:mod:`anm.floquet`) without its cost: the ODE is integrated by the
4-stage Gauss-Legendre method (order 8, A-stable) on N equal steps, every step map computed at
once (one batched solve) and multiplied by pairwise products, so a point costs O(N m^3 + N n H)
instead of O((m (2H+1))^3), and there is no selection of m exponents among m(2H+1) candidates.
N is chosen from the orbit's spectrum and the coefficients' size, and checked: the matrix is
computed with N and N/2 steps and accepted when the two differ by less than ``TOLERANCE``
(the N result is then about 2^8 times closer); else N is doubled, as long as each doubling
cuts the difference at least 8 times (where it does not, from 256 steps on, the coefficients
are not resolved: a pointwise block nearly singular somewhere along the orbit).

Where the method does not apply it says so (:func:`monodromy` returns None): the structure does
not pair derivative rows with derivative unknowns one to one, a pointwise block is singular, the
steps do not converge, or the monodromy matrix is too large for its small multipliers to be
accurate.  :func:`anm.floquet.floquet` then falls back to Hill's method.
"""

from __future__ import annotations

import functools

import numpy as np

from .fourier import harmonic_amplitudes, synthesis_matrices
from .functions import REGISTRY

#: accept the monodromy matrix when its N- and N/2-step values differ by less than this
#: (max abs entry, relative to max(1, |Phi|)); its error is then about 2^-8 of that
TOLERANCE = 1e-10
#: the largest number of steps per period tried before giving up (Hill's method then)
MAX_STEPS = 1 << 14
#: above this norm the monodromy matrix's small multipliers lose their accuracy to round-off
MAX_NORM = 1e6


@functools.lru_cache(maxsize=None)
def _gauss(s: int = 4):
    """(c, b, a): nodes, weights and Butcher matrix of the s-stage Gauss-Legendre method."""
    x, w = np.polynomial.legendre.leggauss(s)
    c, b = (x + 1) / 2, w / 2
    k = np.arange(s)
    V = c[:, None] ** k[None, :]
    Vint = c[:, None] ** (k + 1)[None, :] / (k + 1)[None, :]
    return c, b, Vint @ np.linalg.inv(V)


class Linearisation:
    """The host arrays of a harmonic balance that the pointwise linearisation needs (kept in
    ``hb.derived["linearisation"]``)."""

    def __init__(self, hb):
        ops, qs = hb.ops, hb.qs
        a = {f: np.asarray(getattr(ops, f)) for f in ops._fields}
        self.n, self.H, self.g = qs.n, hb.H, hb.stride
        self.diff = a["diff"]
        self.ia, self.ib, self.P = a["ia"], a["ib"], a["P"]
        # the known weights W(theta) (coefficient times time function) as Fourier series: their
        # degree (the known harmonics) is below M/2, so M samples give them exactly
        W = a["W"]
        M = W.shape[1]
        F = np.fft.rfft(W, axis=1) / M
        F[:, 1:] *= 2
        keep = np.flatnonzero(np.any(np.abs(F) > 1e-15 * max(np.abs(F).max(), 1e-300), axis=0))
        self.K = int(keep.max()) if keep.size else 0          # highest harmonic of W
        self.Wc = F[:, :self.K + 1]                           # complex coefficients 0..K
        self.Cv, self.v_dest = a["Cv"], a["v_dest"]
        self.Cd, self.d_dest = a["Cd"], a["d_dest"]
        self.anc_z, self.anc_B = a["anc_z"], a["anc_B"]
        self.anc_kind, self.anc_p = a["anc_kind"], a["anc_p"]
        self.phase = qs.phase
        n = self.n
        # rows and columns of the DAE: drop the phase row and omega's column (omega fixed)
        keep_rows = np.ones(n, bool)
        keep_cols = np.ones(n, bool)
        if qs.phase is not None:
            keep_rows[qs.phase[0]] = keep_cols[qs.phase[0]] = False
        self.keep_rows, self.keep_cols = keep_rows, keep_cols
        # value pairs on unknowns (not lambda), derivative pairs
        self.v_ok = self.v_dest[1] < n
        self.anchored = np.zeros(n, bool)
        self.anchored[self.anc_z] = True
        d_rows = set(int(e) for e, u in self.d_dest.T if not self.anchored[e] and keep_rows[e])
        d_cols = set(int(u) for e, u in self.d_dest.T
                     if not self.anchored[e] and keep_rows[e] and keep_cols[u])
        self.R = np.array(sorted(d_rows), dtype=int)
        self.C = np.array(sorted(d_cols), dtype=int)
        self.E = np.array([i for i in range(n) if keep_rows[i] and i not in d_rows], dtype=int)
        self.A = np.array([i for i in range(n) if keep_cols[i] and i not in d_cols], dtype=int)
        self._grids = {}
        self._scatter_v = np.zeros((self.Cv.shape[1], n * (n + 1)))
        self._scatter_v[np.arange(self.Cv.shape[1]), self.v_dest[0] * (n + 1) + self.v_dest[1]] = 1
        self._scatter_d = np.zeros((self.Cd.shape[1], n * n))
        self._scatter_d[np.arange(self.Cd.shape[1]), self.d_dest[0] * n + self.d_dest[1]] = 1
        # the states Hill's method reports (the natural ones): the monodromy must have as many
        n_d = sum(1 for i, f in enumerate(qs.forms) if f == "differential" and keep_rows[i])
        self.applies = len(self.R) == len(self.C) == n_d > 0 and not qs.cyclic

    # -- signals at phases theta -------------------------------------------------------------

    def _synthesis(self, theta):
        """E (nt, 2H+1) and d/dtau Ed at phases theta of the solved period, and the known
        weights W (T, nt) there (kept for the last few grids)."""
        key = (theta.size, float(theta[0]), float(theta[-1]))
        hit = self._grids.get(key)
        if hit is not None:
            return hit
        E, Ed = synthesis_matrices(self.H, theta, self.g)
        W = (self.Wc @ np.exp(1j * np.outer(np.arange(self.K + 1), theta))).real   # (T, nt)
        if len(self._grids) > 8:
            self._grids.clear()
        self._grids[key] = (E, Ed, W)
        return E, Ed, W

    def matrices(self, U, theta):
        """Jv, Jd (P, nt, n, n) at phases theta, for the points U (P, size) of the balance's
        layout."""
        n, P = self.n, U.shape[0]
        X = U[:, :-1].reshape(P, n, -1)
        E, Ed, W = self._synthesis(theta)
        nt = theta.size
        S = np.concatenate([np.ones((P, 1, nt)), X @ E.T, X[:, self.diff] @ Ed.T,
                            np.broadcast_to(U[:, -1:, None], (P, 1, nt))], axis=1)
        Wa, Wb = W * S[:, self.ib], W * S[:, self.ia]                   # (P, T, nt)
        Jv = np.zeros((P, nt, n * (n + 1)))
        Jd = np.zeros((P, nt, n * n))
        if self.Cv.shape[1]:
            gv = self.Cv[0] @ Wa + self.Cv[1] @ Wb                       # (P, Pv, nt)
            Jv += gv.transpose(0, 2, 1) @ self._scatter_v
        if self.Cd.shape[1]:
            gd = self.Cd[0] @ Wa + self.Cd[1] @ Wb
            Jd += gd.transpose(0, 2, 1) @ self._scatter_d
        Jv = Jv.reshape(P, nt, n, n + 1)[..., :n]
        Jd = Jd.reshape(P, nt, n, n)
        if self.anc_z.size:
            # dz = f'(B(theta)) dB replaces z's relation (see anm.hbm.hill_matrices)
            B = (X[:, self.anc_B] @ E.T).transpose(0, 2, 1)             # (P, nt, A)
            df = np.zeros_like(B)
            for i, fn in enumerate(REGISTRY):
                sel = self.anc_kind == i
                if sel.any():
                    df[..., sel] = np.asarray(fn.derivative(B[..., sel], self.anc_p[sel]))
            Jv[..., self.anc_z, :] = 0.0
            Jd[..., self.anc_z, :] = 0.0
            Jv[..., self.anc_z, self.anc_z] = 1.0
            for j, (z, b) in enumerate(zip(self.anc_z, self.anc_B)):
                Jv[..., z, b] -= df[..., j]
        return Jv, Jd

    def system_matrix(self, U, theta):
        """A(theta) (P, nt, m, m) of dx_C/dtheta = A dx_C at the points U (P, size); NaN at
        a point where a pointwise block is singular."""
        Jv, Jd = self.matrices(U, theta)
        R, C, E, A = self.R, self.C, self.E, self.A
        S = Jv[..., R, :][..., C]
        if E.size:
            X = _solve(Jv[..., E, :][..., A], Jv[..., E, :][..., C])
            S = S - Jv[..., R, :][..., A] @ X
        return -_solve(Jd[..., R, :][..., C], S) / self.g

    def spectrum_width(self, U) -> int:
        """The highest harmonic the coefficients carry: the orbit's significant harmonics
        (relative 1e-14) plus the known functions'."""
        X = U[:-1].reshape(self.n, -1)
        amp = harmonic_amplitudes(X).max(axis=0) if self.H else np.zeros(0)
        sig = np.flatnonzero(amp > 1e-14 * max(np.abs(X).max(), 1e-300))
        return int(sig.max() + 1 if sig.size else 0) * 2 + self.K


def _solve(A, B):
    """A^-1 B for stacks of small matrices, NaN where a matrix is singular (closed forms for
    1 x 1 and 2 x 2: numpy's batched solve costs about 0.5 us a matrix)."""
    m = A.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if m == 1:
            d = A[..., 0, 0]
            d = np.where(np.abs(d) > 1e-300, d, np.nan)
            return B / d[..., None, None]
        if m == 2:
            a, b, c, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
            det = a * d - b * c
            det = np.where(np.abs(det) > 1e-12 * np.maximum(np.abs(a * d), np.abs(b * c)),
                           det, np.nan)
            inv = np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2)
            return inv @ B / det[..., None, None]
    out = np.full(np.broadcast_shapes(A.shape[:-2], B.shape[:-2]) + B.shape[-2:], np.nan)
    ok = np.all(np.isfinite(A), axis=(-2, -1))
    try:
        out[ok] = np.linalg.solve(A[ok], np.broadcast_to(B, out.shape)[ok])
    except np.linalg.LinAlgError:          # some singular: one by one
        for i in zip(*np.nonzero(ok)):
            try:
                out[i] = np.linalg.solve(A[i], np.broadcast_to(B, out.shape)[i])
            except np.linalg.LinAlgError:
                pass
    return out


def linearisation(hb) -> Linearisation:
    """The pointwise linearisation of `hb` (its uniform layout: :attr:`HarmonicBalance.unmasked`)."""
    hb = hb.unmasked
    lin = hb.derived.get("linearisation")
    if lin is None:
        lin = hb.derived["linearisation"] = Linearisation(hb)
    return lin


def _step_maps(A_nodes, h, b, a):
    """Gauss-Legendre step maps (..., N, m, m) from A at the stages (..., N, s, m, m)."""
    *lead, N, s, m, _ = A_nodes.shape
    eye = np.eye(m)
    # stage system (I - h [a_ij A_j]) Y = [I; ...; I]
    K = -h * a[:, :, None, None] * A_nodes[..., None, :, :, :]       # (..., N, i, j, m, m)
    K = np.swapaxes(K, -3, -2).reshape(*lead, N, s * m, s * m)
    K += np.eye(s * m)
    Y = _solve(K, np.tile(eye, (s, 1))).reshape(*lead, N, s, m, m)
    return eye + h * ((A_nodes * b[:, None, None]) @ Y).sum(axis=-3)


def _product(maps):
    """maps[..., N-1, :, :] @ ... @ maps[..., 0, :, :] by pairwise products (N a power of
    two)."""
    while maps.shape[-3] > 1:
        maps = maps[..., 1::2, :, :] @ maps[..., 0::2, :, :]
    return maps[..., 0, :, :]


def monodromy_matrix(lin: Linearisation, U, N: int):
    """The monodromy matrices (P, m, m) over one period with N Gauss steps at the points U
    (P, size); NaN where singular."""
    c, b, a = _gauss()
    h = 2 * np.pi / N
    theta = (np.arange(N)[:, None] + c[None, :]) * h
    A = lin.system_matrix(U, theta.reshape(-1))
    P, _, m, _ = A.shape
    return _product(_step_maps(A.reshape(P, N, len(c), m, m), h, b, a))


def monodromy(hb, U):
    """The monodromy matrices of the points U (P, size: the balance's layout; or one point),
    as (Phi (P, m, m), N steps (P,), estimated error (P,)); a point where the method cannot be
    trusted (see the module docstring) has NaN in Phi.  None where it does not apply."""
    lin = linearisation(hb)
    if not lin.applies:
        return None
    U = hb.to_uniform(np.asarray(U, dtype=float))
    one = U.ndim == 1
    U = np.atleast_2d(U)
    P, m = U.shape[0], lin.C.size
    Phi = np.full((P, m, m), np.nan)
    steps, err = np.zeros(P, dtype=int), np.full(P, np.inf)
    # from 2 steps per period of the highest harmonic the coefficients carry (the check
    # doubles them until the result holds)
    width = max(lin.spectrum_width(u) for u in U)
    N = 32
    while N < 2 * width and N < MAX_STEPS:
        N *= 2
    todo = np.arange(P)
    half = monodromy_matrix(lin, U, N // 2)
    before = np.full(P, np.inf)
    while todo.size and N <= MAX_STEPS:
        full = monodromy_matrix(lin, U[todo], N)
        size = np.maximum(1.0, np.nanmax(np.abs(full), axis=(1, 2), initial=0.0))
        diff = np.max(np.abs(full - half), axis=(1, 2)) / size
        done = (diff < TOLERANCE) & (size <= MAX_NORM)
        # an order-8 method cuts the difference about 256 times per doubling once it is in
        # its range; where a doubling does not cut it 8 times the coefficients are not
        # resolved (a pointwise block near singular along the orbit): Hill's method there
        stalled = (N >= 256) & (diff > before[todo] / 8)
        lost = ~np.isfinite(diff) | (size > MAX_NORM) | stalled
        Phi[todo[done]], steps[todo[done]], err[todo[done]] = full[done], N, diff[done] / 255
        before[todo] = diff
        keep = ~(done | lost)
        todo, half, N = todo[keep], full[keep], 2 * N
    if one:
        return Phi[0], steps[0], err[0]
    return Phi, steps, err
