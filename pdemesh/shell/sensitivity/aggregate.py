"""Kreisselmeier-Steinhauser aggregates and their derivatives.

One job: KS_rho(v) = max v + log(sum exp(rho (v - max v))) / rho (the container's ``ks_max``,
the same operations, so the same value to round-off), its weights dKS/dv (a softmax, sum 1),
and the KS lower bound of buckling factors F(lambda) = -lambda_1 KS_rho(-lambda / lambda_1)
with dF/dlambda (docs/theory.md, "Design sensitivities: the shell").
"""

from __future__ import annotations

import numpy as np


def ks(values: np.ndarray, rho: float) -> float:
    """KS upper bound of max(values); rho <= 0: the maximum."""
    values = np.ravel(values)
    m = float(values.max())
    if rho <= 0:
        return m
    return m + float(np.log(np.sum(np.exp(rho * (values - m))))) / rho


def ks_weights(values: np.ndarray, rho: float) -> np.ndarray:
    """dKS/dvalues (the softmax of rho values; rho <= 0: 1 at the largest)."""
    values = np.ravel(values)
    if rho <= 0:
        w = np.zeros(len(values))
        w[np.argmax(values)] = 1.0
        return w
    e = np.exp(rho * (values - values.max()))
    return e / e.sum()


def factor_ks(lam: np.ndarray, rho: float) -> float:
    """F = -lambda_1 KS_rho(-lambda / lambda_1), lambda ascending positive factors."""
    lam = np.asarray(lam, float)
    return float(lam[0] * -ks(-lam / lam[0], rho))


def factor_ks_weights(lam: np.ndarray, rho: float) -> np.ndarray:
    """dF/dlambda_j of :func:`factor_ks`. With w the KS weights of -lambda / lambda_1:
    dF/dlambda_j = w_j (j > 1) and dF/dlambda_1 = F / lambda_1 - sum_{j>1} w_j lambda_j /
    lambda_1 (F is homogeneous of degree 1: sum_j lambda_j dF/dlambda_j = F)."""
    lam = np.asarray(lam, float)
    if rho <= 0 or len(lam) == 1:
        out = np.zeros(len(lam))
        out[0] = 1.0
        return out
    w = ks_weights(-lam / lam[0], rho)
    out = w.copy()
    out[0] = factor_ks(lam, rho) / lam[0] - np.sum(w[1:] * lam[1:]) / lam[0]
    return out
