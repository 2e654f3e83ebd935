"""Gradient-based constraint weights for the augmented-Lagrangian backends.

w_j = min(1, |grad f|_inf / |grad c_j|_inf), from the gradients at one point (the start), so
that no constraint is steeper than the objective there; constraints are scaled down, never
up (docs/theory.md, "Constraint scaling in the augmented-Lagrangian backends").
"""

from __future__ import annotations

import numpy as np

__all__ = ["SCALINGS", "check_scaling", "gradient_weights"]

SCALINGS = ("gradient", "none")


def check_scaling(scaling: str) -> None:
    """A backend's ``scaling`` option: one of :data:`SCALINGS`, else ValueError."""
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {', '.join(SCALINGS)}, got {scaling!r}")


def gradient_weights(g, Je, Ji, scaling: str = "gradient") -> tuple[np.ndarray, np.ndarray]:
    """(w_eq, w_ineq) for objective gradient g and constraint Jacobians Je, Ji (rows)."""
    check_scaling(scaling)
    Je, Ji = np.atleast_2d(Je), np.atleast_2d(Ji)
    if scaling == "none":
        return np.ones(Je.shape[0]), np.ones(Ji.shape[0])
    gref = max(float(np.max(np.abs(g), initial=0.0)), 1e-8)

    def weights(J):
        jmax = np.max(np.abs(J), axis=1, initial=0.0)
        return np.where(jmax > gref, gref / np.maximum(jmax, 1e-300), 1.0)

    return weights(Je), weights(Ji)
