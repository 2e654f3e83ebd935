"""The container's buckling constraint: outputs, the KS bound over the modes, FD probes from
the base point's modes, both shell backends."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from pdemesh.container import ContainerModel, parse
from pdemesh.studyfile import read_study_file

RAW = read_study_file("tests/data/cup.toml").model_sections


@pytest.fixture(scope="module")
def model():
    raw = copy.deepcopy(RAW)
    raw["mesh"].update({"n_triangles": 3000})
    raw["model"].update({"thickness": 2e-4, "rim_zone": 0.0, "buckling_min": 3.0})
    return ContainerModel(parse(raw, "buckling.toml"))


def test_buckling_outputs_and_constraint(model):
    f, eq, ineq, info = model.evaluate(model.x0)
    assert model.schema.constraint_columns == ["volume", "stress", "buckling"]
    lam, ks = info["buckling_factor"], info["buckling_factor_ks"]
    # the KS bound is below the lowest factor, by at most ln(modes) / rho relative
    assert lam * (1 - np.log(4) / 50) <= ks <= lam
    assert ineq[1] == pytest.approx(1 - ks / 3.0)
    assert info["buckling_waves"] >= 2 and info["seconds_buckling"] > 0
    assert not info["buckling_from_base"]


def test_probes_take_their_factors_from_the_base_modes(model):
    """Rayleigh-Ritz on the base point's modes: the probe's factor equals the full solve's to
    O(h^2) (h = 1e-8 here: 1e-14 relative, measured 3e-14), at the cost of a linear solve."""
    x = model.x0
    model.evaluate(x, base=x)
    probe = x.copy()
    probe[1] += 1e-8
    _, _, _, via_base = model.evaluate(probe, base=x)
    _, _, _, full = model.evaluate(probe)
    assert via_base["buckling_from_base"] and not full["buckling_from_base"]
    assert via_base["buckling_factor"] == pytest.approx(full["buckling_factor"], rel=1e-11)
    far = x.copy()
    far[1] += 1e-3  # not a probe step: a full solve
    assert not model.evaluate(far, base=x)[3]["buckling_from_base"]


def test_probe_without_cached_base_modes_gives_the_same_bits(model):
    """A worker process that did not evaluate the base point recomputes its modes (and its
    factorised stiffness) the same way: the probe's value does not depend on which process
    evaluated what."""
    x = model.x0 + 0.001
    probe = x.copy()
    probe[0] += 1e-8
    model.evaluate(x, base=x)
    a = model.evaluate(probe, base=x)[3]["buckling_factor"]
    model.probe_bases.modes_by_design.clear()
    b = model.evaluate(probe, base=x)[3]["buckling_factor"]
    assert a == b
    # nor on whether the base point's factorised stiffness was kept (BaseStiffness)
    s = model.evaluate(probe, base=x)[3]["stress"]
    model.probe_bases.modes_by_design.clear()
    model.probe_bases.keep_stiffness(x, None)
    again = model.evaluate(probe, base=x)[3]
    assert again["buckling_factor"] == a and again["stress"] == s


def test_probe_group_gives_the_values_of_one_probe_at_a_time(model, monkeypatch):
    """``evaluate_group`` (a pool worker's probes of one base point: all analysed up to the
    base modes, then finished) gives every probe's values bit for bit as ``evaluate`` does,
    records a failing probe as a failure, and leaves the pause out of the stage seconds."""
    import solvers

    x = model.x0 + 0.004
    model.evaluate(x, base=x)
    probes = [x + 1e-8 * np.eye(len(x))[i] for i in (0, 2, 3)]
    one = [model.evaluate(p, base=x) for p in probes]
    model.probe_bases.modes_by_design.clear()  # the group computes the modes once itself
    model.probe_bases.keep_stiffness(x, None)
    group = model.evaluate_group(probes, x)
    for (f, eq, ineq, info), ((gf, geq, gineq, ginfo), seconds) in zip(one, group, strict=True):
        assert (gf, list(geq), list(gineq)) == (f, list(eq), list(ineq))
        assert {k: v for k, v in ginfo.items() if not k.startswith("seconds")} == \
            {k: v for k, v in info.items() if not k.startswith("seconds")}
        assert ginfo["buckling_from_base"] and seconds >= ginfo["seconds"] > 0
        assert ginfo["seconds_buckling"] < ginfo["seconds"]
    # prepared one at a time (a large mesh's PREPARED_DOFS budget): the same values
    import pdemesh.container.model as cm

    monkeypatch.setattr(cm, "PREPARED_DOFS", 1)
    for (a, _), (b, _) in zip(model.evaluate_group(probes, x), group, strict=True):
        assert a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    monkeypatch.undo()
    # a probe that fails is a failure in its place, the others are unaffected
    from pdemesh.errors import GeometryError

    real = ContainerModel.design
    bad = probes[1]

    def design(self, xx):
        if np.array_equal(xx, bad):
            raise GeometryError("the design folds the mesh (1 inverted triangles)")
        return real(self, xx)

    monkeypatch.setattr(ContainerModel, "design", design)
    group = model.evaluate_group(probes, x)
    assert isinstance(group[1][0], solvers.EvaluationFailed)
    assert "folds" in group[1][0].reason
    assert group[0][0][0] == one[0][0] and group[2][0][0] == one[2][0]


def test_probe_in_another_process_reads_the_shared_base_modes(model, tmp_path, monkeypatch):
    """In a pool the process that evaluated a base point shares its modes (in the folder the
    pool hands the model: ``Model.share``); another process's probe reads them instead of
    recomputing them (the expensive part, a whole buckling analysis), and gets the same bits
    as one that recomputes."""
    from pdemesh.container import probes

    x = model.x0 + 0.002
    probe = x.copy()
    probe[2] += 1e-8
    model.probe_bases.modes_by_design.clear()
    expected = model.evaluate(probe, base=x)[3]  # recomputes the base modes: no folder
    assert not list(tmp_path.iterdir())
    monkeypatch.setattr(model.probe_bases, "folder", tmp_path)  # what model.share sets
    model.evaluate(x, base=x)  # "worker A" evaluates the base point and shares its modes
    (path,) = tmp_path.iterdir()
    assert path.suffix == ".npy"
    # another model in the same pool (another mesh) does not take them for its own
    raw = copy.deepcopy(RAW)
    raw["mesh"].update({"n_triangles": 1000})
    raw["model"].update({"thickness": 2e-4, "rim_zone": 0.0, "buckling_min": 3.0})
    other = ContainerModel(parse(raw, "other.toml"))
    other.share(tmp_path)
    assert other.probe_bases.folder == tmp_path
    assert other.probe_bases.tag != model.probe_bases.tag
    assert other.probe_bases._shared_modes(x.tobytes()) is None
    # "worker B": nothing of x in its own caches, and no buckling analysis allowed
    model.probe_bases.modes_by_design.clear()
    model.probe_bases.keep_stiffness(x, None)

    def no_analysis(*args, **kwargs):
        raise AssertionError("the base modes were recomputed instead of read")

    monkeypatch.setattr("pdemesh.shell.buckle", no_analysis)
    got = model.evaluate(probe, base=x)[3]
    assert got["buckling_from_base"]
    assert got["buckling_factor"] == expected["buckling_factor"]
    assert got["stress"] == expected["stress"]
    # a process keeps at most MODE_CACHE shared files, dropping its oldest
    pb = probes.ProbeBases(None, 4, "opt")
    pb.folder = tmp_path
    for i in range(probes.MODE_CACHE + 2):
        pb.remember(np.array([float(i)]), np.zeros((1, 2, 6)))
    assert len(list(tmp_path.glob("modes-*.npy"))) == 1 + probes.MODE_CACHE
    assert pb._shared_modes(np.array([0.0]).tobytes()) is None  # dropped
    assert pb._shared_modes(np.array([9.0]).tobytes()) is not None


def test_probe_waits_for_base_modes_another_process_claims(model, tmp_path, monkeypatch):
    """A gradient's base point and probes go out in one batch: the worker evaluating the base
    point claims it (a .pending file with its pid) until its modes are shared, and a probe in
    another worker waits for them instead of computing them a second time beside it. A claim
    of a dead process, or none, means no wait; a base evaluation leaves no claim behind, also
    when it fails."""
    import os
    import threading
    import time

    from pdemesh import shared
    from pdemesh.container import probes
    from pdemesh.errors import AnalysisError

    x = model.x0 + 0.003
    probe = x.copy()
    probe[3] += 1e-8
    monkeypatch.setattr(model.probe_bases, "folder", tmp_path)  # what model.share sets
    expected = model.evaluate(probe, base=x)[3]  # computes and shares x's modes
    (path,) = tmp_path.glob("modes-*.npy")
    assert not list(tmp_path.glob("*.pending"))
    aside = tmp_path / "aside.npy"
    path.rename(aside)

    def forget():
        model.probe_bases.modes_by_design.clear()
        model.probe_bases.keep_stiffness(x, None)

    def no_analysis(*args, **kwargs):
        raise AssertionError("the base modes were recomputed instead of awaited")

    # "worker A" (the parent process, alive) claims x; its modes arrive 0.3 s later
    forget()
    pending = path.with_suffix(".pending")
    pending.write_text(str(os.getppid()))
    monkeypatch.setattr("pdemesh.shell.buckle", no_analysis)
    timer = threading.Timer(0.3, lambda: (aside.rename(path), pending.unlink()))
    t0 = time.perf_counter()
    timer.start()
    got = model.evaluate(probe, base=x)[3]
    timer.join()
    assert time.perf_counter() - t0 >= 0.3
    assert got["buckling_factor"] == expected["buckling_factor"]
    assert got["stress"] == expected["stress"]
    monkeypatch.undo()
    monkeypatch.setattr(model.probe_bases, "folder", tmp_path)  # what model.share sets
    # a claim whose process is gone: computed at once, the same bits
    forget()
    path.unlink()
    dead = 2**22 + 12345  # above Linux's default pid_max: no such process
    assert not shared.alive(dead)
    pending.write_text(str(dead))
    assert model.evaluate(probe, base=x)[3]["buckling_factor"] == expected["buckling_factor"]
    # a live process with the claimant's pid but another start time (the pid given again to
    # a later process): no claimant, computed at once (a failure waits at most 5 s here)
    start = shared.started(os.getppid())
    if start is not None:  # Linux (/proc)
        forget()
        path.unlink()
        pending.write_text(f"{os.getppid()} {start + 1}")
        monkeypatch.setattr(probes, "WAIT_MAX", 5.0)
        claimants = []
        real_claimant = probes.ProbeBases._claimant

        def claimant(self, key):
            claimants.append(real_claimant(self, key))
            return claimants[-1]

        monkeypatch.setattr(probes.ProbeBases, "_claimant", claimant)
        got = model.evaluate(probe, base=x)[3]
        assert got["buckling_factor"] == expected["buckling_factor"]
        assert claimants and all(c is None for c in claimants)
        assert shared.alive(os.getppid(), start)  # the same claim with its own start: waited
        monkeypatch.setattr(probes.ProbeBases, "_claimant", real_claimant)
    pending.unlink()
    # the base evaluation claims while it computes, and releases, also when it fails
    seen = []
    real = probes.ProbeBases.claim

    def claim(self, xb):
        out = real(self, xb)
        seen.append(out is not None and out.exists())
        return out

    monkeypatch.setattr(probes.ProbeBases, "claim", claim)
    y = x + 0.001
    model.evaluate(y, base=y)
    assert seen == [True] and not list(tmp_path.glob("*.pending"))

    def fails(*args, **kwargs):
        raise AnalysisError("no convergence")

    monkeypatch.setattr("pdemesh.shell.buckle", fails)
    z = x + 0.002
    with pytest.raises(AnalysisError):
        model.analyse(z, base=z)
    assert seen == [True, True] and not list(tmp_path.glob("*.pending"))


@pytest.mark.slow
def test_native_and_calculix_buckling_factors_agree(model, ccx):
    """At 3k triangles on a 0.2 mm wall native and CalculiX S6 agree within 5 % (the buckling
    engineer measured 1.2 % at 8k triangles on a cup of this kind)."""
    nat = model.analyse(model.x0).info["buckling_factor"]
    cal = model.analyse(model.x0, backend="calculix").info["buckling_factor"]
    assert cal == pytest.approx(nat, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["casadi-ipopt", "scipy-bfgs-al"])
def test_log_the_same_with_one_worker_or_two_sharing_modes(tmp_path, backend):
    """IPOPT evaluates a base point on its own, then sends its probes to the pool: the worker
    that did not evaluate the base point reads its modes from the pool's shared folder. The
    augmented-Lagrangian backends send a base point and its probes in one batch: a probe
    waits for the modes of the base point that the other worker is computing. Either way
    the log is the same, bit for bit, as with one process."""
    from pathlib import Path

    import pdemesh.study

    base = Path("tests/data/cup.toml").resolve()
    logs = []
    for workers in (1, 2):
        study = tmp_path / f"w{workers}.toml"
        study.write_text(
            f'extends = "{base}"\n'
            f'[study]\nout = "{tmp_path / f"out{workers}"}"\n'
            '[mesh]\nn_triangles = 1500\n'
            '[model]\nthickness = 2e-4\nrim_zone = 0.0\nbuckling_min = 3.0\n'
            f'[optimize]\nbackend = "{backend}"\nmax_evaluations = 30\nworkers = {workers}\n'
            'gradients = "fd"\n')  # FD probes: what the pool's workers share modes for
        pdemesh.study.run(study, report=False, progress=False, certify=False)
        with pdemesh.study.open(tmp_path / f"out{workers}") as st:
            ev = st.log.evaluation_rows()
        logs.append([(r["x"], r["f"], r["eq"], r["ineq"], r["is_probe"]) for r in ev])
    assert len(logs[0]) == 30
    assert logs[0] == logs[1]
