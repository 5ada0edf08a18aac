"""Where a node's jobs run: never in the node's own thread (issue #31, R3).

A job evaluated in the thread that serves it (``pso.workers: 1`` used to mean the serial
executor) looks at its cancel and deadline only between particles, each of which may take
minutes; a worker process is terminated at once.  So ``workers: 1`` is one worker process, and a
cancel or the deadline ends any job within one poll of the executor (50 ms) plus the time to
terminate its workers.
"""

from __future__ import annotations

from typing import Any

from ffsm_analysis.scenario.parallel import DaskExecutor, Executor, ProcessExecutor


def job_executor(workers: int, dask_address: str = '', scenario: Any = None) -> Executor:
    """Dask at the operator's ``dask_address``, else ``max(workers, 1)`` worker processes."""
    if dask_address:
        return DaskExecutor(dask_address)
    return ProcessExecutor(max(int(workers), 1), scenario=scenario)
