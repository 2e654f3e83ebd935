"""Cached, recorded, batch evaluation of a Problem's black box through an executor."""

from __future__ import annotations

import enum
import functools
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from .errors import BudgetExhausted, EvaluationFailed
from .problem import Problem

__all__ = ["EvaluationRecord", "Evaluator", "Status", "evaluate_once", "key_of", "violation"]


class Status(enum.StrEnum):
    """Outcome of one evaluation (stored as its string value)."""

    OK = "ok"
    FAILED = "failed"


def key_of(x) -> bytes:
    """Cache key: the exact bytes of x as contiguous float64 (``.hex()`` for text keys)."""
    return np.ascontiguousarray(x, dtype=np.float64).tobytes()


@dataclass
class EvaluationRecord:
    """One distinct black-box evaluation (:class:`Status` OK or FAILED)."""

    x: np.ndarray
    f: float
    eq: np.ndarray
    ineq: np.ndarray
    info: dict = field(default_factory=dict)
    status: Status = Status.OK
    reason: str | None = None
    is_probe: bool = False
    seconds: float = 0.0
    index: int = -1
    replayed: bool = False

    @property
    def ok(self) -> bool:
        return self.status == Status.OK

    @property
    def max_violation(self) -> float:
        """max(|eq|, ineq+) (inf for a failed point)."""
        if not self.ok:
            return np.inf
        return violation(self.eq, self.ineq)

    def to_dict(self) -> dict:
        """JSON-friendly dict (x as a list of floats, which round-trips exactly)."""
        return {
            "index": self.index,
            "x": [float(v) for v in self.x],
            "f": float(self.f),
            "eq": [float(v) for v in self.eq],
            "ineq": [float(v) for v in self.ineq],
            "info": dict(self.info),
            "status": str(self.status),
            "reason": self.reason,
            "is_probe": bool(self.is_probe),
            "seconds": float(self.seconds),
        }

    @classmethod
    def from_dict(cls, d) -> EvaluationRecord:
        """Inverse of :meth:`to_dict` (missing keys get defaults)."""
        return cls(
            x=np.asarray(d["x"], dtype=float),
            f=float(d.get("f", np.nan) if d.get("f") is not None else np.nan),
            eq=np.asarray(d.get("eq", ()), dtype=float),
            ineq=np.asarray(d.get("ineq", ()), dtype=float),
            info=dict(d.get("info") or {}),
            status=Status(d.get("status", Status.OK)),
            reason=d.get("reason"),
            is_probe=bool(d.get("is_probe", False)),
            seconds=float(d.get("seconds", 0.0)),
            index=int(d.get("index", -1)),
        )


def violation(eq, ineq) -> float:
    """max(0, |eq|, ineq): the one violation measure of the kit (constraints normalised)."""
    v = 0.0
    if len(eq):
        v = max(v, float(np.max(np.abs(eq))))
    if len(ineq):
        v = max(v, float(np.max(ineq)))
    return v


def _as_vector(value, n, what):
    if value is None:
        arr = np.zeros(0)
    else:
        arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size != n:
        raise ValueError(f"black box returned {arr.size} {what} values, problem declares {n}")
    return arr


def call_black_box(evaluate, n_eq, n_ineq, pass_base, item):
    """Run one evaluation of item = (x, base); return a plain tuple (picklable, for pools)."""
    x, base = item
    t0 = time.perf_counter()
    try:
        if pass_base:
            out = evaluate(np.array(x, dtype=float), base=np.array(base, dtype=float))
        else:
            out = evaluate(np.array(x, dtype=float))
    except EvaluationFailed as exc:
        out = exc
    return _outcome(out, time.perf_counter() - t0, n_eq, n_ineq)


def call_black_box_items(evaluate, evaluate_group, n_eq, n_ineq, item):
    """Run ("one", (x, base)) through :func:`call_black_box`, or ("group", (xs, base))
    through ``evaluate_group(xs, base)``; return a list of plain tuples, one per point."""
    kind, payload = item
    if kind == "one":
        return [call_black_box(evaluate, n_eq, n_ineq, True, payload)]
    xs, base = payload
    outs = evaluate_group([np.array(x, dtype=float) for x in xs], np.array(base, dtype=float))
    if len(outs) != len(xs):
        raise ValueError(f"evaluate_group returned {len(outs)} results for {len(xs)} points")
    return [_outcome(out, seconds, n_eq, n_ineq) for out, seconds in outs]


def _outcome(out, seconds, n_eq, n_ineq):
    """The plain tuple of one black-box output (or the EvaluationFailed it raised)."""
    if isinstance(out, EvaluationFailed):
        return (Status.FAILED, np.nan, None, None, out.info, out.reason, seconds)
    if not isinstance(out, tuple) or len(out) not in (3, 4):
        raise ValueError("evaluate(x) must return (f, eq, ineq) or (f, eq, ineq, info)")
    info = dict(out[3] or {}) if len(out) == 4 else {}
    f = float(np.asarray(out[0], dtype=float).reshape(()))
    eq = _as_vector(out[1], n_eq, "equality")
    ineq = _as_vector(out[2], n_ineq, "inequality")
    if not (np.isfinite(f) and np.isfinite(eq).all() and np.isfinite(ineq).all()):
        return (Status.FAILED, f, eq, ineq, info, "non-finite output (NaN/inf)", seconds)
    return (Status.OK, f, eq, ineq, info, None, seconds)


def call_gradient(gradient, n, n_eq, n_ineq, x):
    """Run ``gradient(x)`` (``Problem.gradient``); the plain tuple of :func:`_outcome` and
    the derivatives (g (n,), J_eq, J_ineq), or None for a failed point."""
    t0 = time.perf_counter()
    try:
        out = gradient(np.array(x, dtype=float))
    except EvaluationFailed as exc:
        return _outcome(exc, time.perf_counter() - t0, n_eq, n_ineq), None
    if not isinstance(out, tuple) or len(out) != 7:
        raise ValueError("gradient(x) must return (f, eq, ineq, info, grad_f, J_eq, J_ineq)")
    g = np.asarray(out[4], dtype=float).reshape(n)
    Je = np.asarray(out[5], dtype=float).reshape(n_eq, n)
    Ji = np.asarray(out[6], dtype=float).reshape(n_ineq, n)
    return _outcome(out[:4], time.perf_counter() - t0, n_eq, n_ineq), (g, Je, Ji)


def evaluate_once(evaluate, x, n_eq: int, n_ineq: int) -> EvaluationRecord:
    """One evaluation of ``evaluate`` at x as a record (a failure is a FAILED record)."""
    x = np.array(x, dtype=float)
    status, f, eq, ineq, info, reason, seconds = call_black_box(evaluate, n_eq, n_ineq, False,
                                                                (x, x))
    return EvaluationRecord(
        x=x, f=float(f), eq=np.full(n_eq, np.nan) if eq is None else eq,
        ineq=np.full(n_ineq, np.nan) if ineq is None else ineq, info=info, status=status,
        reason=reason, seconds=seconds)


class Evaluator:
    """Evaluates a Problem with a cache keyed on the exact bytes of x.

    - ``executor``: anything with ``map(fn, iterable)`` (default: serial); one batch of new points
      is sent through one ``map`` call.
    - ``recorder(record)`` is called once per DISTINCT new black-box evaluation, as soon as it is
      back (in batch order).
    - ``cache``: records (EvaluationRecord or dicts of :meth:`EvaluationRecord.to_dict`) of an
      earlier run; a point found there is replayed without calling the black box, is NOT passed
      to the recorder, and its record has ``replayed=True`` (counted in ``n_replayed``).
    - ``max_evaluations`` caps distinct points used (new + replayed); past it
      :class:`BudgetExhausted` is raised before evaluating.
    """

    def __init__(
        self,
        problem: Problem,
        *,
        executor=None,
        recorder: Callable | None = None,
        cache: Iterable | None = None,
        max_evaluations: int | None = None,
    ):
        self.problem = problem
        self.executor = executor
        self.recorder = recorder
        self.max_evaluations = max_evaluations
        self._cache: dict[bytes, EvaluationRecord] = {}
        self._seed: dict[bytes, EvaluationRecord] = {}
        self.records: list[EvaluationRecord] = []  # distinct points used, in order
        self.n_evaluations = 0  # new black-box calls
        self.n_replayed = 0
        self.n_cache_hits = 0
        self.n_failed = 0
        self.seconds = 0.0  # black-box seconds of new evaluations
        self._next_index = 0
        self._listeners: list[Callable] = []
        self._derivatives: dict[bytes, tuple] = {}  # exact derivatives by design key
        self.n_gradients = 0  # exact-gradient calls of the black box
        if cache is not None:
            self.seed_cache(cache)

    # ---- cache ---------------------------------------------------------------------------
    def seed_cache(self, records: Iterable) -> int:
        """Pre-fill the replay cache from earlier records; return how many were added."""
        added = 0
        for r in records:
            rec = r if isinstance(r, EvaluationRecord) else EvaluationRecord.from_dict(r)
            if rec.x.shape != (self.problem.n,):
                raise ValueError(f"seeded record has x of shape {rec.x.shape}")
            k = key_of(rec.x)
            if k in self._cache or k in self._seed:
                continue
            self._seed[k] = rec
            self._next_index = max(self._next_index, rec.index + 1)
            added += 1
        return added

    def add_listener(self, fn: Callable) -> None:
        """Internal hook: fn(record) for every distinct point used (new or replayed)."""
        self._listeners.append(fn)

    def lookup(self, x) -> EvaluationRecord | None:
        return self._cache.get(key_of(x))

    @property
    def n_distinct(self) -> int:
        return self.n_evaluations + self.n_replayed

    # ---- evaluation ----------------------------------------------------------------------
    def evaluate(self, x, *, is_probe: bool = False) -> EvaluationRecord:
        return self.evaluate_many([x], [is_probe])[0]

    def evaluate_many(self, points, probes=None, base=None) -> list[EvaluationRecord]:
        """Evaluate a batch; new distinct points go through ONE executor.map call.

        ``base``: the FD base point of a batch of probes; passed to ``evaluate(x, base=...)``
        for probes when the problem has ``pass_base=True`` (base points get base = x).
        """
        pts = [np.array(p, dtype=float) for p in points]
        probes = [False] * len(pts) if probes is None else list(probes)
        keys = [key_of(p) for p in pts]
        todo: dict[bytes, tuple[np.ndarray, bool]] = {}
        for k, p, pr in zip(keys, pts, probes, strict=True):
            if k in self._cache:
                self.n_cache_hits += 1
            elif k in self._seed:
                rec = self._seed.pop(k)
                rec.replayed = True
                self.n_replayed += 1
                self._store(k, rec)
            elif k in todo:
                self.n_cache_hits += 1
                if not pr:
                    todo[k] = (todo[k][0], False)
            else:
                todo[k] = (p, pr)
        if todo:
            if self.max_evaluations is not None and (
                self.n_distinct + len(todo) > self.max_evaluations
            ):
                raise BudgetExhausted(
                    f"evaluation budget of {self.max_evaluations} distinct points exhausted"
                )
            self._run(todo, None if base is None else np.asarray(base, dtype=float))
        return [self._cache[k] for k in keys]

    def gradient(self, x):
        """(record, grad f, J_eq, J_ineq) at x from ``problem.gradient`` (one call through
        the executor, kept by design key; the derivatives are None for a failed point). A
        design evaluated for the first time here is recorded as an evaluation like any other
        (once); one already known keeps its record (the gradient call gives the same
        values)."""
        pb = self.problem
        x = np.array(x, dtype=float)
        k = key_of(x)
        if k in self._derivatives:
            self.n_cache_hits += 1
            return (self._cache[k], *self._derivatives[k])
        known = k in self._cache or k in self._seed
        if not known and self.max_evaluations is not None and (
                self.n_distinct + 1 > self.max_evaluations):
            raise BudgetExhausted(
                f"evaluation budget of {self.max_evaluations} distinct points exhausted")
        mapper = map if self.executor is None else self.executor.map
        fn = functools.partial(call_gradient, pb.gradient, pb.n, pb.n_eq, pb.n_ineq)
        out, derivs = list(mapper(fn, [x]))[0]
        self.n_gradients += 1
        if known:
            rec = self.evaluate(x)  # the cached or replayed record
        else:
            self._store_new(k, x, False, out)
            rec = self._cache[k]
        if derivs is None or not rec.ok:
            return rec, None, None, None
        self._derivatives[k] = derivs
        return (rec, *derivs)

    def _run(self, todo, base):
        pb = self.problem
        items = list(todo.items())
        mapper = map if self.executor is None else self.executor.map
        groups = self._groups(items, base)
        if groups:
            fn = functools.partial(call_black_box_items, pb.evaluate, pb.evaluate_group,
                                   pb.n_eq, pb.n_ineq)
            per_item = [None] * len(items)
            results = mapper(fn, [payload for _, payload in groups])
            for (positions, _), outs in zip(groups, results, strict=True):
                for i, out in zip(positions, outs, strict=True):
                    per_item[i] = out
            outs = per_item
        else:
            fn = functools.partial(call_black_box, pb.evaluate, pb.n_eq, pb.n_ineq,
                                   pb.pass_base)
            xs = [(p, base if (pr and base is not None) else p) for _, (p, pr) in items]
            outs = mapper(fn, xs)
        for (k, (p, pr)), out in zip(items, outs, strict=True):
            self._store_new(k, p, pr, out)

    def _store_new(self, k, p, pr, out):
        """Record one new black-box evaluation (the plain tuple ``out``) and log it."""
        pb = self.problem
        status, f, eq, ineq, info, reason, seconds = out
        rec = EvaluationRecord(
            x=p.copy(),
            f=float(f),
            eq=np.full(pb.n_eq, np.nan) if eq is None else eq,
            ineq=np.full(pb.n_ineq, np.nan) if ineq is None else ineq,
            info=info,
            status=status,
            reason=reason,
            is_probe=pr,
            seconds=seconds,
            index=self._next_index,
        )
        self._next_index += 1
        self.n_evaluations += 1
        self.seconds += seconds
        self._store(k, rec)
        if self.recorder is not None:
            self.recorder(rec)

    def _groups(self, items, base):
        """How a batch goes out when the problem evaluates probe groups and the executor
        asks for ``probe_groups`` of them: its base point alone, then its probes in that many
        contiguous groups; a list of ((item positions,), ("one" | "group", payload)), or
        None for one point per call (records keep the batch order either way)."""
        pb = self.problem
        n_groups = int(getattr(self.executor, "probe_groups", 0) or 0)
        if pb.evaluate_group is None or base is None or n_groups < 1:
            return None
        bkey = key_of(base)
        heads = [i for i, (k, (_, pr)) in enumerate(items) if not pr and k == bkey]
        probes = [i for i, (_, (_, pr)) in enumerate(items) if pr]
        if not heads or len(probes) < 2 or len(heads) + len(probes) != len(items):
            return None  # the base point already known, or other points in the batch
        singles = self._singles(len(probes), n_groups + 1)
        grouped, alone = probes[: len(probes) - singles], probes[len(probes) - singles:]
        out = [((heads[0],), ("one", (items[heads[0]][1][0], items[heads[0]][1][0])))]
        for chunk in np.array_split(np.array(grouped), min(n_groups, len(grouped))):
            idx = tuple(int(i) for i in chunk)
            out.append((idx, ("group", ([items[i][1][0] for i in idx], base))))
        out += [((i,), ("one", (items[i][1][0], base))) for i in alone]
        return out

    def _singles(self, n_probes: int, workers: int) -> int:
        """How many of a batch's probes go out one by one after the groups, for the worker
        of the base point to take when it is done: t with c_b + t c_p = (c_b + P c_p) / W
        (c_b, c_p: median seconds of the last base points and probes evaluated here; P // 2W
        before any). Only the partition depends on these timings, never a value."""
        recent = [r for r in self.records[-50:] if not r.replayed and r.seconds]
        cb = [r.seconds for r in recent if not r.is_probe]
        cp = [r.seconds for r in recent if r.is_probe]
        if not cb or not cp:
            t = n_probes // (2 * workers)
        else:
            cb, cp = float(np.median(cb)), float(np.median(cp))
            t = round((n_probes * cp / workers - cb * (workers - 1) / workers) / cp)
        return int(np.clip(t, 0, n_probes - 1))

    def _store(self, k, rec):
        self._cache[k] = rec
        self.records.append(rec)
        if not rec.ok:
            self.n_failed += 1
        for fn in self._listeners:
            fn(rec)
