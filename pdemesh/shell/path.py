"""Load paths of a shell analysis: one row per converged increment, tracked dofs, limit load.

One job: the ``path`` and ``limit_load_factor`` fields of
:class:`~pdemesh.shell.model.ShellResult`, shared by every backend and path-following
method. ``path`` is a pandas DataFrame with columns ``load_factor`` (-), ``max_displacement``
(the largest nodal translation magnitude, m), ``iterations`` (Newton iterations of the
increment, 0 if unknown) and one column ``u[node,dof]`` per tracked (node, dof) pair
(translations in m, rotation pseudo-vector components in rad; dofs as in
``pdemesh.shell.model``); a model with platens adds ``travel`` (m, the first platen's) and
``force`` (N, its force along its direction), ``force_1``, ... for the others
(``native.analysis.linearproblem.platen_columns``). ``limit_load_factor`` is the first
maximum of the load factor along the path (a row followed by a smaller load factor), None if
the load factor never decreases (always so under load control).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .model import DOF_PER_NODE


def check_track(track, n_nodes: int) -> list[tuple[int, int]]:
    """Validated list of (node, dof) pairs; ValueError naming the first bad pair."""
    out = []
    for item in track or ():
        try:
            node, dof = (int(v) for v in item)
        except (TypeError, ValueError):
            raise ValueError(f"track: expected (node, dof) pairs, got {item!r}") from None
        if not (0 <= node < n_nodes and 0 <= dof < DOF_PER_NODE):
            raise ValueError(f"track: (node, dof) = ({node}, {dof}) out of range "
                             f"(0 <= node < {n_nodes}, 0 <= dof < {DOF_PER_NODE})")
        out.append((node, dof))
    return out


def column(node: int, dof: int) -> str:
    """Column name of a tracked dof, e.g. ``u[12,2]``."""
    return f"u[{node},{dof}]"


def row(load_factor: float, displacement: np.ndarray, track, iterations: int = 0) -> dict:
    """One path row from the (n, 6) displacement array of a converged increment."""
    d = np.asarray(displacement, dtype=float)
    r = {
        "load_factor": float(load_factor),
        "max_displacement": float(np.linalg.norm(d[:, :3], axis=1).max()) if len(d) else 0.0,
        "iterations": int(iterations),
    }
    for node, dof in track:
        r[column(node, dof)] = float(d[node, dof])
    return r


def frame(rows: list[dict], track) -> pd.DataFrame:
    """The path DataFrame (columns in the documented order, also when there are no rows)."""
    cols = ["load_factor", "max_displacement", "iterations"] + [column(n, d) for n, d in track]
    cols += [k for k in (rows[0] if rows else {}) if k not in cols]  # e.g. travel, force
    return pd.DataFrame(rows, columns=cols)


def limit_load_factor(load_factors) -> float | None:
    """The first maximum of the load factor along a path, or None if it never decreases."""
    lam = np.asarray(load_factors, dtype=float)
    drop = np.flatnonzero(np.diff(lam) < 0)
    return float(lam[drop[0]]) if len(drop) else None
