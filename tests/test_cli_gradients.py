"""`pdemesh check --gradients`: the table and its JSON form, and its bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_study_resume import STUDY as HS071

from pdemesh.cli import main

CUP = """
extends = "{base}"
[mesh]
n_triangles = 600
[[variables]]
name = "d0.scale_r"
lower = 0.8
upper = 1.4
start = 1.15
[[variables]]
name = "p1.dz"
lower = -0.01
upper = 0.01
start = 0.0
[[variables]]
name = "thickness"
lower = 1e-6
upper = 1e-5
start = 2.6e-6
"""


def _json(capsys):
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_hs071_gradients_json(tmp_path, capsys):
    study = tmp_path / "hs071.toml"
    study.write_text(HS071.format(sleep=0.0))
    assert main(["check", "--gradients", str(study), "--design", "b=4.5", "--json"]) == 0
    out = _json(capsys)
    assert {"rows", "evaluation_s", "gradient_s"} <= set(out)
    rows = out["rows"]
    assert {r["output"] for r in rows} == {"f", "product", "sum_of_squares"}
    assert {r["variable"] for r in rows} == {"a", "b", "c", "d"}
    for r in rows:
        assert {"output", "variable", "exact", "fd", "rel_error"} <= set(r)
        # polynomials of degree <= 4: the converged central difference is exact to ~1e-10
        assert r["rel_error"] < 1e-8, r


def test_cup_gradients_table(tmp_path, capsys):
    study = tmp_path / "cup.toml"
    study.write_text(CUP.format(base=Path("tests/data/cup.toml").resolve().as_posix()))
    assert main(["check", "--gradients", str(study)]) == 0
    text = capsys.readouterr().out
    assert "central FD" in text and "stress_ks" in text  # the FD output is named
    assert main(["check", "--gradients", str(study), "--json"]) == 0
    out = _json(capsys)
    rows = {(r["output"], r["variable"]): r for r in out["rows"]}
    assert {"mass", "volume"} <= {o for o, _ in rows}
    # mass and volume against converged central differences (measured worst 2e-11)
    assert max(r["rel_error"] for r in rows.values()) < 1e-7
    assert out["gradient_s"] > 0 and out["evaluation_s"] > 0


@pytest.mark.parametrize("argv, message", [
    (["--design", "zz=1"], "unknown design variable 'zz'"),
    (["--design", "a=9"], "outside"),
])
def test_bad_input_is_one_line(tmp_path, capsys, argv, message):
    study = tmp_path / "hs071.toml"
    study.write_text(HS071.format(sleep=0.0))
    assert main(["check", "--gradients", str(study), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_design_needs_gradients(tmp_path, capsys):
    study = tmp_path / "hs071.toml"
    study.write_text(HS071.format(sleep=0.0))
    assert main(["check", str(study), "--design", "a=2"]) == 2
    assert "--gradients" in capsys.readouterr().err


def test_a_failing_design_is_one_line(tmp_path, capsys):
    study = tmp_path / "hs071.toml"
    study.write_text(HS071.format(sleep=0.0).replace(
        "sleep = 0.0", 'sleep = 0.0\nfail_above = {variable = "b", value = 4.9}'))
    assert main(["check", "--gradients", str(study), "--design", "b=4.95"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot be evaluated" in err[0]
