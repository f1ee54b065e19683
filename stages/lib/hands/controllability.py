"""The part of a planned contact force a finger cannot produce (000's jacNull), shared by the
synthesis and whole-hand stages.

For a contact-point Jacobian J (3 x k) and the planned force f, the joints' best fit is
alpha = (J^T J + lambda^2 I)^-1 J^T f (damped, so it stays defined at singularities) and the
residual f - J alpha is what no joint torque gives. Its derivative with respect to any
parameter p of J follows from d alpha = M^-1 (dJ^T f - (J^T dJ + dJ^T J) alpha):
d res = -(dJ alpha + J d alpha); with respect to f it is I - J M^-1 J^T.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class NullResidual:
    res: np.ndarray  # (B, 3) f - J alpha
    alpha: np.ndarray  # (B, k)
    Minv: np.ndarray  # (B, k, k)
    J: np.ndarray  # (B, 3, k)
    f: np.ndarray  # (B, 3)

    def d_param(self, dJ: np.ndarray) -> np.ndarray:
        """d res / d p (B, 3, P) for dJ = d J / d p (B, 3, k, P)."""
        J, alpha, f = self.J, self.alpha, self.f
        JtdJ = np.einsum("bai,bajp->bijp", J, dJ)
        rhs = (np.einsum("bajp,ba->bjp", dJ, f)
               - np.einsum("bijp,bj->bip", JtdJ + JtdJ.transpose(0, 2, 1, 3), alpha))
        dalpha = np.einsum("bij,bjp->bip", self.Minv, rhs)
        return -(np.einsum("bajp,bj->bap", dJ, alpha) + np.einsum("bai,bip->bap", J, dalpha))

    def d_force(self) -> np.ndarray:
        """d res / d f (B, 3, 3)."""
        return np.eye(3) - np.einsum("bai,bij,bcj->bac", self.J, self.Minv, self.J)


def null_residual(J: np.ndarray, f: np.ndarray, lam: float) -> NullResidual:
    k = J.shape[2]
    Minv = np.linalg.inv(np.einsum("bai,baj->bij", J, J) + lam**2 * np.eye(k))
    alpha = np.einsum("bij,baj,ba->bi", Minv, J, f)
    return NullResidual(f - np.einsum("bai,bi->ba", J, alpha), alpha, Minv, J, f)
