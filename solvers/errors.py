"""Exception types of the optimisation layer."""

from __future__ import annotations


class EvaluationFailed(Exception):
    """Raised by a black box that cannot evaluate a point (bad geometry, FE not converging).

    A failed evaluation is a recorded outcome, never a crash: the evaluator records it with
    ``reason`` and ``info`` and each backend steps back from it.
    """

    def __init__(self, reason: str, info: dict | None = None):
        super().__init__(reason)
        self.reason = str(reason)
        self.info = dict(info or {})


class BudgetExhausted(Exception):
    """The evaluation budget (``max_evaluations``) is used up; the backend stops."""


class PointFailed(Exception):
    """Internal: a point needed by a backend (base point or its gradient) failed."""

    def __init__(self, x, reason: str):
        super().__init__(reason)
        self.x = x
        self.reason = reason


class StopRequested(Exception):
    """The user callback asked to stop."""


class PassedTest(Exception):
    """Internal: raised inside a backend's callback when the point ``x`` passes the kit's
    convergence test (``Session.stop_point``; ``projected``: after a feasibility projection),
    to end the backend's own loop there."""

    def __init__(self, x, projected: bool = False):
        super().__init__("passed the kit's convergence test")
        self.x, self.projected = x, projected
