"""Evaluator: cache, recorder, failures, seeded replay, budget."""

import numpy as np
import pytest

import solvers
from solvers.evaluator import key_of
from solvers.testproblems import hs_problem


def _counting(case):
    calls = []
    inner = case.problem.evaluate

    def evaluate(x):
        calls.append(x.copy())
        return inner(x)

    pb = case.problem
    return solvers.Problem(evaluate, pb.x0, pb.lower, pb.upper, n_eq=pb.n_eq,
                           n_ineq=pb.n_ineq), calls


def test_cache_makes_repeats_free():
    pb, calls = _counting(hs_problem("HS035"))
    ev = solvers.Evaluator(pb)
    x = np.array([0.5, 0.25, 1.0])
    a = ev.evaluate(x)
    b = ev.evaluate(x.copy())
    ev.evaluate_many([x, x, x + 1])
    assert a is b and len(calls) == 2
    assert ev.n_evaluations == 2 and ev.n_cache_hits == 3


def test_recorder_sees_every_distinct_evaluation_once():
    case = hs_problem("HS071")
    seen = []
    r = solvers.minimize(case.problem, "scipy-bfgs-al", recorder=seen.append)
    keys = [key_of(s.x) for s in seen]
    assert len(keys) == len(set(keys)) == r.n_evaluations
    assert [s.index for s in seen] == list(range(len(seen)))
    assert any(s.is_probe for s in seen) and any(not s.is_probe for s in seen)
    assert all(isinstance(s, solvers.EvaluationRecord) and s.seconds >= 0 for s in seen)
    assert r.n_cache_hits > 0


def _failing(x):
    if x[0] > 1.0:
        raise solvers.EvaluationFailed("folded mesh", {"where": float(x[0])})
    if x[1] > 1.0:
        return float("nan"), [], []
    return float(x @ x), [], [], {"extra": 1.0}


def test_failures_are_recorded_not_raised():
    pb = solvers.Problem(_failing, [0.0, 0.0], -5, 5)
    seen = []
    ev = solvers.Evaluator(pb, recorder=seen.append)
    ok, bad, nan = ev.evaluate_many([[0.5, 0.5], [2.0, 0.0], [0.0, 2.0]])
    assert ok.ok and ok.info == {"extra": 1.0}
    assert bad.status == "failed" and bad.reason == "folded mesh" and bad.info["where"] == 2.0
    assert nan.status == "failed" and "non-finite" in nan.reason
    assert ev.n_failed == 2 and [s.status for s in seen] == ["ok", "failed", "failed"]
    assert bad.max_violation == np.inf


def test_other_exceptions_propagate():
    def broken(x):
        raise KeyError("bug")

    pb = solvers.Problem(broken, [0.0], -1, 1)
    with pytest.raises(KeyError):
        solvers.Evaluator(pb).evaluate([0.0])


def _never_called(x):
    raise AssertionError("black box called during replay")


def test_seeded_cache_replays_without_calls():
    case = hs_problem("HS071")
    log = []
    first = solvers.minimize(case.problem, "scipy-slsqp",
                             recorder=lambda r: log.append(r.to_dict()))
    pb = case.problem
    blind = solvers.Problem(_never_called, pb.x0, pb.lower, pb.upper, n_eq=1, n_ineq=1)
    new = []
    again = solvers.minimize(blind, "scipy-slsqp", cache=log, recorder=new.append)
    assert new == [] and again.n_evaluations == 0 and again.n_replayed == first.n_evaluations
    assert again.x.tobytes() == first.x.tobytes() and again.fun == first.fun
    assert again.history.equals(first.history)


def test_partial_replay_continues_indices_and_records_only_new():
    case = hs_problem("HS035")
    log = []
    first = solvers.minimize(case.problem, "scipy-bfgs-al", recorder=lambda r: log.append(r))
    half = log[: len(log) // 2]
    pb, calls = _counting(case)
    new = []
    ev = solvers.Evaluator(pb, recorder=new.append)
    assert ev.seed_cache(half) == len(half)
    again = solvers.minimize(pb, "scipy-bfgs-al", evaluator=ev)
    assert len(calls) == len(new) == first.n_evaluations - len(half)
    assert again.n_replayed == len(half)
    assert [r.index for r in new] == list(range(len(half), first.n_evaluations))
    replayed = [r for r in ev.records if r.replayed]
    assert len(replayed) == len(half) and not any(r.replayed for r in new)
    assert again.x.tobytes() == first.x.tobytes()


@pytest.mark.parametrize("backend", solvers.BACKENDS)
def test_budget_stops_with_best_point(backend):
    case = hs_problem("HS071")
    r = solvers.minimize(case.problem, backend, max_evaluations=16)
    assert r.n_evaluations <= 16 and not r.success and "budget" in r.message
    assert np.isfinite(r.fun)


def test_callback_can_stop():
    case = hs_problem("HS071")
    rows = []
    r = solvers.minimize(case.problem, "casadi-ipopt",
                         callback=lambda row: rows.append(row) or len(rows) >= 3)
    assert len(rows) == 3 and "callback" in r.message


def test_record_dict_round_trip():
    pb = solvers.Problem(_failing, [0.0, 0.0], -5, 5)
    ev = solvers.Evaluator(pb)
    for rec in ev.evaluate_many([[0.1, 0.3], [2.0, 0.0]]):
        back = solvers.EvaluationRecord.from_dict(rec.to_dict())
        assert back.x.tobytes() == rec.x.tobytes() and back.status == rec.status
        assert back.reason == rec.reason and back.index == rec.index


class _BaseAware:
    def __init__(self):
        self.calls = []

    def __call__(self, x, *, base):
        self.calls.append((x.copy(), base.copy()))
        return float(x @ x), [], []


def test_probes_are_told_their_base_point():
    bb = _BaseAware()
    pb = solvers.Problem(bb, [1.0, 2.0], -5, 5, pass_base=True)
    ev = solvers.Evaluator(pb)
    x = np.array([1.0, 2.0])
    solvers.fd_derivatives(ev, x, scheme="central")
    assert len(bb.calls) == 5
    assert all(np.array_equal(b, x) for _, b in bb.calls)
    y = np.array([0.5, 0.5])
    ev.evaluate(y)
    assert np.array_equal(bb.calls[-1][1], y)  # a base point is its own base


class _Grouping(_BaseAware):
    """A black box with ``evaluate_group``; probes with x[0] < 0 fail."""

    def __init__(self):
        super().__init__()
        self.groups = []

    def __call__(self, x, *, base):
        if x[0] < 0:
            raise solvers.EvaluationFailed("negative", info={"x0": float(x[0])})
        return super().__call__(x, base=base)

    def group(self, xs, base):
        self.groups.append(len(xs))
        out = []
        for x in xs:
            try:
                out.append((self(x, base=base), 0.5))
            except solvers.EvaluationFailed as exc:
                out.append((exc, 0.25))
        return out


class _Pool:
    """A serial executor that asks for probe groups and logs what each map call got."""

    def __init__(self, groups):
        self.probe_groups, self.items = groups, []

    def map(self, fn, items):
        items = list(items)
        self.items.append(items)
        return [fn(i) for i in items]


def test_probe_groups_keep_the_records_of_one_point_per_call():
    """With an executor asking for probe groups, a gradient's base point goes alone and its
    probes in groups (plus singles for the base point's worker); the records are those of
    one point per call, in the batch order, failures included."""
    def run(executor, group):
        bb = _Grouping()
        pb = solvers.Problem(bb, [0.0, 1.0, 2.0, 3.0], -5, 5, pass_base=True,
                             evaluate_group=bb.group if group else None)
        ev = solvers.Evaluator(pb, executor=executor)
        solvers.fd_derivatives(ev, np.array([1e-9, 1.0, 2.0, 3.0]), scheme="central")
        solvers.fd_derivatives(ev, np.array([0.5, 1.0, 2.0, 3.0]), scheme="forward")
        return ev.records, bb

    plain, _ = run(None, False)
    pool = _Pool(1)
    grouped, bb = run(pool, True)
    key = [(r.index, r.x.tobytes(), r.f, r.status, r.reason, r.is_probe) for r in plain]
    assert [(r.index, r.x.tobytes(), r.f, r.status, r.reason, r.is_probe)
            for r in grouped] == key
    assert any(r.status != "ok" for r in grouped)  # a failed probe, recorded
    kinds = [[k for k, _ in batch] for batch in pool.items]
    assert kinds[0][0] == "one" and "group" in kinds[0]  # base alone, then probes grouped
    assert sum(bb.groups) + sum(k == "one" for b in kinds for k in b) == len(grouped)
    # without groups from the executor, or with the base point already known: one per call
    assert run(_Pool(0), True)[1].groups == []
    pb = solvers.Problem(bb, [0.0, 1.0], -5, 5, pass_base=True, evaluate_group=bb.group)
    ev = solvers.Evaluator(pb, executor=_Pool(1))
    ev.evaluate(np.array([0.5, 1.0]))
    n = len(bb.groups)
    solvers.fd_derivatives(ev, np.array([0.5, 1.0]))
    assert len(bb.groups) == n
    with pytest.raises(TypeError, match="pass_base"):
        solvers.Problem(bb, [0.0], -1, 1, evaluate_group=bb.group)
