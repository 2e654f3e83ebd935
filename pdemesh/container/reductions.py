"""Reductions of a design's field results to scalar outputs: the Kreisselmeier-Steinhauser
bound of a set of values (smooth where the maximum switches) and the circumferential wave
count of a buckling mode (docs/theory.md, "The container problem")."""

from __future__ import annotations

import numpy as np

from pdemesh.meshing import SurfaceMesh


def ks_max(values: np.ndarray, rho: float) -> float:
    """Kreisselmeier-Steinhauser upper bound of max(values): m + log(sum exp(rho (v - m))) / rho.

    rho = 0 gives the true maximum. Over-estimates by at most log(count) / rho.
    """
    values = np.ravel(values)
    m = float(values.max())
    if rho <= 0:
        return m
    return m + float(np.log(np.sum(np.exp(rho * (values - m))))) / rho


def circumferential_waves(mesh: SurfaceMesh, mode: np.ndarray) -> int:
    """Circumferential wave number of a mode (n, 6): the dominant Fourier harmonic of the
    radial displacement around the mesh row where the mode is largest (0: axisymmetric).
    A mode localised on part of the circumference has a spread spectrum; its dominant
    harmonic is still the wave count where it is large."""
    row = mesh.row[np.argmax(np.linalg.norm(mode[:, :3], axis=1))]
    sel = np.flatnonzero(mesh.row == row)
    sel = sel[np.argsort(mesh.uv[sel, 1])]
    p = mesh.points[sel, :2] - mesh.points[sel, :2].mean(axis=0)
    radial = np.einsum("ij,ij->i", mode[sel, :2], p / np.linalg.norm(p, axis=1)[:, None])
    # the row's vertices sit at (nearly) equal arc length around: a plain DFT
    return int(np.argmax(np.abs(np.fft.rfft(radial))))
