"""``pdemesh verify RESULTS_DIR``: the convergence certificate of a study's optimum.

Re-analyses the optimum on refined meshes and with CalculiX (see
:mod:`pdemesh.container.certificate`), prints the table, one table per load case and the
checks, stores them in the log
and rewrites the report. Exit code 0 when every check passes, 1 when one fails.
"""

from __future__ import annotations

import shutil
import textwrap

from pdemesh.cli.jsonout import dumps
from pdemesh.errors import InputError


def register(sub) -> None:
    p = sub.add_parser("verify", help="certify a study's optimum on refined meshes and CalculiX",
                       description="Re-analyse the optimum of a finished optimisation on meshes "
                       "with 2x and 4x the triangles, with the native solver and CalculiX, "
                       "linear, nonlinear (large rotations, J2) and nonlinear with a first-mode "
                       "imperfection of 0.5 t; "
                       "print the constrained values per mesh and backend with their changes, "
                       "store the certificate in the log and rewrite the report.")
    p.add_argument("folder", help="a study's output folder (holding study.sqlite)")
    p.add_argument("--factors", default="1,2,4",
                   help="mesh refinement factors (triangle counts), default 1,2,4")
    p.add_argument("--backends", default="native,calculix",
                   help="shell backends, default native,calculix")
    p.add_argument("--calculix-factors", default="1,2",
                   help="the meshes CalculiX's linear analysis runs on (those of --factors); "
                   "default 1,2 (ccx takes minutes per analysis); 1,2,4 for all")
    p.add_argument("--calculix-buckling-factors", default="1",
                   help="the meshes CalculiX's *BUCKLE runs on, default 1 (the study mesh: "
                   "on 2x it takes more than 15 min)")
    p.add_argument("--calculix-nonlinear-factors", default="1",
                   help="the meshes CalculiX's NLGEOM analysis runs on, default 1")
    p.add_argument("--no-imperfect", action="store_true",
                   help="leave out the imperfect nonlinear analyses")
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.set_defaults(func=run)


def _factors(text: str, option: str = "--factors") -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"not a list of numbers: {text!r}", source=option) from None
    if not out or any(f < 1 for f in out) or list(out) != sorted(set(out)):
        raise InputError("must be increasing numbers >= 1, e.g. 1,2,4", source=option)
    return out


def run(args) -> int:
    from pdemesh.container.certificate import IMPERFECTION
    from pdemesh.shell.solve import BACKENDS
    from pdemesh.study.report import write_report
    from pdemesh.study.verify import tell, verify

    backends = tuple(b.strip() for b in args.backends.split(",") if b.strip())
    for b in backends:
        if b not in BACKENDS:
            raise InputError(f"unknown shell backend {b!r}; valid: {', '.join(BACKENDS)}",
                             source="--backends")
    factors = _factors(args.factors)
    ccx = {}
    for option, value in (("--calculix-factors", args.calculix_factors),
                          ("--calculix-buckling-factors", args.calculix_buckling_factors),
                          ("--calculix-nonlinear-factors", args.calculix_nonlinear_factors)):
        ccx[option] = _factors(value, option)  # factors not in --factors are left out
    cert = verify(args.folder, factors=factors, backends=backends, progress=tell,
                  calculix_factors=ccx["--calculix-factors"],
                  calculix_buckling_factors=ccx["--calculix-buckling-factors"],
                  calculix_nonlinear_factors=ccx["--calculix-nonlinear-factors"],
                  imperfection=None if args.no_imperfect else IMPERFECTION)
    if cert is None:
        print("pdemesh: this model has no convergence certificate (an analytic test model)")
        return 0
    write_report(args.folder)
    if args.json:
        print(dumps(cert))
    else:
        print_certificate(cert, args.folder)
    return 0 if cert["passed"] else 1


def print_certificate(cert: dict, folder, width: int | None = None) -> None:
    """The certificate as text, in the display units of the study's schema, wrapped to the
    terminal's width (``width``, default shutil.get_terminal_size): a failed analysis's
    message is numbered in the table and printed in full below it."""
    import pdemesh.study
    from pdemesh.study.report.tables import certificate_case_tables, certificate_tables

    width = width or shutil.get_terminal_size().columns
    with pdemesh.study.open(folder) as st:
        table, _ = certificate_tables(st.schema, cert)
        cases = certificate_case_tables(st.schema, cert)
    notes = []
    if "status" in table:
        def short(status):
            text = str(status)
            if text == "ok" or text == "nan":
                return text
            notes.append(text)
            return f"failed [{len(notes)}]" if text.startswith("failed") else f"[{len(notes)}]"

        table = table.assign(status=table["status"].map(short))
    print(f"certificate of the {cert['run']} optimum")
    print(table.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.5g}",
                          line_width=width))
    for k, text in enumerate(notes, 1):
        print(textwrap.fill(text, width, initial_indent=f"[{k}] ", subsequent_indent="    "))
    for case, rows in cases:
        print(f"load case {case}, all its outputs:")
        print(rows.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.5g}",
                             line_width=width) if len(rows) else "(no analysis computed it)")
    for c in cert["checks"]:
        mark = "PASS" if c["passed"] else "FAIL"
        value = f" {100 * c['value']:.2f} % (limit {100 * c['limit']:.0f} %)" if "value" in c \
            else ""
        detail = f": {c['detail']}" if c.get("detail") else ""
        print(textwrap.fill(f"{mark}  {c['check']}{value}{detail}", width,
                            subsequent_indent="      "))
    if cert.get("scratch"):
        print(textwrap.fill(f"files of the failed analyses kept in {cert['scratch']}", width))
