"""Where independent jobs run: in this process, in a local process pool, or on Ray.

One narrow interface, :meth:`Backend.imap_unordered`, maps a picklable module-level function
over a list of argument tuples and yields ``(index, result)`` as each job finishes; the
leaderboard and the reference cache run their jobs through it and never see which backend it
is. :func:`make_backend` builds one by name:

- ``serial``: one job after the other in this process (debugging, one worker).
- ``process``: a ``spawn`` process pool on this machine (the default). Its workers run one
  numba and one torch thread each with passive OpenMP waits (the pool parallelises over jobs),
  and exit as soon as the process that started them is gone.
- ``ray``: one Ray task per job (``num_cpus=1``, the same thread settings), on a Ray instance
  started here (``address=None``: local, embedded, ``num_cpus=workers``, no dashboard, its
  workers at this process's priority rather than Ray's default niceness +15) or on a
  running cluster (``address="auto"`` or ``"ray://host:10001"``). A task whose worker dies
  (killed, out of memory, node lost) is retried (``max_retries``); an exception raised by the
  job itself is not. Ray is imported only here, when this backend is asked for: it is the
  optional extra ``[distributed]``.

Failure contract, the same for all three: an exception of a job is raised by
:meth:`~Backend.imap_unordered` in the caller (the remaining jobs are cancelled), and so is an
interrupt (``KeyboardInterrupt``: queued jobs dropped, running ones stopped). The caller writes
its outputs only after the iterator is exhausted, so nothing is half-written.
"""

from __future__ import annotations

import abc
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from types import TracebackType
from typing import Any, ClassVar

from alkyl_gym.util import pin_threads

#: The backends :func:`make_backend` knows, the default first.
BACKENDS = ("process", "ray", "serial")
#: How to get Ray, for the error raised when it is missing.
RAY_INSTALL_HINT = "pip install -e '.[distributed]'"
#: How often a process-pool worker checks that the process that started it is alive [s].
WATCHDOG_PERIOD = 0.5
#: How long the Ray backend blocks in ``ray.wait`` before Python may handle a signal [s].
RAY_POLL_S = 0.2
#: Retries of a Ray task whose worker process died (not of one that raised).
RAY_MAX_RETRIES = 3

Job = Sequence[Any]


class Backend(abc.ABC):
    """Runs independent jobs; use as a context manager (Ray is shut down on exit if started here).

    Attributes:
        name: the backend's name in :data:`BACKENDS`.
        workers: how many jobs run at once (for ``ray`` on a cluster: what the cluster gives).
    """

    name: ClassVar[str]

    def __init__(self, workers: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"`workers` must be a positive integer, got {workers!r}")
        self.workers = workers

    @abc.abstractmethod
    def imap_unordered(
        self, fn: Callable[..., Any], jobs: Sequence[Job]
    ) -> Iterator[tuple[int, Any]]:
        """``(i, fn(*jobs[i]))`` for every job, in the order they finish.

        ``fn`` must be importable by name (a module-level function) for the ``process``
        backend; its arguments and results must pickle.

        Raises:
            Exception: the first exception a job raised (the other jobs cancelled).
            KeyboardInterrupt: the caller was interrupted (running jobs stopped).
        """

    def map(self, fn: Callable[..., Any], jobs: Sequence[Job]) -> list[Any]:
        """``[fn(*job) for job in jobs]`` in the jobs' order, run on this backend."""
        out: dict[int, Any] = dict(self.imap_unordered(fn, jobs))
        return [out[i] for i in range(len(jobs))]

    def close(self) -> None:
        """Release what the backend holds (Ray: shut down the instance it started)."""
        return None  # the local backends hold nothing between calls

    def __enter__(self) -> Backend:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# ------------------------------------------------------------------------------ serial


class SerialBackend(Backend):
    """Every job in this process, one after the other."""

    name = "serial"

    def imap_unordered(
        self, fn: Callable[..., Any], jobs: Sequence[Job]
    ) -> Iterator[tuple[int, Any]]:
        for i, job in enumerate(jobs):
            yield i, fn(*job)


# ------------------------------------------------------------------------------ process pool


def _exit_with_parent(parent: int) -> None:
    """Exit this process as soon as ``parent`` is gone (its children are re-parented then).

    A killed ``evaluate.py`` (SIGKILL, or ``timeout``'s SIGTERM) runs no cleanup, and its
    workers would go on running their jobs for minutes, blocked on a pipe nobody reads.
    Polling ``getppid`` covers every way the parent dies, on every POSIX system.
    """
    while os.getppid() == parent:
        time.sleep(WATCHDOG_PERIOD)
    os._exit(1)


def worker_init(parent: int | None = None) -> None:
    """Set up a worker process: one numba and one torch thread, passive OpenMP waits, and
    (given the ``parent``'s pid) a watchdog that exits when the parent is gone."""
    if parent is not None:
        threading.Thread(
            target=_exit_with_parent, args=(parent,), name="parent-watchdog", daemon=True
        ).start()
    # the pool parallelises over jobs: one thread each keeps two workers on two cores
    pin_threads(1, 1)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs of ``pool`` and terminate its workers."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if callable(terminate):
        terminate()
        return
    # before Python 3.14 only the private table knows them (and shutdown() clears it)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()


class ProcessBackend(Backend):
    """A ``spawn`` process pool of ``workers`` processes, started for each call (one job or
    one worker: in this process, as :class:`SerialBackend`)."""

    name = "process"

    def imap_unordered(
        self, fn: Callable[..., Any], jobs: Sequence[Job]
    ) -> Iterator[tuple[int, Any]]:
        if self.workers == 1 or len(jobs) <= 1:
            yield from SerialBackend().imap_unordered(fn, jobs)
            return
        import multiprocessing as mp

        # spawn: numba's thread pool and torch are not fork-safe; kernels are cached on disk
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(jobs)),
            mp_context=mp.get_context("spawn"),
            initializer=worker_init,
            initargs=(os.getpid(),),
        )
        try:
            futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            # an error, an interrupt, or the consumer stopped early: drop the queued jobs and
            # stop the running ones now rather than wait minutes for them
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------------------ Ray


def import_ray() -> Any:
    """``ray``, or an ``ImportError`` that says how to install it."""
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            f"the ray backend needs Ray, which is not installed: {RAY_INSTALL_HINT}",
            name="ray",
        ) from err
    return ray


_ray_worker_ready = False


def _ray_call(fn: Callable[..., Any], args: Sequence[Any]) -> Any:
    """A job in a Ray worker process, set up like a pool worker on its first job."""
    global _ray_worker_ready
    if not _ray_worker_ready:
        worker_init(None)  # Ray's raylet reaps its workers: no watchdog needed
        _ray_worker_ready = True
    return fn(*args)


def _code_paths() -> list[str]:
    """The folders of this process's ``sys.path`` outside the Python installation (the
    script's folder, a checkout on ``PYTHONPATH``), as absolute paths."""
    system = tuple(os.path.realpath(p) for p in {sys.prefix, sys.base_prefix, sys.exec_prefix})
    out = []
    for entry in sys.path:
        path = os.path.realpath(entry or os.getcwd())
        if os.path.isdir(path) and not path.startswith(system) and path not in out:
            out.append(path)
    return out


class RayBackend(Backend):
    """One Ray task per job.

    Args:
        workers: CPUs of a Ray instance started here (``address=None``); ignored when joining a
            cluster, where every free CPU takes a job.
        address: ``None`` starts Ray locally (embedded, shut down by :meth:`close`); anything
            else is given to ``ray.init`` to join a running cluster (``"auto"``,
            ``"ray://head:10001"``, ``"10.0.0.1:6379"``). A Ray already initialised in this
            process (by the caller) is used as it is and left running.
        object_store_memory: bytes of the object store of a local instance (``None``: Ray's
            default; the jobs' results are small).
        max_retries: how often a task is rerun when its worker process dies.
        runtime_env: Ray's ``runtime_env`` for the tasks (``{"working_dir": "."}`` ships the
            code to a cluster whose nodes do not have it installed).
    """

    name = "ray"

    def __init__(
        self,
        workers: int = 2,
        address: str | None = None,
        *,
        object_store_memory: int | None = None,
        max_retries: int = RAY_MAX_RETRIES,
        runtime_env: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(workers)
        if address is not None and (not isinstance(address, str) or not address):
            raise ValueError(f"`address` must be a non-empty string or None, got {address!r}")
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise ValueError(f"`max_retries` must be an integer >= 0, got {max_retries!r}")
        self.address = address
        self.object_store_memory = object_store_memory
        self.max_retries = max_retries
        self.runtime_env = runtime_env
        self._ray = import_ray()
        self._started = False
        self._reaper: subprocess.Popen[bytes] | None = None

    def connect(self) -> Any:
        """``ray``, initialised: a local instance started here, the cluster at ``address``, or
        the Ray this process already initialised. Called by the first job; :meth:`close` shuts
        down what this started."""
        ray = self._ray
        if ray.is_initialized():
            return ray
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,  # a job's prints are not the driver's output
            "configure_logging": False,
        }
        if self.address is None:
            kwargs["num_cpus"] = self.workers
            # Ray runs its workers at niceness +15 by default (to keep its own daemons
            # responsive); on a machine shared with other work that starves the jobs, which a
            # process pool's workers are not: the same priority as this process
            kwargs["_system_config"] = {"worker_niceness": 0}
            if self.object_store_memory is not None:
                kwargs["object_store_memory"] = int(self.object_store_memory)
        else:
            kwargs["address"] = self.address
        if self.runtime_env is not None:
            kwargs["runtime_env"] = self.runtime_env
        # a spawned pool worker gets this process's sys.path; a Ray worker only its working
        # directory: the applications (baselines/, agents/: run from the checkout, not
        # installed) are found through Ray's code search path
        kwargs["job_config"] = ray.job_config.JobConfig(code_search_path=_code_paths())
        # ray.init replaces the SIGTERM handler with sys.exit: keep the caller's (evaluate.py
        # and train.py turn SIGTERM into KeyboardInterrupt, and stop cleanly on it)
        main = threading.current_thread() is threading.main_thread()
        sigterm = signal.getsignal(signal.SIGTERM) if main else None
        try:
            ray.init(**kwargs)
        except ConnectionError as err:
            raise ConnectionError(
                f"cannot join the Ray cluster at {self.address!r}: {err} (start one with "
                "`ray start --head`, or leave the address out to run Ray locally)"
            ) from err
        finally:
            if main and sigterm is not None:
                signal.signal(signal.SIGTERM, sigterm)
        self._started = True
        if self.address is None:
            self._reaper = _start_reaper(ray)
        return ray

    def imap_unordered(
        self, fn: Callable[..., Any], jobs: Sequence[Job]
    ) -> Iterator[tuple[int, Any]]:
        if not jobs:
            return
        ray = self.connect()
        task = ray.remote(_ray_call).options(
            num_cpus=1, max_retries=self.max_retries, retry_exceptions=False
        )
        index = {task.remote(fn, tuple(job)): i for i, job in enumerate(jobs)}
        pending = list(index)
        try:
            while pending:
                # a short wait so that Ctrl-C and SIGTERM reach Python between two waits
                ready, pending = ray.wait(pending, num_returns=1, timeout=RAY_POLL_S)
                for ref in ready:
                    yield index[ref], self._get(ref)
        except BaseException:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise

    def _get(self, ref: Any) -> Any:
        ray = self._ray
        try:
            return ray.get(ref)
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as err:
            raise RuntimeError(
                f"a Ray worker died {self.max_retries + 1} times running one job: {err}"
            ) from err
        except ray.exceptions.RayTaskError as err:
            # the job's own exception, as the process pool raises it (its type and message)
            cause = getattr(err, "cause", None)
            if isinstance(cause, BaseException):
                raise cause from err
            raise

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False
        if self._reaper is not None:
            self._reaper.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self._reaper.wait(timeout=5)
            self._reaper = None


def _start_reaper(ray: Any) -> subprocess.Popen[bytes] | None:
    """Start :mod:`alkyl_gym._ray_reaper` for the local Ray just started: if this process is
    killed (SIGKILL runs no cleanup), it kills the raylet's and GCS server's processes, which
    otherwise leave ``ray::DashboardAgent`` and ``ray::RuntimeEnvAgent`` running. None where
    the node's processes cannot be found (Ray's private API moved) or /proc is missing."""
    try:
        node = ray._private.worker._global_node
        roots = [
            info.process.pid
            for kind in ("raylet", "gcs_server")
            for info in node.all_processes.get(kind, [])
        ]
    except Exception:
        return None
    if not roots or not os.path.isdir("/proc"):
        return None
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_ray_reaper.py")
    return subprocess.Popen(
        [sys.executable, "-S", script, str(os.getpid()), *map(str, roots)],
        stdin=subprocess.DEVNULL,
        # its own session: a Ctrl-C or a kill of this process group leaves it to clean up
        start_new_session=True,
    )


def make_backend(
    name: str = "process",
    workers: int = 2,
    address: str | None = None,
    **options: Any,
) -> Backend:
    """The backend called ``name`` (:data:`BACKENDS`) with ``workers`` jobs at once.

    ``address`` (Ray's cluster address) and ``options`` (:class:`RayBackend`'s keywords) are for
    ``ray`` only.

    Raises:
        ValueError: an unknown name, a bad ``workers``, or an address for a local backend.
        ImportError: ``ray`` without Ray installed (saying how to install it).
    """
    if name == "ray":
        return RayBackend(workers, address, **options)
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
    if address is not None:
        raise ValueError(f"`address` is for the ray backend, not {name!r}")
    if options:
        raise TypeError(f"make_backend() got unexpected keyword argument '{next(iter(options))}'")
    return ProcessBackend(workers) if name == "process" else SerialBackend(workers)
