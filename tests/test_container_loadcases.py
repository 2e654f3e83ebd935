"""Load cases of the container (``[[model.load_cases]]``): every kind on one small design,
the schema's ``<case>.<output>`` names, and the bad inputs of the issue (one-line InputError).
The analyses themselves are checked against closed forms in tests/test_shell_platens.py."""

import copy

import numpy as np
import pytest

from pdemesh.container import ContainerModel, parse
from pdemesh.errors import InputError
from pdemesh.studyfile import read_study_file

RAW = read_study_file("tests/data/cup.toml").model_sections
CASES = [
    {"name": "rim", "kind": "rim_line", "load": 30.0},
    {"name": "stack", "kind": "stack", "count": 30,
     "limits": {"max_shear": {"max": 4.33e6}, "buckling_factor": {"min": 2.0}}},
    {"name": "top_load", "kind": "top_load", "travel": 2e-4, "load_steps": 4,
     "constrain": "crush_load", "min": 1.0},
    {"name": "squeeze", "kind": "side_squeeze", "width": 0.01, "height": 0.01, "at": 0.03,
     "travel": 1e-4},
    {"name": "fill", "kind": "fill", "density": 1000.0},
]


def cfg(cases, n_triangles=600):
    raw = copy.deepcopy(RAW)
    raw["mesh"]["n_triangles"] = n_triangles
    raw["model"]["load_cases"] = cases
    return parse(raw, "cases.toml")


@pytest.fixture(scope="module")
def analysed():
    model = ContainerModel(cfg(CASES))
    return model, model.analyse()


def test_every_case_gives_its_declared_outputs(analysed):
    model, a = analysed
    names = {o.name for o in model.schema.outputs}
    for case in ("rim.max_shear", "stack.buckling_factor", "top_load.crush_load",
                 "top_load.stiffness", "squeeze.stiffness", "fill.max_shear"):
        assert case in names and np.isfinite(a.info[case]) and a.info[case] > 0, case
    # the paper's line load, doubled: its stresses in the default analysis double too (linear
    # elastic-plastic below yield: 1e-6, Newton's tolerance)
    assert a.info["rim.max_shear"] == pytest.approx(2 * a.info["max_shear"], rel=1e-5)
    # thirty filled 150 ml cups weigh about 45 N (the issue's 47 N with the cups' mass)
    assert 40 < a.info["stack.load"] < 60
    # the crush test's initial slope is the elastic platen stiffness, which the stack shares
    stack_k = a.info["stack.load"] / a.info["stack.max_displacement"]
    assert a.info["top_load.stiffness"] == pytest.approx(stack_k, rel=0.05)


def test_a_case_output_can_be_constrained(analysed):
    model, a = analysed
    con = {c.name: c for c in model.schema.constraints}["top_load.crush_load"]
    assert (con.sense, con.limit) == (">=", "top_load.crush_load_limit")
    assert a.info["top_load.crush_load_limit"] == 1.0
    # normalised like every relative constraint: 1 - value / limit <= 0 when met
    assert con.value(a.info) == pytest.approx(1 - a.info["top_load.crush_load"], rel=1e-12)


def test_the_crush_test_yields_in_an_elastic_study(monkeypatch):
    """The top-load case crushes the wall with the material's yield stress even when the
    study's own analysis is elastic (a test machine's crush is elasto-plastic): the model
    handed to ``shell.crush`` carries the yield stress, the study's shell model none."""
    import pdemesh.shell as shell

    seen = []
    real = shell.crush

    def spy(model, travel, **options):
        seen.append(model.material)
        return real(model, travel, **options)

    monkeypatch.setattr(shell, "crush", spy)
    model = ContainerModel(cfg([CASES[2]]))
    a = model.analyse()
    assert model.spec.analysis == "elastic" and a.shell_model.material.yield_stress is None
    assert seen and all(m.yield_stress == model.spec.material.yield_stress for m in seen)
    assert seen[0].E == model.spec.material.E and seen[0].nu == model.spec.material.nu


def test_a_case_can_constrain_several_outputs(analysed):
    """``limits`` gives one constraint per output, each with its limit as an output."""
    model, a = analysed
    cons = {c.name: c for c in model.schema.constraints}
    assert cons["stack.max_shear"].sense == "<=" and cons["stack.buckling_factor"].sense == ">="
    assert a.info["stack.max_shear_limit"] == 4.33e6
    assert a.info["stack.buckling_factor_limit"] == 2.0
    assert cons["stack.buckling_factor"].value(a.info) == pytest.approx(
        1 - a.info["stack.buckling_factor"] / 2.0, rel=1e-12)


def test_a_final_case_stays_out_of_the_optimiser(capsys):
    """``when = "final"``: the case runs in ``analyse`` (the report, the certificate), not in
    the optimiser's evaluations (``outputs``); its limits are requirements, not constraints."""
    case = {"name": "crush", "kind": "top_load", "travel": 2e-4, "load_steps": 4,
            "when": "final", "limits": {"crush_load": {"min": 1.0}}}
    model = ContainerModel(cfg([case]))
    assert "crush.crush_load" not in {c.output for c in model.schema.constraints}
    assert {o.name for o in model.schema.outputs} >= {"crush.crush_load",
                                                      "crush.crush_load_limit"}
    assert "crush.crush_load" not in model.outputs(model.x0)
    a = model.analyse(model.x0)
    assert a.info["crush.crush_load"] > 0 and a.info["crush.crush_load_limit"] == 1.0
    with pytest.raises(InputError, match="when"):
        cfg([{**case, "when": "sometimes"}])
    # pdemesh analyse says whether each requirement holds, with its margin; a limit above
    # the peak is violated by the same margin measured from the other side
    from pdemesh.cli.analyse import print_summary
    from pdemesh.container.requirements import requirement_rows

    peak = a.info["crush.crush_load"]
    (row,) = requirement_rows(model, a.info)
    assert (row["output"], row["sense"], row["status"]) == ("crush.crush_load", ">=", "held")
    assert row["margin"] == pytest.approx(peak - 1.0)
    (high,) = requirement_rows(model, {**a.info, "crush.crush_load_limit": 2 * peak})
    assert high["status"] == "violated" and high["margin"] == pytest.approx(-0.5)
    (none,) = requirement_rows(model, {})
    assert none["status"] == "not computed"
    summary = {**a.info, "design": {}, "status": "ok", "requirements": [high]}
    summary.pop("fe_iterations", None)
    print_summary(summary, model.schema)
    out = capsys.readouterr().out
    assert "requirement" in out and "violated, margin -50.00 %" in out


def test_the_optimum_is_crushed_once(monkeypatch):
    """The certificate and the report analyse the optimum with its final cases, one after
    the other: the second analysis takes the crush from the process's memo (the same
    outputs and paths, no second crush); another design, or another case, crushes anew."""
    import pdemesh.shell
    from pdemesh.container import crushmemo

    case = {"name": "crush", "kind": "top_load", "travel": 2e-4, "load_steps": 4,
            "when": "final"}
    model = ContainerModel(cfg([case]))
    calls = []
    real = pdemesh.shell.crush

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(pdemesh.shell, "crush", counted)
    a = model.analyse(model.x0)
    assert len(calls) == 1
    b = model.analyse(model.x0)
    assert len(calls) == 1  # the memo's
    assert b.info["crush.crush_load"] == a.info["crush.crush_load"]
    assert b.curves["crush"].equals(a.curves["crush"])
    b.curves["crush"].loc[0, "force"] = -1.0  # a copy: the memo keeps its own
    assert model.analyse(model.x0).curves["crush"].equals(a.curves["crush"])
    x = model.x0.copy()
    x[0] *= 1.01
    model.analyse(x)
    assert len(calls) == 2
    other = ContainerModel(cfg([{**case, "travel": 3e-4}]))
    other.analyse(other.x0)
    assert len(calls) == 3
    assert len(crushmemo._MEMO) == 3 <= crushmemo.MEMO_SIZE


def test_a_case_without_imperfections_is_the_perfect_crush(analysed):
    """Today's top_load (no imperfection asked): one crush, its peak is both the crushing load
    and the perfect one; the paths of the platen cases are kept with the analysis."""
    _, a = analysed
    assert a.info["top_load.crush_load"] == a.info["top_load.crush_load_perfect"]
    assert a.info["top_load.knockdown"] == 1.0
    crush = a.curves["top_load"]
    assert set(crush["imperfection"]) == {"perfect"}
    assert crush["force"].max() == a.info["top_load.crush_load"]
    squeeze = a.curves["squeeze"]  # linear: the line through the pad force at the travel
    assert squeeze["force"].tolist() == [0.0, a.info["squeeze.force"]]
    assert squeeze["travel"].tolist() == [0.0, 1e-4]


def test_top_load_imperfections_give_the_least_peak():
    """modes = 1 at half the wall thickness and a perturbation load: four crushes (perfect,
    mode 1 in both signs, SPLA); the crushing load is the least imperfect peak (of the kept
    paths), the knock-down its ratio to the perfect one."""
    case = {"name": "crush", "kind": "top_load", "travel": 2e-4, "load_steps": 4,
            "imperfection": 1.3e-6, "modes": 1, "perturbation": 1e-4}
    model = ContainerModel(cfg([case]))
    names = {o.name: o.unit for o in model.schema.outputs}
    assert names["crush.crush_load_perfect"] == "N" and names["crush.knockdown"] == "-"
    a = model.analyse(with_buckling=False)
    peaks = a.curves["crush"].groupby("imperfection", sort=False)["force"].max()
    assert list(peaks.index) == ["perfect", "mode 1 +", "mode 1 -", "SPLA P=0.0001 N"]
    assert a.info["crush.crush_load"] == peaks.iloc[1:].min()
    assert a.info["crush.crush_load_perfect"] == peaks.iloc[0]
    assert a.info["crush.knockdown"] == pytest.approx(  # the same division (one ulp)
        peaks.iloc[1:].min() / peaks.iloc[0], rel=1e-15)


def test_no_load_cases_keeps_the_schema():
    plain = ContainerModel(cfg([]))
    assert not any("." in o.name for o in plain.schema.outputs)


@pytest.mark.parametrize("case, match", [
    ({"name": "x", "kind": "drop"}, "kind"),
    ({"name": "s", "kind": "stack", "count": 0}, "count"),
    ({"name": "t", "kind": "top_load", "travel": -1e-3}, "travel"),
    ({"name": "t", "kind": "top_load", "constrain": "max_shear", "min": 1.0}, "constrain"),
    ({"name": "t", "kind": "top_load", "min": 1.0}, "constrain"),
    ({"name": "s", "kind": "stack", "limits": {"crush_load": {"min": 1.0}}}, "no output"),
    ({"name": "s", "kind": "stack", "limits": {"max_shear": {"min": 1.0, "max": 2.0}}},
     "exactly one"),
    ({"name": "s", "kind": "stack", "limits": {"max_shear": 3.0}}, "must be a table"),
    ({"name": "s", "kind": "stack", "constrain": "max_shear", "max": 1.0,
      "limits": {"max_shear": {"max": 2.0}}}, "twice"),
    ({"name": "t", "kind": "top_load", "imperfection": -1e-6}, "imperfection"),
    ({"name": "t", "kind": "top_load", "imperfection": 1e-6, "modes": 0}, "modes"),
    ({"name": "t", "kind": "top_load", "perturbation": -1.0}, "perturbation"),
    ({"name": "s", "kind": "stack", "imperfection": 1e-6}, "imperfection"),
])
def test_bad_cases_are_input_errors(case, match):
    with pytest.raises(InputError, match=match):
        cfg([case])


def test_a_perturbation_load_needs_the_native_backend():
    case = {"name": "t", "kind": "top_load", "perturbation": 0.5}
    with pytest.raises(InputError, match="perturbation load .*native"):
        ContainerModel(cfg([case]), backend="calculix")


def test_pads_outside_the_wall_are_input_errors():
    with pytest.raises(InputError, match="outside the wall"):
        ContainerModel(cfg([{"name": "sq", "kind": "side_squeeze", "at": 0.054,
                             "height": 0.01}]))
