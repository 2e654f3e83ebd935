"""Reports: self-contained HTML checked in headless Chromium, numbers equal to the log."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import sqlite3
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
from test_study_resume import STUDY as HS071

from pdemesh.cli import main

SWEEP = """
[sweep]
method = "lhs"
n = 10
variables = ["b", "c"]
workers = 1
"""


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    path = tmp / "hs071.toml"
    # FD gradients: a log with probes, which the report and the reader show apart
    path.write_text(HS071.format(sleep=0.0).replace("[optimize]", '[optimize]\ngradients = "fd"')
                    + SWEEP)
    out = tmp / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    return out


def test_html_is_self_contained(study_folder):
    text = (study_folder / "report.html").read_text()
    srcs = re.findall(r'src="([^"]*)"', text)
    assert len(srcs) >= 4
    for s in srcs:
        assert s.startswith("data:image/png;base64,")
        assert base64.b64decode(s.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<link" not in text and "<script" not in text
    assert not re.search(r'(src|href)="https?:', text)
    md = (study_folder / "report.md").read_text()
    for ref in re.findall(r"\]\((report_files/[^)]+)\)", md):
        assert (study_folder / ref).is_file()
    for heading in ("Optimisation", "Convergence", "Constraint history", "Sweep",
                    "scatter matrix", "Parallel coordinates", "Package versions"):
        assert heading in text, heading


def test_reader_and_export(study_folder, tmp_path):
    import pandas as pd

    import pdemesh.study

    with pdemesh.study.open(study_folder) as st:
        ev, runs, it = st.evaluations(), st.runs(), st.iterations()
        paths = st.export(tmp_path / "pq")
        csvs = st.export(tmp_path / "csv", fmt="csv")
    # "start": the start design, on its bounds, which the AL backend pushes inside them
    # (solvers/stepback.py, pushed_inside), evaluated for the report
    assert set(runs["run"]) == {"scipy-bfgs-al", "sweep", "start"}
    assert {"x.a", "x.d", "f", "c.sum of squares", "c.product", "info.f", "is_probe",
            "status"} <= set(ev)
    assert ev["is_probe"].any() and len(it) > 3
    back = pd.read_parquet(paths[0])
    assert len(back) == len(ev) and back["f"].tolist() == ev["f"].tolist()
    assert len(pd.read_csv(csvs[0])) == len(ev)


def _chromium() -> str | None:
    return shutil.which("chromium") or (
        "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None)


class _CDP:
    """A minimal Chrome DevTools Protocol client over one page websocket."""

    def __init__(self, url):
        import websocket

        self.ws = websocket.create_connection(url, timeout=60, suppress_origin=True)
        self.n, self.events = 0, []

    def send(self, method, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(msg["error"])
                return msg.get("result", {})
            self.events.append(msg)

    def wait_for(self, method, timeout=60):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if any(e.get("method") == method for e in self.events):
                return
            self.events.append(json.loads(self.ws.recv()))
        raise TimeoutError(method)


def _browser_page(html: Path, profile: Path) -> dict:
    exe = _chromium()
    proc = subprocess.Popen(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-allow-origins=*", f"--user-data-dir={profile}", "--remote-debugging-port=0",
         "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        port_file = profile / "DevToolsActivePort"
        t0 = time.monotonic()
        while not port_file.is_file() or not port_file.read_text().strip():
            assert proc.poll() is None, "chromium exited"
            assert time.monotonic() - t0 < 60, "chromium did not start"
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        page = next(t for t in targets if t["type"] == "page")
        cdp = _CDP(page["webSocketDebuggerUrl"])
        for domain in ("Page", "Runtime", "Log"):
            cdp.send(f"{domain}.enable")
        cdp.send("Page.navigate", url=html.resolve().as_uri())
        cdp.wait_for("Page.loadEventFired")
        js = """JSON.stringify({
          images: Array.from(document.images).map(i => [i.complete, i.naturalWidth]),
          figures: Array.from(document.querySelectorAll('div.fig[id]')).map(d => d.id),
          tables: Object.fromEntries(Array.from(document.querySelectorAll('table[id]')).map(
            t => [t.id, Array.from(t.querySelectorAll('tbody tr')).map(r => Object.fromEntries(
              Array.from(r.cells).map(c => [c.dataset.col, c.textContent])))]))})"""
        res = cdp.send("Runtime.evaluate", expression=js, returnByValue=True)
        data = json.loads(res["result"]["value"])
        errors = [e for e in cdp.events if e.get("method") == "Runtime.exceptionThrown"
                  or (e.get("method") == "Runtime.consoleAPICalled"
                      and e["params"].get("type") == "error")
                  or (e.get("method") == "Log.entryAdded"
                      and e["params"]["entry"].get("level") == "error")]
        data["errors"] = errors
        cdp.ws.close()
        return data
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _need_chromium():
    if _chromium() is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is required in CI (.ci/run installs it)")
        pytest.skip("chromium not installed")


def _check_in_browser(folder: Path, profile: Path, backend: str, min_images: int) -> dict:
    """Load the report in Chromium: no errors, every image decodes, numbers equal the log's."""
    page = _browser_page(folder / "report.html", profile)
    assert page["errors"] == []
    assert len(page["images"]) >= min_images
    assert all(done and width > 0 for done, width in page["images"]), page["images"]

    con = sqlite3.connect(folder / "study.sqlite")
    n_logged = con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    n_run = con.execute("SELECT COUNT(*) FROM evaluations WHERE run = ?", (backend,)).fetchone()[0]
    result = json.loads(con.execute("SELECT result FROM runs WHERE run = ?", (backend,)
                                    ).fetchone()[0])
    schema = json.loads(con.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone()[0])
    con.close()
    obj = next(o for o in schema["outputs"] if o["name"] == schema["objective"])
    summary = {r["item"]: r["value"] for r in page["tables"]["summary"]}
    assert int(summary["evaluations logged"]) == n_logged
    (row,) = [r for r in page["tables"]["runs"] if r["backend"] == backend]
    assert int(row["distinct evaluations"]) == n_run == result["n_evaluations"]
    (final,) = [c for c in row if c.startswith("final ")]
    assert float(row[final]) == pytest.approx(result["objective_value"] * obj["scale"], rel=1e-5)
    assert float(row["reduction %"]) == pytest.approx(100 * result["reduction"], rel=1e-5)
    assert float(row["max violation"]) == pytest.approx(result["max_violation"], rel=1e-5)
    assert int(row["iterations"]) == result["n_iterations"]
    assert row["success"] == ("yes" if result["success"] else "no")
    return page


def test_report_in_headless_chromium(study_folder, tmp_path):
    _need_chromium()
    page = _check_in_browser(study_folder, tmp_path / "profile", "scipy-bfgs-al", 4)
    con = sqlite3.connect(study_folder / "study.sqlite")
    best_sweep = con.execute("SELECT MIN(f) FROM evaluations WHERE run = 'sweep' AND status = 'ok'"
                             " AND max_violation <= 1e-3").fetchone()[0]
    con.close()
    if best_sweep is not None:
        assert float(page["tables"]["sweep-best"][0]["f"]) == pytest.approx(best_sweep, rel=1e-5)


@pytest.mark.slow
@pytest.mark.ccx
def test_container_report_in_headless_chromium(tmp_path, ccx):
    """The report of the default study (studies/container.toml on a 5000-triangle mesh with
    boundary elements of 1 sqrt(R t), so that it runs in CI in about a minute; `make study`
    runs it at 16k triangles and 0.5 sqrt(R t)), with its convergence certificate
    (`pdemesh verify` on the study mesh, native): renders, VTU
    files, no console errors, images decode, numbers equal the log's, the constraint table
    names volume, stress and buckling with units and says which are active."""
    _need_chromium()
    default = Path(__file__).resolve().parents[1] / "studies" / "container.toml"
    study = tmp_path / "light.toml"
    study.write_text(f'extends = "{default.as_posix()}"\n'
                     '[mesh]\nn_triangles = 5000\nboundary_fraction = 1.0\n')
    out = tmp_path / "cup"
    assert main(["run", str(study), "--out", str(out), "--no-verify"]) == 0
    # the certificate on the study mesh, native (CalculiX in the certificate: test_certificate)
    assert main(["verify", str(out), "--factors", "1", "--backends", "native"]) in (0, 1)
    assert (out / "vtu" / "start.vtu").is_file() and (out / "vtu" / "optimum.vtu").is_file()
    html = (out / "report.html").read_text()
    assert 'href="vtu/optimum.vtu"' in html and "max shear stress" in html
    assert 'id="certificate"' in html and "imperfect +0.5 t" in html and "imperfect -0.5 t" in html
    # 2 plots + profile + start/optimum x (shear, alpha) + quality histogram + buckling mode
    page = _check_in_browser(out, tmp_path / "profile", "casadi-ipopt", 10)
    assert {"fig-profile", "fig-quality", "fig-buckling-mode",
            "fig-load-paths"} <= set(page["figures"])
    cons = {r["constraint"]: r for r in page["tables"]["constraints"]}
    assert set(cons) == {"volume = target", "max shear stress <= limit",
                         "buckling factor >= minimum"}
    assert cons["volume = target"]["unit"] == "ml"
    assert float(cons["volume = target"]["true value"]) == pytest.approx(150.0, rel=1e-5)
    assert cons["max shear stress <= limit"]["unit"] == "MPa"
    assert cons["volume = target"]["status"] == "active"
    # the wall thins until buckling or the thickness's lower bound holds it (on this coarse
    # mesh the buckling factor is 10 % high, and the bound holds it; at 16k triangles the
    # buckling constraint is active); the stress takes no part at real cup walls
    (thick,) = [r for r in page["tables"]["variables"] if r["variable"] == "thickness"]
    assert (cons["buckling factor >= minimum"]["status"] == "active"
            or thick["at bound (casadi-ipopt)"] == "lower"), (cons, thick)
    assert cons["max shear stress <= limit"]["status"] == "inactive"
    outputs = {r["output"]: r for r in page["tables"]["outputs"]}
    assert outputs["mass"]["unit"] == "g" and outputs["wall thickness"]["unit"] == "um"


def test_outputs_table_gives_no_relative_change_for_a_wave_number():
    """A first mode going from 4 circumferential waves to an axisymmetric one (0) is not a
    "-100 %" change: outputs declared ``ratio=False`` show no change column value."""
    import pandas as pd

    from pdemesh.models.schema import Output, Schema
    from pdemesh.study.report.tables import outputs_table

    schema = Schema((Output("mass", "mass", "kg", "g", 1e3),
                     Output("buckling_waves", "waves", digits=6, ratio=False)), "mass", (),
                    ("mass", "buckling_waves"))
    table = outputs_table(schema, {"mass": 2.0, "buckling_waves": 4},
                          {"mass": 1.0, "buckling_waves": 0}, "optimum").set_index("output")
    assert table.loc["mass", "change %"] == pytest.approx(-50.0)
    assert pd.isna(table.loc["waves", "change %"])  # None in a float column
    assert table.loc["waves", "optimum"] == 0.0


def test_report_plots_force_against_travel_with_the_requirement(tmp_path):
    """A small study with a top-load case that constrains the crushing load (a 0.4 mm cup on
    400 triangles, modes in both signs, two evaluations): the report draws the optimum's
    platen force against travel, one path per imperfection, with the requirement as a line
    (renders off: the figure's design is analysed for it)."""
    from pdemesh.study.report import write_report

    base = Path(__file__).resolve().parent / "data" / "cup.toml"
    study = tmp_path / "crush.toml"
    study.write_text(f'extends = "{base.as_posix()}"\n[study]\ncertify = false\n'
                     '[model]\nthickness = 4e-4\n'
                     '[[model.load_cases]]\nname = "crush"\nkind = "top_load"\n'
                     'travel = 6e-4\nload_steps = 6\nimperfection = 2e-4\n'
                     'constrain = "crush_load"\nmin = 100.0\n'
                     "[mesh]\nn_triangles = 400\n[optimize]\nmax_evaluations = 2\n")
    out = tmp_path / "out"
    pdemesh_run(study, out)
    html = write_report(out, renders=False)["html"].read_text()
    assert 'id="fig-force-travel"' in html and "Force against travel" in html
    for text in ("crush mode 1 +", "crush mode 1 -", "crush perfect",
                 "Requirements (dashed): crush: crush_load &gt;= 100 N"):
        assert text in html, text


def pdemesh_run(study, out) -> None:
    import pdemesh.study

    pdemesh.study.run(study, out=out, progress=False, report=False)


def test_requirements_read_the_case_limits():
    """The figure's dashed lines: the case's limits (``constrain`` with ``min`` / ``max`` or
    a ``limits`` table, both parsed to (output, sense, limit)); only limits on the crushing
    load or the pad force."""
    from pdemesh.container.loadcases import LoadCase
    from pdemesh.study.report.testmachine import requirements

    crush = LoadCase("crush", "top_load", limits=(("crush_load", ">=", 90.0),
                                                  ("stiffness", ">=", 1e6)))
    assert requirements(crush) == [("crush_load", ">=", 90.0)]
    assert requirements(LoadCase("sq", "side_squeeze", limits=(("max_shear", "<=", 1e6),))) == []


def test_renders_run_the_final_cases_of_the_optimum_only(tmp_path, monkeypatch):
    """The renders analyse the start as the optimiser saw it and the optimum (the last
    design, whose force-travel figure the report draws) with its final load cases: a final
    crush is minutes a design, and the start's would be drawn nowhere."""
    from pdemesh.study.report import renders as renders_module
    from pdemesh.study.report.document import Document

    calls = []

    class Recording:
        def analyse(self, x, *, final=True):
            calls.append((list(x), final))

    monkeypatch.setattr(renders_module, "_model", lambda meta: Recording())
    renders_module.renders(Document(tmp_path), {}, [("start", [1.0]), ("optimum", [2.0])])
    assert calls == [([1.0], False), ([2.0], True)]
