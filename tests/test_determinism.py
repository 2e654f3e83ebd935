"""Reproducible runs: the same study run twice, each in a fresh process with the machine's
default threading, gives identical logs (every design vector, objective, constraint and output
to the last bit) and the same evaluation count (docs/theory.md, "Studies, logs and
reproducibility")."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_CBWR")


def _log(out: Path) -> list[tuple]:
    from pdemesh.study.log import StudyLog

    with StudyLog(out) as log:
        return [(r["run"], r["index"], r["xkey"], r["f"], tuple(r["eq"]), tuple(r["ineq"]),
                 r["status"], tuple(sorted((k, v) for k, v in r["info"].items()
                                           if not k.startswith("seconds"))))
                for r in log.evaluation_rows()]


@pytest.mark.parametrize("backend, gradients", [
    ("casadi-ipopt", "fd"), pytest.param("scipy-bfgs-al", "fd", marks=pytest.mark.slow),
    ("casadi-ipopt", "exact")])
def test_two_runs_give_identical_logs(tmp_path, backend, gradients):
    study = tmp_path / "cup.toml"
    study.write_text(textwrap.dedent(f"""
        extends = "{(ROOT / 'tests' / 'data' / 'cup.toml').as_posix()}"
        [study]
        certify = false
        [mesh]
        n_triangles = 1600  # about 5000 dofs: above linsolve.PARDISO_MIN, so PARDISO solves
        [optimize]
        backend = "{backend}"
        max_evaluations = 40
        gradients = "{gradients}"
        """))
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    logs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        subprocess.run([sys.executable, "-m", "pdemesh.cli", "run", str(study), "--out", str(out)],
                       check=True, env=env, capture_output=True, timeout=600)
        logs.append(_log(out))
    if gradients == "fd":  # the budget runs out: base points and their probes
        assert len(logs[0]) == len(logs[1]) == 40
    else:  # exact gradients: no probes, and IPOPT converges before the budget
        assert 5 <= len(logs[0]) == len(logs[1]) <= 40
    assert logs[0] == logs[1]
