"""Fold (turning point of omega) location on a sampled branch; numpy only, shared by the drivers.

A fold is an interior local extremum of omega along the branch.  It is refined by fitting a
parabola omega(s) through the three samples around the extremum, with s the cumulative arc length
of the branch in (omega, x-norm) coordinates, and taking its vertex.  The accuracy is therefore
that of the peer's step size at the fold (error ~ ds^2 .. ds^3), not of the peer's own fold
detection (none of the peers here has one for this case).
"""

from __future__ import annotations

import json
import sys

import numpy as np

DUFFING = dict(c=0.1, k=1.0, gamma=0.1, F=0.18, omega_start=0.5, omega_end=1.6)

# The smoothed one-DOF gear pair of systems/gear_pair_natural.yaml (thesis eq. 26):
#   x'' + 2 zeta x' + k(t) g(x) = F,   k(t) = 1 + dk/pi sum_{j=1..8} sin(j pi d)/j cos(j omega t),
#   g(x) = x + sqrt((x-1)^2 + 4 eta^2)/2 - sqrt((x+1)^2 + 4 eta^2)/2   (smoothed backlash),
# omega 0.3 -> 1.5 from the static-like solution x ~ x0 (g(x0) ~ F).
GEAR = dict(zeta=0.0706, F=0.473, eta=0.05, d=0.7, dk=0.9091, omega_start=0.3, omega_end=1.5,
            x0=1.47)
GEAR_NK = 8  # harmonics of the mesh stiffness k(t)


def gear_k(theta, xp=np):
    """Mesh stiffness k at phase theta = omega t (xp: numpy or jax.numpy)."""
    d, dk = GEAR["d"], GEAR["dk"]
    return 1.0 + dk / np.pi * sum(np.sin(j * np.pi * d) / j * xp.cos(j * theta)
                                  for j in range(1, GEAR_NK + 1))


def gear_g(x, xp=np):
    """Smoothed backlash (deadzone of half-width 1, smoothing eta) (xp: numpy or jax.numpy)."""
    e2 = 4.0 * GEAR["eta"] ** 2
    return x + 0.5 * xp.sqrt((x - 1.0) ** 2 + e2) - 0.5 * xp.sqrt((x + 1.0) ** 2 + e2)


def folds_from_branch(omega, amp) -> list[float]:
    omega = np.asarray(omega, float)
    amp = np.asarray(amp, float)
    ds = np.hypot(np.diff(omega), np.diff(amp))
    s = np.concatenate([[0.0], np.cumsum(ds)])
    d = np.diff(omega)
    out = []
    for i in range(1, len(omega) - 1):
        if d[i - 1] * d[i] < 0:
            ss, ww = s[i - 1:i + 2], omega[i - 1:i + 2]
            a, b, c = np.polyfit(ss - ss[1], ww, 2)
            out.append(float(c - b * b / (4 * a)) if a != 0 else float(ww[1]))
    return out


def emit(folds, wall_s, H, notes="", **extra) -> None:
    print(json.dumps({"folds": [float(f) for f in folds], "wall_s": float(wall_s),
                                  "H": H, "notes": notes, **extra}))
    sys.stdout.flush()


def skip(reason: str) -> None:
    print(json.dumps({"skip": reason}))
    sys.stdout.flush()
