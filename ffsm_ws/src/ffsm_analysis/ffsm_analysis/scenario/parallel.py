"""Order-preserving ``map`` executors for one PSO generation (Section 4, Step 2 of the search).

* :class:`SerialExecutor`: in this process.
* :class:`ProcessExecutor`: ``concurrent.futures.ProcessPoolExecutor``; start method ``spawn`` by
  default (``forkserver`` and ``fork`` selectable).  ``spawn`` is the safe choice: the caller is
  often multi-threaded (ROS 2 executors, dask clients), and forking a threaded process may copy
  held locks into the child (CPython warns about it since 3.12); spawned workers also start
  without any inherited pinocchio model/data.  ``fork`` works with this package on Linux (tested)
  and starts faster.
* :class:`DaskExecutor`: ``dask.distributed.Client(address).map`` + ``gather``.

A :class:`~ffsm_analysis.model.free_floating.FreeFloatingManipulator` holds mutable pinocchio data
and is
not thread-safe, so workers never receive scenario objects: they receive the scenario *name or
path* and build it once per process and thread through :func:`cached_scenario` (an initializer
pre-builds it in process pools; dask workers build it lazily on their first task).

Evaluations run with one BLAS thread (:func:`one_blas_thread`): their linear algebra is 6x6 to
13x13, which OpenBLAS never splits, but its idle threads spin after each call and take the cores
from the other workers (measured: 20 % faster serial and in a 2-process pool on 2 cores).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
import concurrent.futures as cf
import contextlib
import dataclasses
import multiprocessing as mp
import os
from pathlib import Path
import threading
import time
from typing import Any

from ffsm_analysis.model.errors import Canceled, FfsmError

START_METHODS = ('spawn', 'forkserver', 'fork')


def one_blas_thread() -> contextlib.AbstractContextManager:
    """Context: BLAS limited to one thread (threadpoolctl), restored on exit.

    A no-op context when threadpoolctl is not installed (only the speed differs).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - depends on the environment
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api='blas')


class ChunkOneBlasThread:
    """Picklable ``xs -> [fn(x) for x in xs]`` with one BLAS thread during the chunk.

    Dask workers are not ours to limit for good: the limit holds for the chunk only.
    """

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def __call__(self, xs: list) -> list:
        with one_blas_thread():
            return [self.fn(x) for x in xs]


def scenario_key(scenario: Any) -> Any:
    """Cache key of a scenario: an existing file as an absolute path, else the name.

    A :class:`~ffsm_analysis.scenario.config.ScenarioSource` with model overrides stays a source
    (its
    scenario path normalized); one without overrides becomes the plain key.
    """
    if hasattr(scenario, 'robot_description'):
        inner = scenario_key(scenario.scenario)
        if not scenario.overrides:
            return inner
        return dataclasses.replace(scenario, scenario=inner)
    p = Path(scenario)
    return str(p.resolve()) if p.is_file() else str(scenario)


_LOCAL = threading.local()


def cached_scenario(scenario: Any) -> Any:
    """This thread's own :class:`~.config.Scenario` for ``scenario`` (built once).

    ``scenario`` is a name/path or a :class:`~ffsm_analysis.scenario.config.ScenarioSource`.  Per
    thread, not only per process: pinocchio data is mutable, so concurrent optimizations in
    one process (a multi-threaded ROS 2 node, a dask worker with several threads) must not share
    a model/data pair.
    """
    cache = getattr(_LOCAL, 'scenarios', None)
    if cache is None:
        cache = _LOCAL.scenarios = {}
    if scenario not in cache:
        if hasattr(scenario, 'load'):
            cache[scenario] = scenario.load()
        else:
            from ffsm_analysis.scenario.config import load_scenario

            cache[scenario] = load_scenario(scenario)
    return cache[scenario]


def warm_scenario(scenario: Any) -> None:
    """Worker initializer: build the scenario before the first task."""
    if scenario:
        cached_scenario(scenario)


class EvaluationCanceled(Canceled):
    """``Executor.map`` stopped because its ``cancel()`` callback returned True."""


def watch_parent(parent_pid: int, period: float = 0.5) -> None:
    """Exit this worker process as soon as its parent ``parent_pid`` is gone.

    A node killed with SIGKILL cannot close its pool; without this its workers would be left
    running (re-parented to init).
    """
    def loop() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(period)

    threading.Thread(target=loop, name='ffsm-parent-watch', daemon=True).start()


def die_with_parent() -> None:
    """Linux: the kernel sends this process SIGKILL when its parent dies (``PR_SET_PDEATHSIG``).

    Unlike :func:`watch_parent` this also ends a worker that is stopped (SIGSTOP) or stuck in
    native code, which no thread of its own can do (issue #25, N10: frozen orphans).
    """
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith('linux'):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)         # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):                        # pragma: no cover
        pass


def process_state(pid: int) -> str:
    """One-letter state of process ``pid`` from /proc (``'T'`` stopped, ``''`` unknown/gone)."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (OSError, IndexError):
        return ''


def _worker_init(parent_pid: int, initializer: Callable[..., None] | None,
                 initargs: tuple) -> None:
    import signal

    # A forked worker inherits the node's signal set-up (nodes.arm_hard_deadline): it must die
    # of the SIGTERM that terminates it.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.set_wakeup_fd(-1)
    die_with_parent()
    if os.getppid() != parent_pid:                           # died before the prctl
        os._exit(1)
    watch_parent(parent_pid)
    import numpy.linalg  # noqa: F401  (both BLAS libraries loaded, then limited for good:
    import scipy.linalg  # noqa: F401   this worker process only evaluates)

    one_blas_thread()
    if initializer is not None:
        initializer(*initargs)


Cancel = Callable[[], bool] | None
POLL_S = 0.05


class Executor:
    """``map(fn, items, cancel) -> list`` in item order; a context manager closing its workers.

    ``cancel()`` is polled between evaluations: once it returns True no further item starts,
    the ones running finish, and :class:`EvaluationCanceled` is raised.
    """

    workers: int = 1

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], cancel: Cancel = None) -> list:
        raise NotImplementedError

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any],
             cancel: Cancel = None) -> Iterator[tuple[int, Any]]:
        """``(index, fn(item))`` pairs as they finish (any order; each index once).

        For items that each take a second or more (atlas chunks): the caller can store each
        result as soon as it exists.  Default: the results of :meth:`map`, in order.
        """
        yield from enumerate(self.map(fn, items, cancel))

    def close(self, terminate: bool = False) -> None:
        """Release workers (idempotent); ``terminate`` kills running evaluations."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Evaluate in order in the calling process."""

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], cancel: Cancel = None) -> list:
        out = []
        with one_blas_thread():
            for x in items:
                if cancel is not None and cancel():
                    raise EvaluationCanceled
                out.append(fn(x))
        return out

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any],
             cancel: Cancel = None) -> Iterator[tuple[int, Any]]:
        for i, x in enumerate(items):
            if cancel is not None and cancel():
                raise EvaluationCanceled
            with one_blas_thread():
                y = fn(x)
            yield i, y


class WorkersLost(FfsmError, RuntimeError):
    """Workers kept dying or freezing: ``MAX_RESTARTS`` fresh pools could not finish a map."""


MAX_RESTARTS = 3


class ProcessExecutor(Executor):
    """Process pool; ``workers = 0`` uses ``os.cpu_count()`` processes.

    ``scenario`` (name or path) is pre-built in every worker by the initializer; ``initializer``
    and ``initargs`` replace that when given.  Every worker exits by itself when this process
    dies (:func:`watch_parent`, :func:`die_with_parent`).

    Watchdog (issue #25, N10): while a ``map`` waits, a worker found stopped (SIGSTOP, state
    ``T``) is killed; a killed or crashed worker breaks the pool, which is then replaced by a
    fresh one and only the unfinished items are submitted again (up to ``MAX_RESTARTS`` times).
    Results are per item, so they do not depend on which worker computed them.
    """

    def __init__(self, workers: int = 0, scenario: str | None = None,
                 start_method: str = 'spawn',
                 initializer: Callable[..., None] | None = None,
                 initargs: tuple = ()) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise ValueError(f'workers: must be an integer >= 0, got {workers!r}')
        if start_method not in START_METHODS:
            raise ValueError(f'start_method: one of {START_METHODS}, got {start_method!r}')
        if start_method not in mp.get_all_start_methods():
            raise ValueError(f'start_method: {start_method!r} is not available on this platform')
        self.workers = workers or os.cpu_count() or 1
        self.start_method = start_method
        if initializer is None:
            initializer = warm_scenario
            initargs = (scenario_key(scenario) if scenario else None,)
        self._init = (initializer, initargs)
        self.restarts = 0                     # pools replaced after a lost worker (all maps)
        self._pool: cf.ProcessPoolExecutor | None = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.workers, mp_context=mp.get_context(self.start_method),
            initializer=_worker_init, initargs=(os.getpid(), *self._init))

    def _kill_stopped_workers(self) -> None:
        for p in list(getattr(self._pool, '_processes', {}).values()):
            if p.pid is not None and process_state(p.pid) in ('T', 't'):
                os.kill(p.pid, 9)             # SIGKILL ends a stopped process at once

    def _replace_pool(self) -> None:
        old, self._pool = self._pool, None
        for p in list(getattr(old, '_processes', {}).values()):
            with contextlib.suppress(OSError):
                p.kill()
        old.shutdown(wait=True, cancel_futures=True)
        self.restarts += 1
        self._pool = self._new_pool()

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], cancel: Cancel = None) -> list:
        items = list(items)
        results = dict(self.imap(fn, items, cancel))
        return [results[i] for i in range(len(items))]

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any],
             cancel: Cancel = None) -> Iterator[tuple[int, Any]]:
        if self._pool is None:
            raise RuntimeError('ProcessExecutor: already closed')
        items = list(items)
        finished: set[int] = set()
        lost = 0
        while len(finished) < len(items):
            # One future per item: one evaluation costs 0.1-1 s, so load balance beats
            # batching, and cancel takes effect within one evaluation.
            futures = {self._pool.submit(fn, items[i]): i for i in range(len(items))
                       if i not in finished}
            pending = set(futures)
            try:
                while pending:
                    done, pending = cf.wait(pending, timeout=POLL_S,
                                            return_when=cf.FIRST_COMPLETED)
                    for f in done:
                        y = f.result()                       # BrokenProcessPool: lost worker
                        finished.add(futures[f])
                        yield futures[f], y
                    if pending and cancel is not None and cancel():
                        raise EvaluationCanceled
                    if pending:
                        self._kill_stopped_workers()
            except cf.process.BrokenProcessPool:
                lost += 1
                if lost > MAX_RESTARTS:
                    raise WorkersLost(f'{lost} worker pools lost their workers (killed or '
                                      'frozen) in one map') from None
                self._replace_pool()
            finally:
                for f in pending:
                    f.cancel()

    def close(self, terminate: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(getattr(pool, '_processes', {}).values())
        if terminate:
            for p in procs:
                # SIGKILL for a stopped worker: SIGTERM would wait for a SIGCONT.
                (p.kill if process_state(p.pid or 0) in ('T', 't') else p.terminate)()
        pool.shutdown(wait=True, cancel_futures=True)


CHUNKS_PER_WORKER = 4


class DaskExecutor(Executor):
    """dask.distributed cluster at ``address`` (``tcp://host:8786``) or an existing ``Client``.

    Workers need ``ffsm_analysis`` importable and build scenarios lazily
    (:func:`cached_scenario`).  A client created here is closed by :meth:`close`; a client passed
    in is left open.  A scheduler address is operator configuration (node parameter
    ``dask_scheduler_address``), never request data: a dask client unpickles what the cluster
    sends back.  Items go out in ``CHUNKS_PER_WORKER`` chunks per worker; a cancel stops the
    chunks not yet started.
    """

    def __init__(self, address: Any) -> None:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError('DaskExecutor: dask.distributed is not installed') from exc
        if isinstance(address, Client):
            self._client, self._owned = address, False
        else:
            if not address:
                raise ValueError('scheduler_address: empty')
            self._client, self._owned = Client(address), True
        self.workers = max(len(self._client.scheduler_info().get('workers', {})), 1)

    @property
    def client(self) -> Any:
        """The dask client."""
        return self._client

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], cancel: Cancel = None) -> list:
        if self._client is None:
            raise RuntimeError('DaskExecutor: already closed')
        from distributed import wait

        # Chunks rather than one task per item: a PSO particle takes ~25 ms, of the order of
        # dask's own cost per task (measured 15 ms per task on 2 cores, scheduler included);
        # CHUNKS_PER_WORKER chunks per worker keep the load balanced.
        xs = list(items)
        n_chunks = max(min(len(xs), CHUNKS_PER_WORKER * self.workers), 1)
        bounds = [round(i * len(xs) / n_chunks) for i in range(n_chunks + 1)]
        chunks = [xs[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        futures = self._client.map(ChunkOneBlasThread(fn), chunks, pure=False)
        try:
            while cancel is not None:
                try:
                    wait(futures, timeout=POLL_S)
                    break
                except TimeoutError:          # distributed's wait raises on its timeout
                    if cancel():
                        self._client.cancel(futures)
                        raise EvaluationCanceled from None
            return [y for chunk in self._client.gather(futures) for y in chunk]
        finally:
            for fut in futures:
                fut.release()

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any],
             cancel: Cancel = None) -> Iterator[tuple[int, Any]]:
        """One task per item (items of >= ~1 s each); a lost worker's tasks are rerun by dask."""
        if self._client is None:
            raise RuntimeError('DaskExecutor: already closed')
        from distributed import wait

        futures = self._client.map(ChunkOneBlasThread(fn), [[x] for x in items], pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        pending = set(futures)
        try:
            while pending:
                try:
                    done, pending = wait(pending, timeout=POLL_S, return_when='FIRST_COMPLETED')
                except TimeoutError:          # distributed's wait raises on its timeout
                    done = set()
                for f in done:
                    y = f.result()[0]         # a task that failed raises here
                    f.release()
                    yield index[f.key], y
                if pending and cancel is not None and cancel():
                    self._client.cancel(list(pending))
                    raise EvaluationCanceled
        finally:
            for f in pending:
                f.release()

    def close(self, terminate: bool = False) -> None:
        if self._client is not None and self._owned:
            self._client.close()
        self._client = None


def make_executor(workers: int = 1, scheduler_address: str = '',
                  scenario: str | None = None, start_method: str = 'spawn') -> Executor:
    """Executor for ``workers`` processes (0: all cores, 1: serial) or a dask scheduler address."""
    if scheduler_address:
        return DaskExecutor(scheduler_address)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f'workers: must be an integer >= 0, got {workers!r}')
    if workers == 1 or (workers == 0 and (os.cpu_count() or 1) == 1):
        return SerialExecutor()
    return ProcessExecutor(workers, scenario=scenario, start_method=start_method)
