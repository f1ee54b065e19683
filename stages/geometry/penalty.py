"""The smooth one-sided penalty g(x) of 000 (collision and limit terms).

    g(x) = 0                                   x <= -eps
           x^3/(6 eps) + x^2/2 + eps x/2 + eps^2/6   -eps <= x <= eps
           x^2 + eps^2/3                       eps <= x

(000_7e9d3ee881eab68b.txt, "Collision Penalties"). It is C^2: value, slope and curvature meet
at both knots (0, 0, 0 at -eps; 4 eps^2/3, 2 eps, 2 at +eps). x is a penetration or a limit
violation, positive when violated.
"""
from __future__ import annotations

import numpy as np


def g(x: np.ndarray, eps: float) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    mid = x**3 / (6 * eps) + x**2 / 2 + eps * x / 2 + eps**2 / 6
    return np.where(x <= -eps, 0.0, np.where(x >= eps, x**2 + eps**2 / 3, mid))


def dg(x: np.ndarray, eps: float) -> np.ndarray:
    """g'(x)."""
    x = np.asarray(x, dtype=float)
    mid = x**2 / (2 * eps) + x + eps / 2
    return np.where(x <= -eps, 0.0, np.where(x >= eps, 2 * x, mid))


def sqrt_g(x: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The residual r = sqrt(g(x)) and dr/dx, for least squares (cost r^2 = g).

    g vanishes to third order at -eps, so g'/(2 sqrt g) -> 0 there; the derivative is taken
    as 0 where g is 0.
    """
    gv = g(x, eps)
    r = np.sqrt(gv)
    d = np.where(r > 1e-150, dg(x, eps) / (2 * np.where(r > 1e-150, r, 1.0)), 0.0)
    return r, d
