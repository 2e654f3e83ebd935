"""The derivative of a line load's nodal forces with respect to the node positions.

One job: ``pdemesh.shell.model.line_load`` lumps q l / 2 of every segment (length l) to each
of its ends; with a weight vector w (an adjoint, (n, 6)) the scalar w^T f changes with the
node positions through the segment lengths only: d(w^T f)/dX_b = sum over the segments s = (a,
b) of (w_a + w_b) . q / 2 times dl_s/dX_b = (X_b - X_a) / l_s (and minus that for X_a).
Units: N per m of node motion (per unit weight). docs/theory.md, "Design sensitivities: the
shell".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LineLoad:
    """A constant force per length q (3,) (N/m) along the polyline of node indices
    ``polyline``; ``closed`` joins the last node to the first (as ``line_load``)."""

    polyline: np.ndarray
    force_per_length: tuple
    closed: bool = False

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        idx = np.asarray(self.polyline, dtype=np.int64)
        a, b = idx[:-1], idx[1:]
        if self.closed:
            a, b = np.append(a, idx[-1]), np.append(b, idx[0])
        return a, b

    def gradient(self, nodes: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """d(w^T f)/d nodes (n, 3) for the weights w (n, 6) or (6 n,) of the nodal loads."""
        w = np.asarray(weights, float).reshape(len(nodes), -1)[:, :3]
        q = np.asarray(self.force_per_length, float).reshape(3)
        a, b = self.segments()
        d = nodes[b] - nodes[a]
        unit = d / np.linalg.norm(d, axis=1)[:, None]
        coef = 0.5 * ((w[a] + w[b]) @ q)  # (segments,)
        out = np.zeros((len(nodes), 3))
        np.add.at(out, b, coef[:, None] * unit)
        np.add.at(out, a, -coef[:, None] * unit)
        return out
