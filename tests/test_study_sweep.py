"""Sweeps: designs, serial vs process pool vs a real Dask LocalCluster, failed points, resume."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import pdemesh.study
from pdemesh.cli import main
from pdemesh.study.spec import load
from pdemesh.study.sweeps import design_points, unit_design

STUDY = """
[study]
kind = "sweep"
name = "quad"
[sweep]
method = "{method}"
n = {n}
seed = 3
variables = {variables}
workers = 1
[model]
type = "quadratic"
budget = 1.5
fail_above = {{ variable = "a", value = 0.8 }}
[[variables]]
name = "a"
start = 0.2
lower = 0.0
upper = 1.0
[[variables]]
name = "b"
start = 0.5
lower = -1.0
upper = 1.0
[[variables]]
name = "c"
start = 0.1
lower = 0.0
upper = 2.0
"""


def _study(tmp_path, method="sobol", n="16", variables='["a", "b"]'):
    p = tmp_path / f"sweep-{method}.toml"
    p.write_text(STUDY.format(method=method, n=n, variables=variables))
    return p


def _table(out) -> pd.DataFrame:
    with pdemesh.study.open(out) as st:
        ev = st.evaluations()
    ev = ev[ev["run"] == "sweep"].sort_values("index").reset_index(drop=True)
    cols = ["index", "status", "reason", "f", "max_violation"] + [
        c for c in ev.columns if c.startswith(("x.", "ineq", "info.mass", "info.volume"))]
    return ev[cols]


def test_designs_fill_the_bounds(tmp_path):
    g = unit_design("grid", 2, (3, 2), 0)
    assert g.shape == (6, 2) and set(g[:, 0]) == {0.0, 0.5, 1.0}
    for method in ("lhs", "sobol"):
        u = unit_design(method, 3, 16, 1)
        assert u.shape == (16, 3) and (u >= 0).all() and (u <= 1).all()
        assert np.array_equal(u, unit_design(method, 3, 16, 1))
    spec = load(_study(tmp_path, "grid", "[4, 3]"))
    pts = design_points(spec)
    assert pts.shape == (12, 3)
    assert np.all(pts[:, 2] == 0.1)  # not swept: stays at its start
    assert pts[:, 1].min() == -1.0 and pts[:, 1].max() == 1.0


def test_serial_sweep_records_failures_and_resumes(tmp_path, capsys):
    study = _study(tmp_path)
    out = tmp_path / "serial"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1"]) == 0
    t = _table(out)
    assert len(t) == 16
    failed = t[t["status"] == "failed"]
    assert len(failed) > 0 and (failed["x.a"] > 0.8).all()
    assert failed["reason"].str.contains("a = ").all()
    assert (t.loc[t["status"] == "ok", "x.a"] <= 0.8).all()
    assert (out / "report.html").is_file()
    capsys.readouterr()
    assert main(["sweep", str(study), "--out", str(out), "--json"]) == 0
    import json

    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["evaluated_now"] == 0 and summary["points"] == 16
    pd.testing.assert_frame_equal(_table(out), t)


@pytest.mark.slow
def test_pool_and_dask_give_the_serial_table(tmp_path):
    from distributed import LocalCluster

    study = _study(tmp_path, "lhs", "12", '["a", "b", "c"]')
    assert main(["sweep", str(study), "--out", str(tmp_path / "serial"), "--workers", "1"]) == 0
    serial = _table(tmp_path / "serial")
    assert main(["sweep", str(study), "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    pd.testing.assert_frame_equal(_table(tmp_path / "pool"), serial)
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        assert main(["sweep", str(study), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address]) == 0
    dask_t = _table(tmp_path / "dask")
    pd.testing.assert_frame_equal(dask_t, serial)
    assert (dask_t["status"] == "failed").any()
    with pdemesh.study.open(tmp_path / "dask") as st:
        runs = st.runs()
    assert "dask" in runs.loc[runs["run"] == "sweep", "executor"].iloc[0]


@pytest.mark.slow
def test_optimisation_fd_batches_through_pool_and_dask(tmp_path):
    """The sweep executors also serve the optimisers' FD batches, with identical results."""
    from distributed import LocalCluster

    from pdemesh.study.executors import DaskExecutor, PoolExecutor, SerialExecutor
    from pdemesh.study.folder import open_study_log
    from pdemesh.study.runner import run_optimize
    from pdemesh.study.spec import apply_overrides

    spec0 = load(_study(tmp_path))
    results = []
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        for name, make in (("serial", SerialExecutor), ("pool", lambda: PoolExecutor(2)),
                           ("dask", lambda: DaskExecutor(cluster.scheduler_address))):
            spec = apply_overrides(spec0, out=tmp_path / f"opt-{name}")
            log, _ = open_study_log(spec)
            with make() as ex:
                results.append(run_optimize(spec, log, "scipy-bfgs-al", ex))
            log.close()
    for r in results[1:]:
        assert r["x"] == results[0]["x"] and r["n_evaluations"] == results[0]["n_evaluations"]
    assert results[0]["success"]


class _Recorder:
    """A model that records the folder its pool hands it (``Model.share``)."""

    folder = "not handed"

    def share(self, folder):
        _Recorder.folder = str(folder)


class _Warm:
    """A picklable stand-in for ``models.ModelRef``: the worker's model is a _Recorder."""

    def model(self):
        return _Recorder()


def _worker_shared_folder(_):
    return _Recorder.folder


def test_pool_workers_share_a_folder_removed_at_close():
    """Every worker of a local pool hands the pool's shared folder to the model it builds
    (passed down, not read from a process global); the parent's model gets none, and the
    folder goes when the pool closes."""
    import subprocess
    import sys
    from pathlib import Path

    from pdemesh.study.executors import SHARED_PREFIX, PoolExecutor, _shared_folder

    # a folder left by a pool whose process was killed (a pid that no longer runs) goes too
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    probe = Path(_shared_folder())
    stale = probe.parent / f"{SHARED_PREFIX}{dead}-left"
    stale.mkdir()
    probe.rmdir()
    with PoolExecutor(2, warm=_Warm()) as ex:
        folder = Path(ex.shared)
        assert folder.is_dir() and folder.parent == stale.parent
        assert not stale.exists()
        assert set(ex.map(_worker_shared_folder, range(4))) == {str(folder)}
        assert _Recorder.folder == "not handed"  # this process's model: nothing shared
    assert not folder.exists()
