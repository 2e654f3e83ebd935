"""``pdemesh check STUDY.toml``: validate a study, time one evaluation, estimate the study time.

Prints the model, its variables (fixed ones marked), the mesh size, the outputs of the start
design with the constraints next to their limits, the seconds per evaluation and an estimate
of the whole study (evaluations x seconds: the [optimize] budget as an upper bound for an
optimisation, the point count for a sweep), plus the convergence certificate that ends an
optimisation (unless ``[study] certify = false``), and the memory of one evaluation
(:mod:`pdemesh.container.resources`).

``--gradients`` instead compares every exact output gradient with converged central
differences, output by variable (:mod:`pdemesh.models.gradcheck`), at the start design or at
``--design NAME=VALUE ...``, and times one evaluation and one gradient.
"""

from __future__ import annotations

import time

from pdemesh.cli.jsonout import dumps
from pdemesh.cli.options import add_key_values, key_values
from pdemesh.errors import InputError


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a study and time one evaluation",
                       description="Validate a study file (every section, as run/sweep/compare "
                       "would), build its model, evaluate the start design once and estimate "
                       "how long the study takes. Writes nothing.")
    p.add_argument("study", help="study file (TOML)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--ccx", help="CalculiX executable (default: [model] ccx, $CCX, ccx on PATH)")
    p.add_argument("--gradients", action="store_true",
                   help="compare the exact gradients with central differences (every output "
                   "x variable) and time one evaluation and one gradient")
    add_key_values(p, "--design", "with --gradients: design variable values (others at their "
                   "start)")
    p.set_defaults(func=run)


def run(args) -> int:
    import solvers
    from pdemesh.models import get_model
    from pdemesh.study.spec import load
    from pdemesh.study.sweeps import design_points

    spec = load(args.study, ccx=args.ccx)
    if args.design and not args.gradients:
        raise InputError("--design is for --gradients (check evaluates the start design)",
                         source="--design")
    if args.gradients:
        return _gradients(spec, args)
    t0 = time.perf_counter()
    model = get_model(spec.model)
    t_build = time.perf_counter() - t0
    rec = solvers.evaluate_once(model.evaluate, spec.x0, model.schema.n_eq, model.schema.n_ineq)
    if not rec.ok:
        raise InputError(f"the start design cannot be evaluated: {rec.reason}",
                         source=spec.source, key="variables")
    n = {"optimize": spec.optimize.max_evaluations, "compare":
         spec.optimize.max_evaluations * len(spec.compare.backends),
         "sweep": len(design_points(spec))}[spec.kind]
    workers = spec.sweep.workers if spec.kind == "sweep" else spec.optimize.workers
    out = {
        "study": spec.source, "kind": spec.kind, "model": spec.model.type, "out": str(spec.out),
        "variables": [{"name": v.name, "lower": v.lower, "upper": v.upper, "start": v.start,
                       "fixed": v.fixed} for v in spec.model.variables],
        "n_triangles": rec.info.get("n_triangles"),
        "seconds_build": t_build, "seconds_per_evaluation": rec.seconds,
        "evaluations": n, "workers": workers,
        "estimated_seconds": n * rec.seconds / max(1, workers),
        "estimate_is_upper_bound": spec.kind != "sweep",
        "f": rec.f, "max_violation": rec.max_violation,
        "outputs": dict(rec.info),
    }
    out.update(_resources(spec, model, out["estimated_seconds"]))
    if args.json:
        print(dumps(out))
        return 0
    print(f"{spec.source}: valid {spec.kind} study of a {spec.model.type} model, "
          f"writes to {spec.out}")
    for v in out["variables"]:
        state = "fixed" if v["fixed"] else f"[{v['lower']:g}, {v['upper']:g}]"
        print(f"  variable {v['name']:<16} start {v['start']:g}  {state}")
    schema = model.schema
    for o in schema.summary_outputs():
        if o.name in rec.info:
            print(f"  {o.label:<36} {o.show(rec.info[o.name]):12.5g} {o.shown_unit}")
    names = schema.constraint_columns
    for name, value in zip(names, list(rec.eq) + list(rec.ineq), strict=True):
        print(f"  constraint {name:<25} {value:+.4g} (normalised; eq = 0, ineq <= 0)")
    upper = out["estimate_is_upper_bound"]
    what = f"up to {n} evaluations (the budget)" if upper else f"{n} evaluations"
    print(f"model built in {t_build:.2f} s; one evaluation {rec.seconds:.3f} s; {what} on "
          f"{workers} worker(s): {'at most ' if upper else ''}about "
          f"{out['estimated_seconds'] / 60:.1f} min")
    if out.get("estimated_seconds_certificate") is not None:
        print(f"then the convergence certificate (meshes 1x, 2x, 4x; CalculiX where it runs): "
              f"about {out['estimated_seconds_certificate'] / 60:.1f} min, its 4x mesh about "
              f"{out['memory_certificate_bytes'] / 2**30:.1f} GiB; in all about "
              f"{out['estimated_seconds_total'] / 60:.1f} min")
    if out.get("memory_per_evaluation_bytes") is not None:
        print(f"memory: about {out['memory_per_evaluation_bytes'] / 2**30:.2f} GiB per "
              f"process evaluating ({out['memory_free_bytes'] / 2**30:.1f} GiB free)")
    return 0


def _resources(spec, model, seconds: float) -> dict:
    """The memory estimate of one evaluation and, for an optimisation that ends with the
    certificate, the certificate's time and memory (pdemesh.container.resources); the study's
    time with the certificate included."""
    out = {"estimated_seconds_certificate": None, "estimated_seconds_total": seconds}
    res = getattr(model, "resources", None)
    if res is not None:
        from pdemesh.container.resources import free_memory

        out.update(memory_per_evaluation_bytes=res["bytes"], memory_free_bytes=free_memory())
    estimate = getattr(model, "certificate_estimate", None)
    if spec.kind == "optimize" and spec.certify and estimate is not None:
        cert = estimate()
        out.update(estimated_seconds_certificate=cert["seconds"],
                   memory_certificate_bytes=cert["bytes"],
                   estimated_seconds_total=seconds + cert["seconds"])
    return out


def _gradients(spec, args) -> int:
    """``check --gradients``: the table of :func:`pdemesh.models.gradcheck.check_gradients`."""
    from pdemesh.errors import DesignError
    from pdemesh.models import get_model
    from pdemesh.models.gradcheck import check_gradients

    x = spec.model.variables.vector(key_values(args.design, "--design"), source="--design")
    model = get_model(spec.model)
    try:
        out = check_gradients(model, x)
    except DesignError as exc:
        raise InputError(f"the design cannot be evaluated: {exc}", source=spec.source,
                         key="variables") from None
    if args.json:
        print(dumps(out))
        return 0
    if not out["rows"]:
        print(f"{spec.source}: no output of the objective or constraints has an exact "
              "gradient; the optimisers take finite differences")
    else:
        print(f"{'output':<20} {'variable':<22} {'exact':>14} {'central FD':>14} "
              f"{'rel. error':>10} {'FD step':>10}")
        for r in out["rows"]:
            print(f"{r['output']:<20} {r['variable']:<22} {r['exact']:>14.7g} {r['fd']:>14.7g} "
                  f"{r['rel_error']:>10.2g} {r['step']:>10.3g}")
        worst = max(r["rel_error"] for r in out["rows"])
        print(f"worst relative error {worst:.2g}")
    if out["fd_outputs"]:
        print(f"by finite differences in the optimisers: {', '.join(out['fd_outputs'])}")
    ratio = out["gradient_s"] / max(out["evaluation_s"], 1e-12)
    print(f"one evaluation {out['evaluation_s']:.3f} s; one evaluation with its exact gradient "
          f"{out['gradient_s']:.3f} s ({ratio:.2f} evaluations)")
    return 0
