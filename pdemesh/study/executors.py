"""Executors for sweeps and FD batches: serial, a persistent local process pool, or Dask.

Each has ``map(fn, items)`` (ordered, what solvers/ uses for finite-difference batches) and
``as_completed(fn, items)`` yielding ``(position, result)`` as results arrive (dynamic load
balancing for sweeps). Use as a context manager; closing shuts workers down.

Worker processes are persistent: a study opens its pool once, every worker builds the study's
model once when it starts (``warm``: a :class:`~pdemesh.models.ModelRef`), and FD batches,
sweep points and the backends of a comparison all reuse it. Local workers come from a fork
server that has already imported numpy, scipy and pdemesh (fast start, and no fork of a
parent that holds threads), and run their numerical libraries single-threaded: the workers
already fill the cores (threaded BLAS in several processes on two cores spins against itself:
measured 8x slower small GEMMs). A local pool's workers share a folder (:mod:`pdemesh.shared`)
for results that several of them would otherwise compute, removed when the pool closes; Dask
workers, possibly on other machines, share none.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

from pdemesh.errors import InputError
from pdemesh.extras import require
from pdemesh.shared import OWNER_VARIABLE, alive, started

PRELOAD = ["pdemesh.study.workerenv", "numpy", "scipy.sparse", "scipy.sparse.linalg",
           "pdemesh.models", "pdemesh.container", "pdemesh.shell"]


def _init_worker(warm, shared=None, owner=None) -> None:
    """Workers leave Ctrl-C to the parent (which shuts the pool down cleanly), die with the
    pool's process however it dies (``owner``: its pid and start time;
    :func:`~pdemesh.study.workerenv.die_with`), run numerical libraries single-threaded, and
    build the study's model once (``warm``, a ``models.ModelRef``), handing it the pool's
    shared folder (``Model.share``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from pdemesh.study.workerenv import die_with, single_threaded

    if owner is not None:
        die_with(*owner)
    single_threaded()
    if warm is not None:
        warm.model().share(shared)


class SerialExecutor:
    """Evaluate in this process."""

    workers = 1
    description = "serial"
    probe_groups = 0  # FD probes one per call (solvers.Evaluator)

    def map(self, fn, items):
        return [fn(x) for x in items]

    def as_completed(self, fn, items):
        for i, x in enumerate(items):
            yield i, fn(x)

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _context():
    """The fork server context (else spawn). From the main thread, the fork server is told
    its owner (``pdemesh.shared.OWNER_VARIABLE``), so that it dies with this process: the kernel's
    parent-death signal follows the thread that started it, and the main thread outlives
    the process's others."""
    if threading.current_thread() is threading.main_thread():
        os.environ[OWNER_VARIABLE] = str(os.getpid())
    try:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        return ctx
    except ValueError:  # no fork server on this platform
        return mp.get_context("spawn")


SHARED_PREFIX = "pdemesh-shared-"


def _shared_folder() -> str:
    """A new folder for the pool's workers to share (:mod:`pdemesh.shared`): in memory
    (/dev/shm) where there is one, else in the system's temporary directory. Its name holds
    this process's id; folders left by processes that died without closing their pool
    (killed) are removed here."""
    shm = Path("/dev/shm")
    base = shm if shm.is_dir() and os.access(shm, os.W_OK) else Path(tempfile.gettempdir())
    for old in base.glob(f"{SHARED_PREFIX}*-*"):
        pid = old.name[len(SHARED_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and not alive(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    return tempfile.mkdtemp(prefix=f"{SHARED_PREFIX}{os.getpid()}-", dir=base)


class PoolExecutor(SerialExecutor):
    """A persistent local process pool; ``warm`` is built in every worker as it starts.
    The workers share a folder (:mod:`pdemesh.shared`), handed to the model they build and
    removed when the pool closes."""

    def __init__(self, workers: int, warm=None):
        self.workers = workers
        # a gradient's base point goes to one worker and its probes in groups to the others,
        # which prepare them while it runs (the shared folder brings them its results)
        self.probe_groups = workers - 1
        self.description = f"process pool ({workers} workers)"
        self.shared = _shared_folder()
        owner = (os.getpid(), started(os.getpid()))  # the workers die with this process
        try:
            self.pool = cf.ProcessPoolExecutor(workers, mp_context=_context(),
                                               initializer=_init_worker,
                                               initargs=(warm, self.shared, owner))
            # start every worker now (the pool starts them lazily), so that their start-up
            # and model building overlap with the parent's own work
            for fut in [self.pool.submit(_noop) for _ in range(workers)]:
                fut.result()
        except BaseException:
            shutil.rmtree(self.shared, ignore_errors=True)
            raise

    def map(self, fn, items):
        return list(self.pool.map(fn, items))

    def as_completed(self, fn, items):
        futures = {self.pool.submit(fn, x): i for i, x in enumerate(items)}
        try:
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)
        shutil.rmtree(self.shared, ignore_errors=True)


def _noop():
    return None


class DaskExecutor(SerialExecutor):
    """A dask.distributed Client on a scheduler address (load-balanced with as_completed)."""

    def __init__(self, address: str, warm=None):
        Client = require("distributed", "a sweep on a dask scheduler").Client

        try:
            self.client = Client(address, timeout="20s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise InputError(f"cannot connect to the dask scheduler {address!r}: {exc}",
                             source="scheduler") from None
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self.description = f"dask scheduler {address} ({self.workers} workers)"
        if warm is not None:  # build the model once in every worker process
            self.client.run(_warm, warm)

    def map(self, fn, items):
        futures = self.client.map(fn, list(items), pure=False)
        return self.client.gather(futures)

    def as_completed(self, fn, items):
        as_completed = require("distributed", "a sweep on a dask scheduler").as_completed
        futures = self.client.map(fn, list(items), pure=False)
        pos = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                yield pos[fut.key], fut.result()
        finally:
            self.client.cancel(futures)

    def close(self):
        self.client.close()


def _warm(ref):
    ref.model()


def make_executor(workers: int = 1, scheduler: str = "", warm=None):
    """Dask when a scheduler address is given, else a pool for workers > 1, else serial."""
    if scheduler:
        return DaskExecutor(scheduler, warm)
    if workers > 1:
        return PoolExecutor(workers, warm)
    return SerialExecutor()
