"""The gradient check of ``pdemesh check --gradients``: every exact output gradient of a model
against converged central differences of its outputs (docs/theory.md, "Design
sensitivities: the geometry").

For each free variable j, central differences (f(x + h e_j) - f(x - h e_j)) / 2h at the
relative steps ``STEPS`` (h = step max(|x_j|, scale_j)); per output the step kept is the one
whose estimate agrees best with the next smaller step's (where truncation and round-off
errors cross); the relative error is |exact - fd| / max(|exact|, |fd|, 1e-8 max_j |exact_j|)
(a zero entry is judged against the output's largest one).
"""

from __future__ import annotations

import time

import numpy as np

STEPS = (1e-3, 1e-4, 1e-5, 1e-6)  # relative central-difference steps tried, largest first
FLOOR = 1e-8  # of an output's largest gradient entry: the scale of its zero entries


def _differences(model, x, j: int, h_rel: float, names) -> dict:
    h = h_rel * max(abs(x[j]), model.variables.items[j].scale)
    xp, xm = x.copy(), x.copy()
    xp[j] += h
    xm[j] -= h
    h = 0.5 * (xp[j] - xm[j])  # the step as represented
    op, om = model.outputs(xp), model.outputs(xm)
    return {"h": h, **{k: (float(op[k]) - float(om[k])) / (2 * h) for k in names}}


def _converged(estimates: list[dict], name: str) -> tuple[float, float]:
    """(fd, h): the estimate of the step that agrees best with the next smaller one."""
    vals = [e[name] for e in estimates]
    if len(vals) == 1:
        return vals[0], estimates[0]["h"]
    k = int(np.argmin([abs(a - b) for a, b in zip(vals[:-1], vals[1:], strict=True)]))
    return vals[k + 1], estimates[k + 1]["h"]


def check_gradients(model, x, *, steps=STEPS, variables=None) -> dict:
    """{"rows": [{output, variable, exact, fd, rel_error, step}], "evaluation_s",
    "gradient_s", "fd_outputs"} at design x (full vector). Outputs: the model's
    differentiable ones that its objective and constraints read (constants left out);
    variables: the free ones (or ``variables``, names). gradient_s: one evaluation with its
    exact gradients (the values included); fd_outputs: those the optimisers take by FD."""
    x = np.asarray(x, dtype=float)
    model.outputs(x)  # a first call warms caches (imports, factorisation orderings)
    t0 = time.perf_counter()
    model.outputs(x)
    evaluation_s = time.perf_counter() - t0
    names = sorted(model.exact_outputs())
    t0 = time.perf_counter()
    _, grads = model.outputs_and_gradient(x, names)
    gradient_s = time.perf_counter() - t0
    free = [i for i, v in enumerate(model.variables.items) if not v.fixed]
    if variables is not None:
        free = [i for i in free if model.names[i] in set(variables)]
    rows = []
    for j in free:
        estimates = [_differences(model, x, j, s, names) for s in steps]
        for name in names:
            exact = float(grads[name][j])
            fd, h = _converged(estimates, name)
            scale = max(abs(exact), abs(fd), FLOOR * float(np.abs(grads[name]).max()), 1e-300)
            rows.append({"output": name, "variable": model.names[j], "exact": exact, "fd": fd,
                         "rel_error": abs(exact - fd) / scale, "step": h})
    fd_outputs = sorted(model.needed_outputs() - set(model.differentiable()))
    return {"rows": rows, "evaluation_s": evaluation_s, "gradient_s": gradient_s,
            "fd_outputs": fd_outputs}
