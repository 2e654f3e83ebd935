"""Top-load crush of the container wall: native displacement control against CalculiX NLGEOM.

The container study's cone wall (``pdemesh.verification.plastic.container_wall``: t = 0.3 mm,
E = 2.5 GPa, nu = 0.35, sigma_y = 25 MPa, base clamped) pressed at its rim by a rigid platen
held laterally (``shell.Platen``), travel 0.6 mm in 30 initial increments, 4 layers, the
first buckling mode under the platen force added at 0.05 t (``shell.imperfect``; the same
imperfect nodes for both backends). Rows: seconds (one run each: a crush is minutes), peak
(crushing) force and the travel at it, the initial stiffness, the increments reached, the
peak resident memory so far (the process's high-water mark: native; ccx's children: CalculiX).
``PDEMESH_BENCH_SIZES`` sets the triangle counts (default "1500,16000");
``PDEMESH_BENCH_CCX_MAX`` the largest that CalculiX runs (default 16000). ccx's static step
ends at a bifurcation just before the peak; ``window(n, start, end)`` runs the CalculiX crush
to ``end`` (m) with the static step to ``start`` and the quasi-static dynamic step after it
(``calculix.QuasiStatic``), which passes the snap and locates ccx's peak.
``PDEMESH_BENCH_MASS_SCALES`` (e.g. "1,10,100"; default none: minutes each) adds the 1.5k
window rows of WINDOW at those density scales (``QuasiStatic.mass_scale``).
"""

from __future__ import annotations

import os
import resource
import shutil
import time
from dataclasses import replace

import numpy as np

from benchmarks.common import print_table
from pdemesh.shell import Platen, buckle, crush, imperfect
from pdemesh.shell.calculix import QuasiStatic
from pdemesh.shell.calculix.crush import kinetic_fraction
from pdemesh.verification.plastic import THICKNESS, container_wall

SIZES = (1500, 16000)
WINDOW = (1500, 3.16e-4, 3.195e-4)  # triangles, static to (m), dynamic to (m)
TRAVEL, STEPS, LAYERS, AMPLITUDE = 6e-4, 30, 4, 0.05 * THICKNESS


def crush_wall(n_triangles: int):
    """The imperfect wall with its platen, and the platen's linear buckling force (N)."""
    m, rim = container_wall("cone", n_triangles, 0.0)
    m = replace(m, loads=np.zeros_like(m.loads), platens=(Platen(rim, (0, 0, -1), TRAVEL,
                                                                   "held"),))
    b = buckle(m, n_modes=1)
    return imperfect(m, b.modes[0], AMPLITUDE), b.critical


def _peak_rss(backend: str) -> float:
    """Peak resident memory so far (MiB): this process's (native) or its children's (ccx)."""
    who = resource.RUSAGE_SELF if backend == "native" else resource.RUSAGE_CHILDREN
    return resource.getrusage(who).ru_maxrss / 1024


def run(sizes=SIZES, ccx_max: int = 16000, progress: bool = False) -> list[dict]:
    rows = []
    for n in sizes:
        model, pcr = crush_wall(n)
        backends = ("native", "calculix") if n <= ccx_max and shutil.which("ccx") else ("native",)
        for backend in backends:
            t0 = time.perf_counter()
            r = crush(model, TRAVEL, backend=backend, load_steps=STEPS, layers=LAYERS)
            rows.append({"triangles": model.n_elements, "backend": backend,
                         "seconds": time.perf_counter() - t0, "peak N": r.peak_force,
                         "travel at peak mm": 1e3 * r.travel_at_peak,
                         "stiffness N/mm": 1e-3 * r.stiffness, "buckling N": pcr,
                         "increments": len(r.path) - 1,
                         "end travel mm": 1e3 * float(r.path["travel"].iloc[-1]),
                         "peak RSS MiB": _peak_rss(backend)})
            if progress:
                print("  ", rows[-1], flush=True)
    return rows


def window(n_triangles: int, start: float, end: float, speed: float = 1e-3,
           increment: float = 3e-7, mass_scale: float = 1.0, **options) -> dict:
    """The CalculiX crush of the imperfect wall to ``end`` (m): static to ``start`` (m) in
    increments of TRAVEL / STEPS, then dynamic at ``speed`` (m/s) from the initial travel
    ``increment`` (m) on, the density times ``mass_scale``; its peak, where the path ended
    and the largest kinetic energy / platen work up to the peak. ``options`` go to
    ``shell.crush`` (``keep_dir``, ``timeout``, ...)."""
    model, _ = crush_wall(n_triangles)
    steps = max(1, round(STEPS * end / TRAVEL))
    t0 = time.perf_counter()
    r = crush(model, end, backend="calculix", load_steps=steps, layers=LAYERS,
              quasi_static=QuasiStatic(start / end, speed, increment=increment,
                                       mass_scale=mass_scale), **options)
    p = r.result.path
    return {"triangles": model.n_elements, "backend": "calculix window",
            "seconds": time.perf_counter() - t0, "peak N": r.peak_force,
            "travel at peak mm": 1e3 * r.travel_at_peak, "stiffness N/mm": 1e-3 * r.stiffness,
            "increments": len(p), "end travel mm": 1e3 * float(p["travel"].iloc[-1]),
            "last N": float(p["force"].iloc[-1]), "kinetic/work": kinetic_fraction(p),
            "mass scale": mass_scale, "speed mm/s": 1e3 * speed}


def main() -> None:
    env = os.environ.get("PDEMESH_BENCH_SIZES")
    sizes = tuple(int(s) for s in env.split(",")) if env else SIZES
    ccx_max = int(os.environ.get("PDEMESH_BENCH_CCX_MAX", "16000"))
    print_table("Crush of the cone wall: native vs CalculiX NLGEOM", run(sizes, ccx_max, True))
    scales = os.environ.get("PDEMESH_BENCH_MASS_SCALES")
    if scales and shutil.which("ccx"):
        rows = [window(*WINDOW, mass_scale=float(s)) for s in scales.split(",")]
        print_table("CalculiX window of the 1.5k cone wall, mass-scaled", rows)


if __name__ == "__main__":
    main()
