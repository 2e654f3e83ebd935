"""What the finite-difference probes of a container design reuse from their base point: its
buckling modes (Rayleigh-Ritz factors) and its factorised stiffness (the probes' linear
solves by iterative refinement). See docs/theory.md, "The container problem".

A probe evaluated in a process that did not evaluate its base point reads the base point's
modes from the pool's shared folder (``ProbeBases.folder``, handed down by the pool through
``Model.share``; :mod:`pdemesh.shared`), where the evaluating process
wrote them, or else recomputes them the way the base point's own evaluation computes them;
its factorised stiffness it always factorises afresh (the same matrix on the same ordering).
So a probe's value does not depend on which process evaluated what (the same bits).

A gradient's base point and its probes go out in one batch, so while one worker evaluates
the base point another starts on a probe, before the base modes exist. The evaluating
worker therefore claims the base point in the shared folder (a ``.pending`` file with its
process id and start time) until its modes are written; a probe finds the claim and waits
for the modes (after its own linear solve) instead of computing them a second time beside
it: two identical eigensolves on the two cores ran each 40 % slower than one alone (memory
bandwidth). The wait ends when the modes appear, or the claim goes (a failed evaluation) or
its process dies (a later process given its id does not count), or after ``WAIT_MAX``
seconds; then the probe computes the modes itself.
Waiting changes when a value is ready, never the value.
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from pdemesh import shared
from pdemesh.errors import DesignError

MODE_CACHE = 8  # base points whose buckling modes are kept (in the process, and shared)
WAIT_POLL = 0.005  # s between looks at the shared folder while another process claims a base
WAIT_MAX = 600.0  # s at most a probe waits for a claimed base point's modes (then computes)


def _shared_path(folder: Path | None, tag: str, key: bytes):
    """The file in the shared ``folder`` for the modes of the design with bytes ``key`` of the
    model named by ``tag``, or None without a folder."""
    if folder is None:
        return None
    return folder / f"modes-{hashlib.sha256(tag.encode() + key).hexdigest()[:32]}.npy"


def model_tag(*parts) -> str:
    """A tag naming the model whose modes are shared: a hash of its configuration and mesh
    (``repr`` of plain data, the bytes of arrays), so that two models in one pool never
    read each other's modes."""
    h = hashlib.sha256()
    for p in parts:
        h.update(np.ascontiguousarray(p).tobytes() if isinstance(p, np.ndarray)
                 else repr(p).encode())
    return h.hexdigest()[:16]


class ProbeBases:
    """Buckling modes of recent base points (up to ``MODE_CACHE``) and the factorised
    stiffness of the latest one (one at a time: a gradient's probes share their base).

    ``shell_model(x)`` builds the shell model of design x (the container model's own path);
    ``n_modes`` and ``membrane`` are the study's buckling settings; ``tag`` names the model
    in the pool's shared folder (:func:`model_tag` of its configuration and mesh);
    ``folder`` is that folder (a ``Path``), set by the pool through ``Model.share``, or None
    (nothing shared: a serial run, a Dask worker).
    """

    def __init__(self, shell_model, n_modes: int, membrane: str, tag: str = ""):
        self._shell_model, self.n_modes, self.membrane = shell_model, n_modes, membrane
        self.tag = tag
        self.modes_by_design: dict = {}  # design bytes -> (k, n, 6) modes
        self._stiffness = None  # (design bytes, BaseStiffness)
        self._written: list = []  # shared files this process wrote, oldest first
        self.folder: Path | None = None

    def remember(self, x: np.ndarray, modes: np.ndarray, stiffness=None) -> None:
        """Keep base point x's modes (and share them, in a pool) and, if given, its
        factorised stiffness."""
        key = x.tobytes()
        self._keep(key, modes)
        self._share(key, modes)
        if stiffness is not None:
            self.keep_stiffness(x, stiffness)

    def _keep(self, key: bytes, modes: np.ndarray) -> None:
        """Keep modes in this process (the newest last; at most MODE_CACHE)."""
        self.modes_by_design.pop(key, None)
        self.modes_by_design[key] = modes
        while len(self.modes_by_design) > MODE_CACHE:
            self.modes_by_design.pop(next(iter(self.modes_by_design)))

    def _share(self, key: bytes, modes: np.ndarray) -> None:
        """Write the modes to the shared folder (atomically) and drop this process's oldest
        shared files beyond MODE_CACHE. Sharing is an optimisation: a failed write is
        ignored (the other processes then recompute)."""
        path = _shared_path(self.folder, self.tag, key)
        if path is None or path.exists():
            return
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as fh:
                np.save(fh, modes, allow_pickle=False)
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)
            return
        self._written.append(path)
        while len(self._written) > MODE_CACHE:
            self._written.pop(0).unlink(missing_ok=True)

    def claim(self, x: np.ndarray):
        """Claim base point x in the shared folder while this process computes its modes: a
        ``.pending`` file holding this process's id and start time (so that a later process
        given the same id is no claimant), or None outside a pool. Give it back with
        :meth:`release` (also when the evaluation fails)."""
        path = _shared_path(self.folder, self.tag, x.tobytes())
        if path is None:
            return None
        pending = path.with_suffix(".pending")
        tmp = pending.with_name(f"{pending.name}.{os.getpid()}.tmp")
        try:
            start = shared.started(os.getpid())
            tmp.write_text(f"{os.getpid()}" + ("" if start is None else f" {start}"))
            os.replace(tmp, pending)
        except OSError:
            tmp.unlink(missing_ok=True)
            return None
        return pending

    @staticmethod
    def release(pending) -> None:
        """Remove a claim made by :meth:`claim` (None: nothing)."""
        if pending is not None:
            pending.unlink(missing_ok=True)

    def _claimant(self, key: bytes) -> int | None:
        """The id of another live process that claims the design with bytes ``key``, or
        None."""
        path = _shared_path(self.folder, self.tag, key)
        if path is None:
            return None
        try:
            pid, *start = map(int, path.with_suffix(".pending").read_text().split())
        except (OSError, ValueError):
            return None
        live = shared.alive(pid, start[0] if start else None)
        return pid if pid != os.getpid() and live else None

    def _awaited_modes(self, key: bytes) -> np.ndarray | None:
        """The shared modes of the design with bytes ``key``: at once if written, else after
        waiting while another live process claims it (at most WAIT_MAX s); None if they do
        not come."""
        deadline = time.monotonic() + WAIT_MAX
        while True:
            claimed = self._claimant(key) is not None
            modes = self._shared_modes(key)  # after the claim: written before it went
            if modes is not None or not claimed or time.monotonic() > deadline:
                return modes
            time.sleep(WAIT_POLL)

    def _shared_modes(self, key: bytes) -> np.ndarray | None:
        path = _shared_path(self.folder, self.tag, key)
        if path is None:
            return None
        try:
            return np.load(path, allow_pickle=False)
        except (OSError, ValueError):  # not there (yet), or dropped by its writer
            return None

    def keep_stiffness(self, x: np.ndarray, stiffness) -> None:
        """Keep base point x's factorised stiffness (None: drop it), closing the one before."""
        if self._stiffness is not None:
            self._stiffness[1].close()
        self._stiffness = None if stiffness is None else (x.tobytes(), stiffness)

    def modes(self, base: np.ndarray) -> np.ndarray:
        """The buckling modes of design ``base``: kept, else shared by the process that
        evaluated it (waited for while it evaluates it), else computed as its evaluation
        computes them (its stiffness is then kept too)."""
        key = base.tobytes()
        modes = self.modes_by_design.get(key)
        if modes is None:
            modes = self._awaited_modes(key)
            if modes is not None:
                self._keep(key, modes)
        if modes is None:
            from pdemesh.shell import buckle

            b = buckle(self._shell_model(base), n_modes=self.n_modes, backend="native",
                       membrane=self.membrane, count_negative=False, keep_stiffness=True)
            modes = b.modes
            self.remember(base, modes, b.stiffness)
        return modes

    def stiffness(self, base: np.ndarray):
        """The factorised stiffness of design ``base`` (``pdemesh.shell.buckling.BaseStiffness``):
        the one its own evaluation kept, else factorised now (the same matrix on the same
        ordering, so the same numbers)."""
        from pdemesh.shell.buckling import BaseStiffness

        if self._stiffness is None or self._stiffness[0] != base.tobytes():
            self.keep_stiffness(base, BaseStiffness(self._shell_model(base), self.membrane))
        return self._stiffness[1]


def run_to_end(gen, probe_bases: ProbeBases):
    """Drive an analysis generator (``ContainerModel._analysis``): send each base point it
    pauses for the base point's modes (``ProbeBases.modes``); return what it returns."""
    try:
        wanted = next(gen)
        while True:
            wanted = gen.send(probe_bases.modes(wanted))
    except StopIteration as done:
        return done.value


def analyse_group(analysis, xs, probe_bases: ProbeBases, size: int) -> list:
    """(outputs or the DesignError raised, seconds) of every probe x in xs, ``analysis(x)``
    being its analysis generator: in rounds of ``size`` probes, each run to its pause (where
    it needs the base modes), then all finished with the modes (fetched, or waited for, once).
    The seconds are each probe's own steps; a wait counts to the first of its round."""
    out: list = [None] * len(xs)
    for start in range(0, len(xs), size):
        waiting = []
        for i in range(start, min(start + size, len(xs))):
            t0 = time.perf_counter()
            gen = analysis(np.asarray(xs[i], dtype=float))
            try:
                waiting.append((i, gen, next(gen)))
                info = None
            except StopIteration as done:
                info = done.value.info
            except DesignError as exc:
                info = exc
            out[i] = (info, time.perf_counter() - t0)
        for i, gen, wanted in waiting:
            t0 = time.perf_counter()
            try:
                gen.send(probe_bases.modes(wanted))
                raise RuntimeError("an analysis paused twice")  # pragma: no cover
            except StopIteration as done:
                info = done.value.info
            except DesignError as exc:  # of the probe, or of its base point's modes
                info = exc
            finally:
                gen.close()
            out[i] = (info, out[i][1] + time.perf_counter() - t0)
    return out
