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
