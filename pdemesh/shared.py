"""What the worker processes of one local pool need to know of each other: whether a process
still runs (the same process, not a later one given its id), and the variable naming the
pool's owner.

The pool (``pdemesh.study.executors.PoolExecutor``) also makes a folder its workers share,
for results that several of them would otherwise each compute (the buckling modes of a
finite-difference base point, and the claim of the worker computing them, which the others
wait for: :mod:`pdemesh.container.probes`). It hands the folder to the model each worker
builds (``Model.share``), which passes it to what owns the reuse
(``probes.ProbeBases.folder``); nothing reads it from a process global. What is shared is
written once, atomically (a temporary name, then ``os.replace``), and read back bit for
bit, so a value never depends on which process computed it.
"""

from __future__ import annotations

import os
from pathlib import Path

# pid of the process whose pool's fork server this is (set by the pool, read by the fork
# server in pdemesh.study.workerenv so that it dies with that process)
OWNER_VARIABLE = "PDEMESH_POOL_OWNER"


def started(pid: int) -> int | None:
    """When process ``pid`` started (Linux: clock ticks after boot, field 22 of
    /proc/<pid>/stat), or None where that cannot be read. With its pid this names one
    process: the system may give a dead process's pid to a new one."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return int(stat.rsplit(")", 1)[1].split()[19])  # fields after "(name)" start at 3
    except (OSError, IndexError, ValueError):
        return None


def alive(pid: int, start: int | None = None) -> bool:
    """Whether process ``pid`` runs, and, with ``start`` (from :func:`started`), is the same
    process that started then rather than a later one given its pid (POSIX: signal 0 only
    checks; on Windows signal 0 is CTRL_C_EVENT, so there every pid counts as alive)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        pass
    if start is not None:
        now = started(pid)
        return now is None or now == start
    return True
