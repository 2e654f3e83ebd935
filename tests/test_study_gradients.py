"""`[optimize] gradients`: exact gradients in a study, FD on request, the run's options."""

from __future__ import annotations

import pytest
from test_study_resume import STUDY as HS071

import pdemesh.study
from pdemesh.errors import InputError
from pdemesh.models import get_model
from pdemesh.study.log import StudyLog
from pdemesh.study.spec import load


def _study(tmp_path, gradients=None):
    text = HS071.format(sleep=0.0)
    if gradients is not None:
        text = text.replace("[optimize]", f'[optimize]\ngradients = "{gradients}"')
    p = tmp_path / f"hs071-{gradients}.toml"
    p.write_text(text)
    return p


def test_bad_value_is_one_line(tmp_path):
    with pytest.raises(InputError, match="optimize.gradients"):
        load(_study(tmp_path, "adjoint"))


def test_exact_by_default_fd_on_request(tmp_path):
    exact_spec = load(_study(tmp_path))
    assert exact_spec.optimize.gradients == "exact"
    assert load(_study(tmp_path, "fd")).optimize.gradients == "fd"
    model = get_model(exact_spec.model)
    assert model.problem().gradient is not None
    assert model.problem(gradients="fd").gradient is None
    runs = {}
    for name, path in (("exact", _study(tmp_path)), ("fd", _study(tmp_path, "fd"))):
        out = tmp_path / f"out-{name}"
        runs[name] = pdemesh.study.run(path, out=out, report=False, progress=False)
        log = StudyLog(out)
        rows = log.evaluation_rows()
        runs[name]["probes"] = sum(r["is_probe"] for r in rows)
        runs[name]["options"] = log.run("scipy-bfgs-al")["options"]
        log.close()
    assert runs["exact"]["success"] and runs["fd"]["success"]
    # both within the kit's tolerance of HS071's optimum (tol = 1e-6)
    assert runs["exact"]["objective_value"] == pytest.approx(runs["fd"]["objective_value"],
                                                             rel=2e-6)
    assert runs["exact"]["probes"] == 0 < runs["fd"]["probes"]
    assert runs["exact"]["options"]["gradients"] == "exact"
    assert "gradients" not in runs["fd"]["options"]  # an FD run's options as before


def test_schema_jacobian_of_every_constraint_kind():
    import numpy as np

    from pdemesh.models.schema import Constraint, Output, Schema

    outs = tuple(Output(n, n) for n in ("m", "a", "b", "c", "lim"))
    schema = Schema(outs, "m", (Constraint("eq", "a", "==", "lim"),
                                Constraint("ge", "b", ">=", "lim"),
                                Constraint("abs", "c", "<=", "lim", normalise="absolute")))
    info = {"m": 2.0, "a": 3.0, "b": 5.0, "c": 1.0, "lim": 4.0}
    grads = {"m": np.array([1.0, 2.0]), "a": np.array([1.0, 0.0]), "b": np.array([0.0, 1.0]),
             "lim": np.array([0.5, 0.5])}
    g, Je, Ji = schema.jacobian(info, grads, 2, reference=2.0)
    np.testing.assert_allclose(g, [0.5, 1.0])
    # d(a/lim - 1) = da/lim - a dlim/lim^2; d(1 - b/lim) = -(db/lim - b dlim/lim^2)
    np.testing.assert_allclose(Je[0], np.array([1.0, 0.0]) / 4 - 3 * np.array([0.5, 0.5]) / 16)
    np.testing.assert_allclose(Ji[0], -(np.array([0.0, 1.0]) / 4 - 5 * np.array([0.5, 0.5]) / 16))
    assert np.isnan(Ji[1]).all()  # c has no gradient: that row by FD
    # against differences of Schema.evaluate along each gradient direction
    for j in range(2):
        h = 1e-7
        moved = {k: v + h * grads.get(k, np.zeros(2))[j] for k, v in info.items()}
        f1, eq1, ineq1 = schema.evaluate(moved, 2.0)
        f0, eq0, ineq0 = schema.evaluate(info, 2.0)
        assert (eq1[0] - eq0[0]) / h == pytest.approx(Je[0, j], rel=1e-6)
        assert (ineq1[0] - ineq0[0]) / h == pytest.approx(Ji[0, j], rel=1e-6)
