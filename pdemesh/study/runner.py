"""Optimisation runs and backend comparisons, logged evaluation by evaluation.

A run is named after its backend. Rerunning into the same output folder replays the run's
logged evaluations through the solver cache (no model call), so a deterministic backend retraces
its path at once and carries on; a finished run with the same options is reused as it is.
The log holds full design vectors; the optimiser sees the free variables only.
"""

from __future__ import annotations

import math
import time

import numpy as np

import solvers
from pdemesh.errors import InputError
from pdemesh.models import ModelRef, get_model
from pdemesh.study.log import RunStatus, StudyLog, xkey
from pdemesh.study.summary import summarise

START_RUN = "start"


def run_options(spec, model=None) -> dict:
    """What defines an optimisation run besides its backend (must match to resume).
    ``gradients`` is listed when the run takes exact gradients (a ``model`` with an exact
    output in its objective or constraints, and ``[optimize] gradients = "exact"``): a run
    on FD alone has the options it had before exact gradients existed."""
    o = spec.optimize
    out = {"tol": o.tol, "max_evaluations": o.max_evaluations, "fd": o.fd,
           "rel_step": o.rel_step, "options": dict(o.options)}
    if exact_gradients(spec, model):
        out["gradients"] = "exact"
    return out


def exact_gradients(spec, model) -> bool:
    """Whether an optimisation of ``spec`` with ``model`` takes exact gradients."""
    return (model is not None and spec.optimize.gradients == "exact"
            and bool(model.exact_outputs()))


def _seed_records(log: StudyLog, run: str, dm) -> list[solvers.EvaluationRecord]:
    """The run's logged evaluations as solver records in the optimisers' variables."""
    out = []
    for r in log.evaluation_rows(run):
        rec = solvers.EvaluationRecord.from_dict({**r, "seconds": r["seconds"] or 0.0})
        rec.x = dm.to_optimiser(rec.x)
        out.append(rec)
    return out


def evaluate_logged(spec, log: StudyLog, x, run: str = START_RUN, model=None) -> dict:
    """The logged evaluation of design x (from any run), else evaluated now and logged.
    ``model``: the study's built model (default: built, or taken from the process's cache)."""
    key = xkey(x)
    row = log.con.execute("SELECT run FROM evaluations WHERE xkey = ? ORDER BY id LIMIT 1",
                          (key,)).fetchone()
    if row is None:
        schema = (model or get_model(spec.model)).schema
        rec = solvers.evaluate_once(ModelRef(spec.model), x, schema.n_eq, schema.n_ineq)
        log.start_run(run, "start", None, {})
        log.add_record(run, rec)
        log.finish_run(run, RunStatus.DONE, {"status": str(rec.status)})
        return log.replay(run)[key]
    return log.replay(row[0])[key]


class _Recorder:
    """Logs every new evaluation (full design vector) and feeds the progress line."""

    def __init__(self, log, run, progress, expand, feas_tol):
        self.log, self.run, self.progress = log, run, progress
        self.expand, self.feas_tol = expand, feas_tol

    def __call__(self, rec: solvers.EvaluationRecord):
        self.log.add_record(self.run, rec, x=self.expand(rec.x))
        if self.progress is not None:
            self.progress.update(rec.f, rec.max_violation, rec.ok)


def run_optimize(spec, log: StudyLog, backend: str, executor=None, progress=None,
                 model=None) -> dict:
    """One logged (and resumable) optimisation with ``backend``; returns its summary.
    ``model``: the study's built model (default: built, or taken from the process's cache)."""
    model = model or get_model(spec.model)
    options = run_options(spec, model)
    prev = log.run(backend)
    if prev is not None and prev["options"] != options:
        raise InputError(
            f"the log already holds a {backend} run with other options ({prev['options']}); "
            "use --fresh or another --out", source=str(log.path.parent), key="optimize")
    if prev is not None and prev["status"] == RunStatus.DONE and prev["result"]:
        return {**prev["result"], "resumed": True, "n_evaluated_now": 0,
                "note": "finished run found in the log: nothing was evaluated"}
    # with every gradient exact there are no probes to share out: the run stays in this
    # process, where each evaluation's analysis is kept for its gradient (ContainerModel.last)
    all_exact = exact_gradients(spec, model) and model.needed_outputs() <= (
        set(model.differentiable()) | set(model.constant_outputs))
    pooled = executor is not None and getattr(executor, "workers", 1) > 1 and not all_exact
    problem = model.problem(ModelRef(spec.model) if pooled else None,
                            gradients=spec.optimize.gradients)
    dm = model.variables.design_map()
    expand = dm.to_full
    seeds = _seed_records(log, backend, dm)
    log.start_run(backend, "optimize", backend, options)
    tol = spec.optimize.tol
    if progress is not None:
        progress.start(budget=spec.optimize.max_evaluations, feas_tol=tol,
                       objective=model.schema.objective_label or "objective")
        for r in seeds:
            progress.replayed(r.f, r.max_violation, r.ok)
    t0 = time.perf_counter()
    with log.recording(backend):
        result = solvers.minimize(
            problem, backend=backend, executor=executor if pooled else None,
            recorder=_Recorder(log, backend, progress, expand, tol), cache=seeds, tol=tol,
            fd=spec.optimize.fd, rel_step=spec.optimize.rel_step,
            max_evaluations=spec.optimize.max_evaluations, **spec.optimize.options,
        )
    seconds = time.perf_counter() - t0
    hist = in_variable_units(result.history, model.variables)
    log.set_iterations(backend, hist.to_dict("records") if hist is not None else [])
    start = evaluate_logged(spec, log, np.clip(model.x0, model.lower, model.upper), model=model)
    at = evaluate_logged(spec, log, expand(result.x), backend, model=model)
    summary = summarise(model, spec.names, result, at, start, log.count(backend), seconds)
    log.finish_run(backend, RunStatus.DONE, summary)
    return summary


def in_variable_units(hist, variables):
    """The optimiser's iteration history with its design columns in the variables' own units
    (the optimisers see each free variable divided by its power-of-two scale; nothing a person
    reads may hold those scaled values)."""
    if hist is None:
        return None
    hist = hist.copy()
    for v in variables:
        if v.name in hist.columns and not v.fixed:
            hist[v.name] = hist[v.name].astype(float) * v.scale
    return hist


def run_compare(spec, log: StudyLog, backends, executor=None, progress_factory=None,
                model=None) -> list:
    """Every backend on the same problem, start and tolerances; a failing backend is recorded."""
    out = []
    for b in backends:
        prog = progress_factory(b) if progress_factory else None
        try:
            out.append(run_optimize(spec, log, b, executor, prog, model=model))
        except (KeyboardInterrupt, InputError):
            raise
        except Exception as exc:  # one broken backend must not lose the others
            msg = f"{type(exc).__name__}: {exc}"
            log.finish_run(b, RunStatus.ERROR, {"backend": b, "error": msg})
            out.append({"backend": b, "error": msg, "success": False})
        finally:
            if prog is not None:
                prog.close()
    return out


def is_finite(v) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)
