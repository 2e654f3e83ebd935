"""The shell gradients of the default container study against one evaluation.

At the start design of studies/container.toml, at 10k and 16k triangles (the study's mesh
refined by 0.625 and 1 with the certificate's rule): seconds of one evaluation (``analyse``:
surface, mesh map, linear solve, buckling with 4 modes) and of
``container.sensitivities.shell_gradients`` for ``stress_ks`` and ``buckling_factor_ks``
together (one factorisation of K, two adjoint solves, the element derivatives), their ratio,
and the gradient's peak memory (tracemalloc, Python allocations). Wall-clock and CPU
(process) seconds, medians of ``PDEMESH_BENCH_REPEATS`` (default 3): on the shared machine
the CPU seconds are the steadier measure of the work.
"""

from __future__ import annotations

import os
import statistics
import time
import tracemalloc
from pathlib import Path

from benchmarks.common import print_table
from pdemesh.container import ContainerModel
from pdemesh.container.certificate import refined_config
from pdemesh.container.sensitivities import shell_gradients

STUDY = Path(__file__).resolve().parents[1] / "studies" / "container.toml"
REPEATS = int(os.environ.get("PDEMESH_BENCH_REPEATS", "3"))
NAMES = ("stress_ks", "buckling_factor_ks")


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    value = fn()
    return time.perf_counter() - w, time.process_time() - c, value


def _row(factor: float) -> dict:
    cfg = ContainerModel.from_file(STUDY).cfg
    model = ContainerModel(refined_config(cfg, factor))
    analysis = model.analyse(model.x0)  # warm-up: orderings, caches
    shell_gradients(model, analysis, NAMES)
    ev, gr = [], []
    for _ in range(REPEATS):
        w, c, analysis = _timed(lambda: model.analyse(model.x0))
        ev.append((w, c))
        w, c, _ = _timed(lambda a=analysis: shell_gradients(model, a, NAMES))
        gr.append((w, c))
    tracemalloc.start()
    shell_gradients(model, analysis, NAMES)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    med = [statistics.median(x[i] for x in s) for s in (ev, gr) for i in (0, 1)]
    return {"triangles": analysis.info["n_triangles"], "evaluation s": med[0],
            "gradient s": med[2], "ratio": med[2] / med[0], "evaluation CPU s": med[1],
            "gradient CPU s": med[3], "CPU ratio": med[3] / med[1], "gradient peak MiB": peak}


def main() -> None:
    print_table("Shell gradients (stress_ks and buckling_factor_ks) against one evaluation",
                [_row(f) for f in (0.625, 1.0)], digits=3)


if __name__ == "__main__":
    main()
