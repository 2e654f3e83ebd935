"""The convergence certificate: refined meshes shrink every element size, the checks apply the
acceptance rules, and `pdemesh verify` stores the certificate in the log and the report."""

from __future__ import annotations

import copy
import json
import re
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pdemesh.cli import main
from pdemesh.container import ContainerModel, parse
from pdemesh.container.certificate import _checks, refined_config
from pdemesh.studyfile import read_study_file

ROOT = Path(__file__).resolve().parents[1]
RAW = read_study_file(ROOT / "tests" / "data" / "cup.toml").model_sections


def test_refined_meshes_shrink_every_element_size():
    raw = copy.deepcopy(RAW)
    raw["mesh"].update({"boundary_refine": "rim", "n_triangles": 6000})
    raw["model"]["thickness"] = 4e-4
    cfg = parse(raw, "t.toml")
    fine = refined_config(cfg, 4)
    assert fine.mesh.n_triangles == 24000
    assert fine.mesh.boundary_fraction == pytest.approx(cfg.mesh.boundary_fraction / 2)
    m1, m4 = ContainerModel(cfg).base_mesh, ContainerModel(fine).base_mesh
    rim = lambda m: np.count_nonzero(m.row == m.row.max())  # noqa: E731
    assert rim(m4) == pytest.approx(2 * rim(m1), rel=0.05)  # the rim's edges halve too
    assert m4.n_triangles == pytest.approx(4 * m1.n_triangles, rel=0.05)


def test_checks_apply_the_acceptance_rules():
    rows = [{"mesh": m, "backend": b, "analysis": a, "status": "ok", "stress": s,
             "load carried": np.nan}
            for m, b, a, s in (("study", "native", "linear", 1.00),
                               ("2x", "native", "linear", 1.10),
                               ("4x", "native", "linear", 1.12),
                               ("study", "calculix", "linear", 1.20),
                               ("2x", "calculix", "linear", 1.13),
                               ("2x", "native", "nonlinear", 1.0),
                               ("4x", "native", "nonlinear", 1.2),
                               ("study", "native", "nonlinear", 1.0),
                               ("study", "calculix", "nonlinear", 1.212))]
    rows.append({"mesh": "4x", "backend": "native", "analysis": "imperfect -0.5 t, nonlinear",
                 "status": "failed: limit point", "stress": np.nan, "load carried": 0.9})
    checks = {c["check"]: c for c in _checks(pd.DataFrame(rows), ["stress"], (1, 2, 4),
                                             ("native", "calculix"), 0.03, 0.05)}
    assert checks["stress: change 2x -> 4x (native, linear)"]["passed"]  # 1.8 % < 3 %
    assert not checks["stress: change 2x -> 4x (native, nonlinear)"]["passed"]  # 20 %
    # compared on the finest mesh both ran: 2x (2.7 %), not the study mesh (20 %)
    assert checks["stress: CalculiX against native (2x, linear)"]["passed"]
    assert not any("(study, linear)" in c for c in checks)
    # nonlinear: the nonlinear / linear ratio of each code (1.01 against 1.00)
    assert checks["stress / linear: CalculiX against native (study, nonlinear)"]["passed"]
    (carry,) = [c for c in checks.values() if "carries the design load" in c["check"]]
    assert not carry["passed"] and "0.9" in carry["check"]
    every = checks["every analysis converged"]
    assert not every["passed"] and "4x native imperfect" in every["detail"]


def test_imperfection_knocks_the_load_down():
    """On a thin wall the first-mode imperfection (+-0.5 t) lowers the load the nonlinear shell
    carries below the linear buckling factor: the imperfect analysis sees buckling (a wall
    loaded to twice its linear factor stops short of it), with either sign of the mode."""
    from pdemesh.container.certificate import _imperfect_rows

    raw = copy.deepcopy(RAW)
    raw["mesh"].update({"n_triangles": 3000})
    raw["model"].update({"thickness": 1e-4, "buckling_min": 1.0, "buckling_modes": 2,
                         "analysis": "elastic"})
    model = ContainerModel(parse(raw, "t.toml"))
    lam1 = model.analyse(model.x0).info["buckling_factor"]
    rows = _imperfect_rows(model, model.x0, "study", ["mass"], 0.5, 2.0 * lam1)
    assert [r["analysis"] for r in rows] == ["imperfect +0.5 t, nonlinear",
                                             "imperfect -0.5 t, nonlinear"]
    for row in rows:
        assert 0.3 * lam1 < row["load carried"] < lam1, (row, lam1)
    # the two signs are different shells: their load paths differ
    assert rows[0]["_path"]["max_displacement"] != rows[1]["_path"]["max_displacement"]


def _small_optimum(tmp_path, capsys) -> None:
    """A finished optimisation of a 400-triangle, 0.4 mm cup in tmp_path / "out"."""
    study = tmp_path / "small.toml"
    study.write_text(textwrap.dedent(f"""
        extends = "{(ROOT / 'tests' / 'data' / 'cup.toml').as_posix()}"
        [study]
        out = "{(tmp_path / 'out').as_posix()}"
        [model]
        thickness = 4e-4
        [mesh]
        n_triangles = 400
        [optimize]
        max_evaluations = 12
        """))
    assert main(["run", str(study), "--no-verify"]) == 0
    capsys.readouterr()


def test_verify_stores_the_certificate_and_the_report_shows_it(tmp_path, capsys):
    _small_optimum(tmp_path, capsys)
    rc = main(["verify", str(tmp_path / "out"), "--factors", "1,2", "--backends", "native",
               "--json"])
    cert = json.loads(capsys.readouterr().out)
    assert rc == (0 if cert["passed"] else 1)
    rows = [(r["mesh"], r["analysis"]) for r in cert["table"]]
    assert rows == [(m, a) for m in ("study", "2x")
                    for a in ("linear", "nonlinear", "imperfect +0.5 t, nonlinear",
                              "imperfect -0.5 t, nonlinear")]
    assert any("change study -> 2x (native, nonlinear)" in c["check"] for c in cert["checks"])
    assert any("carries the design load" in c["check"] for c in cert["checks"])
    html = (tmp_path / "out" / "report.html").read_text()
    assert 'id="certificate"' in html and "Convergence certificate" in html
    assert main(["verify", str(tmp_path / "out"), "--factors", "2,1"]) == 2  # bad input


@pytest.mark.ccx
def test_verify_with_calculix_compares_on_the_finest_common_mesh(tmp_path, capsys, ccx):
    """CalculiX rows where the options put them (linear on 1x and 2x, NLGEOM on 1x), and the
    checks compare the codes there (linear on 2x; nonlinear by its ratio to linear on 1x)."""
    _small_optimum(tmp_path, capsys)
    main(["verify", str(tmp_path / "out"), "--factors", "1,2", "--calculix-factors", "1,2",
          "--no-imperfect", "--json"])
    cert = json.loads(capsys.readouterr().out)
    rows = {(r["mesh"], r["backend"], r["analysis"]) for r in cert["table"]}
    assert rows == {(m, b, a) for m in ("study", "2x") for b in ("native", "calculix")
                    for a in ("linear", "nonlinear")} - {("2x", "calculix", "nonlinear")}
    names = [c["check"] for c in cert["checks"]]
    assert "stress: CalculiX against native (2x, linear)" in names
    assert "stress / linear: CalculiX against native (study, nonlinear)" in names
    assert all(r["status"] == "ok" for r in cert["table"])


def test_verify_needs_a_finished_optimisation(tmp_path, capsys):
    assert main(["verify", str(tmp_path)]) == 2
    assert "no study.sqlite" in capsys.readouterr().err


def test_a_long_case_reports_while_it_runs():
    """The certificate never stays silent for long (a CalculiX *BUCKLE of the study mesh took
    325 s): a heartbeat line while a case runs, every HEARTBEAT seconds (0.05 s here)."""
    from pdemesh.container.certificate import heartbeat

    lines = []
    with heartbeat(lines.append, "2x mesh, calculix, linear", every=0.05):
        time.sleep(0.5)  # ten beats due; at least two even on a busy machine
    assert len(lines) >= 2
    assert all(re.fullmatch(r"2x mesh, calculix, linear: running, \d+ s", t) for t in lines)
    n = len(lines)
    time.sleep(0.15)
    assert len(lines) == n  # the beat stops with the case


def test_an_active_constraint_missed_on_the_finest_mesh_fails_the_certificate():
    """The 2x -> 4x change can be small while the finest mesh misses the limit: the default
    study's optimum had lowest buckling factors 4.5557 / 4.5001 / 4.4633 against 4.5 (changes
    0.83 % < 3 %). The certificate checks the limit itself on the finest mesh."""
    from pdemesh.container.certificate import limit_checks
    from pdemesh.models.schema import Constraint, Output, Schema

    rows = [{"mesh": m, "backend": "native", "analysis": "linear", "status": "ok",
             "stress": 1.03e6, "buckling_factor": lam}
            for m, lam in (("study", 4.5557), ("2x", 4.5001), ("4x", 4.4633))]
    limits = {"stress_limit": 4.33e6, "buckling_min": 4.5}
    sch = Schema(tuple(Output(n, n) for n in ("mass", "stress", "stress_ks", "stress_limit",
                                              "buckling_factor", "buckling_factor_ks",
                                              "buckling_min")), "mass",
                 (Constraint("stress", "stress_ks", "<=", "stress_limit", shows="stress"),
                  Constraint("buckling", "buckling_factor_ks", ">=", "buckling_min",
                             shows="buckling_factor")))
    checks = {c["check"].split(" holds")[0]: c
              for c in limit_checks(pd.DataFrame(rows), sch, limits, "4x")}
    assert not checks["buckling_factor"]["passed"]
    assert checks["buckling_factor"]["value"] == pytest.approx(4.4633 / 4.5 - 1)
    assert checks["stress"]["passed"] and checks["stress"]["value"] > 0.7
    rows[-1]["buckling_factor"] = 4.51
    again = limit_checks(pd.DataFrame(rows), sch, limits, "4x")
    assert all(c["passed"] for c in again)


def test_a_final_requirement_must_hold_on_every_mesh():
    """A final load case's limit (``when = "final"``) is a requirement of the test the cup
    must pass: the certificate follows its value and fails when any mesh misses it, even
    when the finest meets it; the final cases run in the native linear rows alone."""
    from pdemesh.container.requirements import requirement_checks, requirement_outputs

    raw = copy.deepcopy(RAW)
    raw["mesh"]["n_triangles"] = 600
    raw["model"]["load_cases"] = [{"name": "top", "kind": "top_load", "travel": 2e-4,
                                   "load_steps": 4, "when": "final",
                                   "limits": {"crush_load": {"min": 2.0}}}]
    model = ContainerModel(parse(raw, "cup.toml"))
    assert requirement_outputs(model) == ["top.crush_load", "top.crush_load_perfect",
                                          "top.knockdown"]
    rows = [{"mesh": m, "backend": "native", "analysis": "linear", "status": "ok",
             "top.crush_load": v} for m, v in (("study", 1.9), ("2x", 2.1), ("4x", 2.2))]
    rows.append({"mesh": "study", "backend": "calculix", "analysis": "linear", "status": "ok",
                 "top.crush_load": None})
    limits = {"top.crush_load_limit": 2.0}
    (check,) = requirement_checks(pd.DataFrame(rows), model, limits)
    assert not check["passed"] and check["value"] == pytest.approx(1.9 / 2.0 - 1)
    rows[0]["top.crush_load"] = 2.05
    (check,) = requirement_checks(pd.DataFrame(rows), model, limits)
    assert check["passed"] and check["value"] == pytest.approx(2.05 / 2.0 - 1)
    # the certificate runs the case in its native linear row, not in the others
    cert = model.certificate(model.x0, factors=(1,), backends=("native",), imperfection=None)
    t = cert.table.set_index("analysis")
    assert t.loc["linear", "top.crush_load"] > 0 and pd.isna(t.loc["nonlinear",
                                                                   "top.crush_load"])
    assert any(c["check"].startswith("top.crush_load >= 2") for c in cert.checks)


CASES = [  # two in-loop cases (one constrained, one not) and a final one with a requirement
    {"name": "squeeze", "kind": "side_squeeze", "width": 0.01, "height": 0.01, "at": 0.03,
     "travel": 1e-4, "limits": {"stiffness": {"min": 1.0}}},
    {"name": "fill", "kind": "fill", "density": 1000.0},
    {"name": "stack", "kind": "stack", "count": 30, "when": "final",
     "limits": {"max_shear": {"max": 4.33e6}}},
]


@pytest.fixture(scope="module")
def cased():
    """A 600-triangle, 0.4 mm cup with CASES (its nonlinear rows converge), its certificate
    on the study and 2x meshes, native, with the imperfect rows, and a plain analysis."""
    raw = copy.deepcopy(RAW)
    raw["mesh"]["n_triangles"] = 600
    raw["model"]["thickness"] = 4e-4
    raw["model"]["load_cases"] = CASES
    model = ContainerModel(parse(raw, "cases.toml"))
    cert = model.certificate(model.x0, factors=(1, 2), backends=("native",))
    return model, cert, model.analyse(model.x0).info


def test_every_row_carries_every_output_of_the_cases_it_computed(cased):
    """Every ``<case>.<output>`` is a column, not only the constrained ones: the in-loop
    cases in the linear and nonlinear rows, the final case in the native linear rows; a row
    that did not compute a value has NaN (the imperfect rows analyse no case)."""
    from pdemesh.container.loadcases import output_names

    model, cert, info = cased
    t = cert.table
    assert (t["status"] == "ok").all(), t["status"]
    names = output_names(model.spec.load_cases)
    assert len(names) == 3 + 4 + 6 and set(names) <= set(t.columns)  # squeeze, fill, stack
    assert cert.cases == {c["name"]: [n for n in names if n.startswith(c["name"] + ".")]
                          for c in CASES}
    final = [n for n in names if n.startswith("stack.")]
    for r in t.to_dict("records"):
        ran = {n for n in names if r["analysis"] in ("linear", "nonlinear")
               and (n not in final or r["analysis"] == "linear")}
        for n in names:
            assert (np.isfinite(r[n]) and r[n] != 0) if n in ran else pd.isna(r[n]), (r, n)
    # the study mesh's linear row is the study's own analysis, final cases included: the
    # same analysis of the same mesh, so the same numbers to round-off (1e-12)
    row = t[(t["mesh"] == "study") & (t["analysis"] == "linear")].iloc[0]
    for n in names:
        assert row[n] == pytest.approx(info[n], rel=1e-12), n


def test_the_verdict_judges_only_the_constrained_and_required_values(cased):
    """The unconstrained case outputs are shown, not judged: no check names them."""
    _, cert, _ = cased
    assert cert.checked == ["stress", "squeeze.stiffness", "mass", "stack.max_shear"]
    judged = {c["check"].split(":")[0].split(" ")[0] for c in cert.checks}
    assert {"squeeze.stiffness", "stack.max_shear"} <= judged
    assert not judged & {"squeeze.force", "squeeze.max_shear", "fill.max_shear",
                         "stack.buckling_factor"}


def test_the_report_shows_each_case_in_a_table_of_its_own(cased, tmp_path):
    """The main table keeps the judged values; each case has its own table, labelled with
    the case's name in display units, with the rows that computed it; the report writes
    them (the stored certificate goes through JSON, NaN included)."""
    from pdemesh.study.log import dumps
    from pdemesh.study.report import _certificate_cases
    from pdemesh.study.report.document import Document
    from pdemesh.study.report.tables import certificate_case_tables, certificate_tables

    model, cert, _ = cased
    stored = json.loads(dumps(cert.to_dict()))
    main_table, _ = certificate_tables(model.schema, stored)
    assert "squeeze: stiffness [N/mm]" in main_table and "stack: max shear [MPa]" in main_table
    assert not any(c.startswith("fill:") for c in main_table.columns)
    tables = dict(certificate_case_tables(model.schema, stored))
    assert list(tables) == ["squeeze", "fill", "stack"]
    t = cert.table
    for case, rows in (("fill", ("linear", "nonlinear")), ("stack", ("linear",))):
        shown = tables[case]
        assert list(zip(shown["mesh"], shown["analysis"], strict=True)) == [
            (m, a) for m in ("study", "2x") for a in rows]
        expect = t[t["analysis"].isin(rows)]
        # display units: Pa -> MPa, m -> mm, exactly the schema's scales
        assert shown["fill: max shear [MPa]" if case == "fill" else "stack: max shear [MPa]"
                     ].tolist() == pytest.approx((1e-6 * expect[f"{case}.max_shear"]).tolist(),
                                                 rel=1e-15)
    assert tables["stack"].columns.tolist()[3:] == [
        "stack: load [N]", "stack: max shear [MPa]", "stack: max displacement [mm]",
        "stack: buckling factor", "stack: max shear ks [MPa]", "stack: buckling factor ks"]
    doc = Document(tmp_path)
    _certificate_cases(doc, model.schema, stored)
    html = "".join(doc.html)
    for case in ("squeeze", "fill", "stack"):
        assert f'id="certificate-{case}"' in html
    assert "squeeze: force [N]" in html and "fill: max displacement [mm]" in html


def test_verify_prints_each_case_in_a_table_of_its_own(cased, monkeypatch, capsys):
    """`pdemesh verify`'s text: the main table, then one table per case with all its
    outputs (the unconstrained ones absent from the main table)."""
    import contextlib
    import types

    import pdemesh.study
    from pdemesh.cli.verify import print_certificate

    model, cert, _ = cased
    monkeypatch.setattr(pdemesh.study, "open", lambda folder: contextlib.nullcontext(
        types.SimpleNamespace(schema=model.schema)))
    print_certificate({**cert.to_dict(), "run": "test"}, "unused", width=400)
    text = capsys.readouterr().out
    main_part, _, cases = text.partition("load case squeeze, all its outputs:")
    assert "fill: max shear" not in main_part and "squeeze: stiffness" in main_part
    assert cases.index("load case fill, all its outputs:") < cases.index(
        "load case stack, all its outputs:")
    for label in ("squeeze: force [N]", "fill: max shear ks [MPa]", "stack: buckling factor"):
        assert label in cases
