"""The smooth one-sided penalty g(x) of 000 (collision and limit terms).

    g(x) = 0                                          x <= -eps
           x^3/(6 eps) + x^2/2 + eps x/2 + eps^2/6    -eps <= x <= eps
           x^2 + eps^2/3                              eps <= x

(000_7e9d3ee881eab68b.txt, "Collision Penalties"). The middle cubic is (x + eps)^3 / (6 eps),
which is how it is evaluated here: no cancellation near -eps, never negative. g is C^2:
value, slope and curvature meet at both knots (0, 0, 0 at -eps; 4 eps^2/3, 2 eps, 2 at +eps).
x is a penetration or a limit violation, positive when violated.
"""
from __future__ import annotations

import numpy as np


def g(x: np.ndarray, eps: float) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    u = np.maximum(x + eps, 0.0)
    return np.where(x >= eps, x**2 + eps**2 / 3, u**3 / (6 * eps))


def dg(x: np.ndarray, eps: float) -> np.ndarray:
    """g'(x)."""
    x = np.asarray(x, dtype=float)
    u = np.maximum(x + eps, 0.0)
    return np.where(x >= eps, 2 * x, u**2 / (2 * eps))


def sqrt_g(x: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The residual r = sqrt(g(x)) and dr/dx, for least squares (cost r^2 = g).

    In the cubic part r = u^1.5 / sqrt(6 eps) with u = x + eps, so dr/dx = 1.5 sqrt(u/(6 eps)),
    which goes to 0 at -eps: r is C^1 everywhere.
    """
    x = np.asarray(x, dtype=float)
    u = np.maximum(x + eps, 0.0)
    big = x >= eps
    r_big = np.sqrt(np.where(big, x**2 + eps**2 / 3, 1.0))
    r = np.where(big, r_big, u**1.5 / np.sqrt(6 * eps))
    d = np.where(big, x / r_big, 1.5 * np.sqrt(u / (6 * eps)))
    return r, d


def limit_residuals(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (sqrt(g(x - hi)), sqrt(g(lo - x))) stacked (2n,) and their slopes with
    respect to x (2n,): the jointLimits term of 000 for coordinates x with bounds lo, hi."""
    r1, d1 = sqrt_g(x - hi, eps)
    r2, d2 = sqrt_g(lo - x, eps)
    return np.concatenate([r1, r2]), np.concatenate([d1, -d2])


#: margins of the penalty terms that keep a plan inside a bar (joint rate limits, the
#: fingertip's front hemisphere): a term aims RATE_MARGIN of its limit below it, or
#: FRONT_MARGIN of the tip radius in front of the tip's equator, so that the soft knot of g
#: (RATE_EPS, dimensionless) leaves the bar itself held
RATE_MARGIN = 0.05
FRONT_MARGIN = 0.05
RATE_EPS = 0.02


def rate_residuals(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Limit residuals of rates x given as fractions of their limits (both signs), aiming
    RATE_MARGIN under the limit: (2n,) residuals and their slopes, as limit_residuals."""
    bound = np.full(np.shape(x), 1.0 - RATE_MARGIN)
    return limit_residuals(x, -bound, bound, RATE_EPS)


def front_residuals(u_x: np.ndarray, r_tip: float) -> tuple[np.ndarray, np.ndarray]:
    """sqrt(g(FRONT_MARGIN - u_x / r_tip)) for contacts u on a fingertip of radius r_tip
    (last-link frame) and its slope with respect to u_x: contacts on the front hemisphere."""
    r, d = sqrt_g(FRONT_MARGIN - np.asarray(u_x, dtype=float) / r_tip, RATE_EPS)
    return r, -d / r_tip
