"""The `pdemesh mesh` and `pdemesh analyse` commands, including their handling of bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

CLI = [sys.executable, "-m", "pdemesh.cli"]


def run(*args, cwd=None):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_mesh_json_and_files(tmp_path):
    r = run("mesh", "studies/waist.toml", "--out", tmp_path, "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for key in ("n_vertices", "n_triangles", "alpha_min", "alpha_p01", "alpha_mean",
                "alpha_min_initial", "inverted", "seconds"):
        assert key in s
    assert s["inverted"] == 0
    assert s["alpha_min"] >= 0.95  # lattice target on the waist (issue acceptance)
    assert 3500 < s["n_triangles"] < 4500  # about the requested 4000
    assert (tmp_path / "mesh.vtu").stat().st_size > 0
    png = tmp_path / "mesh.png"
    import matplotlib.image as mimg

    img = mimg.imread(png)
    assert img.shape[0] > 100 and img.std() > 0.01  # a picture, not a blank frame
    import pyvista as pv

    grid = pv.read(tmp_path / "mesh.vtu")
    assert {"u", "v"} <= set(grid.point_data) and "alpha" in grid.cell_data


def test_mesh_grid_layout_matches_paper_procedure(tmp_path):
    r = run("mesh", "studies/waist.toml", "--out", tmp_path, "--json", "--layout", "grid",
            "--fixed-boundary", "--no-render")
    s = json.loads(r.stdout)
    assert s["alpha_min"] > s["alpha_min_initial"]  # smoothing improved the worst triangle
    assert s["alpha_min_initial"] < 0.866  # a grid of right triangles cannot pass sqrt(3)/2


def test_analyse_json(tmp_path):
    r = run("analyse", "tests/data/cup.toml", "--triangles", "600", "--out", tmp_path,
            "--json", "--no-render", "--design", "c0.scale_r=1.1")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for key in ("mass", "volume", "max_shear", "stress_limit", "min_alpha", "n_triangles",
                "status", "seconds", "deflection_ratio", "max_rotation", "constraints"):
        assert key in s
    assert s["status"] == "ok" and s["design"]["c0.scale_r"] == 1.1
    assert 100e-6 < s["volume"] < 250e-6
    assert (tmp_path / "analysis.vtu").is_file()


@pytest.mark.parametrize("args,needle", [
    (["mesh", "nothere.toml"], "no such study file"),
    (["mesh", "studies/waist.toml", "--triangles", "3"], "--triangles"),
    (["mesh", "studies/waist.toml", "--sweeps", "-1"], "--sweeps"),
    (["analyse", "studies/waist.toml"], "model"),
    (["analyse", "tests/data/cup.toml", "--design", "wobble=1"], "unknown design variable"),
    (["analyse", "tests/data/cup.toml", "--design", "c0.scale_r=9"], "outside"),
    (["analyse", "tests/data/cup.toml", "--design", "c0.scale_r"], "NAME=VALUE"),
])
def test_bad_input_exit_code_2(tmp_path, args, needle):
    r = run(*args, "--out", tmp_path / "out")
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_malformed_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[surface\na = 1\n")
    r = run("mesh", bad)
    assert r.returncode == 2 and "TOML syntax error" in r.stderr and "Traceback" not in r.stderr


def test_import_from_the_folder_that_holds_the_clone(tmp_path):
    """A clone is a folder named after the package; Python run from its parent must still
    import the installed package, not the clone folder as an empty namespace package (the
    editable install is a path entry, see the Makefile)."""
    (tmp_path / "pdemesh").mkdir()
    r = subprocess.run([sys.executable, "-c", "import pdemesh; print(pdemesh.PDESurface)"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "PDESurface" in r.stdout, r.stderr


def test_json_output_takes_numpy_values():
    """Every --json writer goes through one function: numpy scalars (a numpy bool in a
    certificate's checks broke `pdemesh run --json` after the certificate) and arrays become
    Python values, NaN and inf become null."""
    from pdemesh.cli.jsonout import dumps

    out = json.loads(dumps({"passed": np.bool_(True), "value": np.float64(np.nan),
                            "x": np.arange(2), "pair": (np.int64(2), np.inf)}))
    assert out == {"passed": True, "value": None, "x": [0, 1], "pair": [2, None]}


def test_run_line_signs_the_change_of_the_objective():
    # reduction = 1 - f / f_start; the line prints the change, so a lighter cup reads "-77.8 %"
    from pdemesh.cli.study import _run_line

    r = {"backend": "casadi-ipopt", "f": 0.2219, "reduction": 0.7781, "max_violation": 1e-11,
         "n_evaluations": 336, "success": True}
    assert "(-77.810 % against the start)" in _run_line(r)
    assert "(+5.000 % against the start)" in _run_line({**r, "reduction": -0.05})
