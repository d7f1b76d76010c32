"""Map a function over independent jobs: in this process, in local processes, or on Ray.

:func:`run_jobs` is the one place where the harness (and anything else that runs many
independent seeded jobs) chooses how to execute them.  Every backend returns the results in job
order, so a parallel run produces the same list as a serial one whenever each job is seeded by
its own arguments.

* ``backend="local", workers=1``: a plain loop in this process (nothing is pickled).
* ``backend="local", workers=N``: ``N`` worker processes of the standard library's
  :class:`concurrent.futures.ProcessPoolExecutor`, started with the ``spawn`` method (a forked
  child would inherit the threads of torch or of the physics engine in whatever state they were).
* ``backend="ray"``: one Ray task per job (one CPU each) on the cluster at ``address``, or on a
  local Ray started for the call when there is none; needs the ``distributed`` extra.  A Ray
  that is already initialized in this process is used as it is.  A job whose worker process
  dies (killed, out of memory, its node lost) is run again, up to :data:`RAY_TASK_RETRIES`
  times: a job is seeded by its arguments, so the retry gives the result the lost attempt would
  have given, and the run loses no job.

``fn`` must be a top-level function and the jobs plain picklable values (tuples of names,
numbers, classes or picklable objects) for the two parallel backends.

Worker processes start with one BLAS thread (:func:`single_threaded_children`), as Ray's tasks
of one CPU do: every matrix of an episode has a few rows, so threads cannot speed it up, while
two workers each running OpenBLAS's default pool on 2 cores oversubscribe them.

Local worker processes leave interruption to their parent: they ignore SIGINT (a Ctrl-C at a
terminal reaches the whole process group; the parent alone decides what to keep), die with the
parent on Linux even when it is killed, and are terminated by the parent when a run stops on
an exception or an interruption, so no worker outlives the run.  ``on_result`` sees every job's
result in the parent as soon as it finishes, which is what lets a caller keep the finished
jobs of a run that is interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from ..optional import require_ray
from ..records import UserError

BACKENDS = ("local", "ray")
START_METHOD = "spawn"
"""Start method of the local worker processes (see the module docstring for why not fork)."""
RAY_TASK_CPUS = 1
"""CPUs Ray reserves for one job: episodes and training runs are single-threaded Python loops."""
RAY_TASK_RETRIES = 3
"""Times Ray runs a job again whose worker process died (Ray's ``max_retries``, stated here
rather than left to Ray's default).  A job's own exception is never retried: it would raise
again."""

PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal a process receives when the thread that started it ends
(``<linux/prctl.h>``)."""

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that set the thread count of numpy's BLAS (OpenBLAS, or MKL) and of
OpenMP, read when a process loads numpy."""

J = TypeVar("J")
R = TypeVar("R")


def check_execution(workers: int, backend: str, address: str | None) -> None:
    """Raise :class:`~kinexplore.cli.common.UserError` for options that do not fit."""
    if backend not in BACKENDS:
        raise UserError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UserError(f"workers must be a positive whole number, got {workers!r}")
    if backend == "ray" and workers != 1:
        raise UserError("workers is for the local backend; on Ray every job is a task and the "
                       "cluster's CPUs set how many run at once")
    if address is not None and backend != "ray":
        raise UserError("an address is only for --backend ray")


def add_execution_arguments(parser: argparse.ArgumentParser, what: str,
                            every_cpu: bool = False) -> None:
    """Add ``--workers``, ``--backend`` and ``--address`` to a command's ``parser`` (``what``
    names its jobs in the help); check them with :func:`check_execution`.  ``every_cpu``:
    ``--workers`` is None unless given, for the command to choose (the help says: one per CPU
    for a run of many jobs)."""
    default = (f"one per CPU, here {cpu_count()}, for many {what}, else 1" if every_cpu
               else "1: in this process")
    parser.add_argument("--workers", type=int, default=None if every_cpu else 1, metavar="N",
                        help=f"run the {what} in N local processes (default {default}); "
                        "the results are a serial run's, in the same order")
    parser.add_argument("--backend", default="local", choices=BACKENDS,
                        help="local (default) or ray: one Ray task per job on a Ray cluster "
                        "(needs the distributed extra)")
    parser.add_argument("--address", metavar="ADDR",
                        help="the Ray cluster of --backend ray (default: a local Ray started "
                        "for the command)")


def cpu_count() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


def run_jobs(fn: Callable[[J], R], jobs: Sequence[J], *, workers: int = 1,
             backend: str = "local", address: str | None = None, progress: bool = True,
             desc: str = "jobs", describe: Callable[[J], str] | None = None,
             on_result: Callable[[R], None] | None = None) -> list[R]:
    """``[fn(job) for job in jobs]``, executed as ``workers`` and ``backend`` say.

    ``progress`` shows a tqdm bar over finished jobs on stderr when stderr is a terminal (a log
    file gets no carriage-return updates); ``desc`` is its label and ``describe(job)``, if
    given, names the job last started in a serial run or last finished in a parallel one.
    ``on_result(result)`` is called in this process as each job finishes (in finishing order).
    The first job that raises stops the run and its exception propagates; so does an
    interruption (``KeyboardInterrupt``), after the worker processes are stopped.
    """
    check_execution(workers, backend, address)
    jobs = list(jobs)
    from tqdm import tqdm

    # disable=None: tqdm shows the bar only when its stream (stderr) is a terminal
    with tqdm(total=len(jobs), desc=desc, unit="job", disable=None if progress else True,
              leave=False) as bar:
        def advance(job: J, result: R) -> None:
            if on_result is not None:
                on_result(result)
            if describe is not None:
                bar.set_postfix_str(describe(job))
            bar.update()

        if backend == "ray":
            return _ray(fn, jobs, address, advance)
        if workers == 1 or len(jobs) <= 1:
            results = []
            for job in jobs:
                if describe is not None:
                    bar.set_postfix_str(describe(job))
                results.append(fn(job))
                if on_result is not None:
                    on_result(results[-1])
                bar.update()
            return results
        return _processes(fn, jobs, min(workers, len(jobs)), advance)


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Child processes started inside this block load numpy with one BLAS thread (each of
    :data:`BLAS_THREAD_VARIABLES` not set by the user is set to 1 for the block; this process
    keeps the BLAS it has).  Without it, on 2 cores, PPO on two SubprocVecEnv workers trained
    slower than on one env (``bench_train_fps.py``)."""
    added = [name for name in BLAS_THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def ignore_interrupts() -> None:
    """A worker process's SIGINT is ignored: its parent decides what an interruption keeps."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_start(parent: int) -> None:
    """What a local worker process does first: ignore SIGINT (its parent handles interruption)
    and, on Linux, ask the kernel for SIGKILL when its parent ends, so that a parent killed
    outright leaves no worker behind (``parent``: the parent's process id, to catch a parent
    that ended before the request)."""
    ignore_interrupts()
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent:
            os._exit(1)


def stop_workers(pool: Any) -> None:
    """Terminate the worker processes of the ProcessPoolExecutor ``pool`` at once (their
    running jobs are abandoned)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14 and later
    if terminate is not None:
        terminate()
        return
    # before 3.14 the pool's processes are only in its private ``_processes`` (pid: Process)
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError):  # one that has ended already
            process.terminate()


def _processes(fn: Callable[[J], R], jobs: list[J], workers: int,
               advance: Callable[[J, R], None]) -> list[R]:
    import multiprocessing  # here, not at the top: the command line starts without them
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    context = multiprocessing.get_context(START_METHOD)
    results: list[Any] = [None] * len(jobs)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=worker_start, initargs=(os.getpid(),))
    try:
        with single_threaded_children():  # the workers start as the jobs are submitted
            index = {pool.submit(fn, job): k for k, job in enumerate(jobs)}
        pending = set(index)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                k = index[future]
                results[k] = future.result()
                advance(jobs[k], results[k])
    except BaseException:
        stop_workers(pool)  # an error or an interruption: nothing more is wanted of them
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results


def _ray(fn: Callable[[J], R], jobs: list[J], address: str | None,
         advance: Callable[[J, R], None]) -> list[R]:
    ray = require_ray()
    started = not ray.is_initialized()
    # Ray prints its cluster's errors (such as a lost worker) on stdout, where a command's
    # results go: for the run they go to stderr, with the progress bar
    with contextlib.redirect_stdout(sys.stderr):
        if started:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        try:
            return _ray_jobs(ray, fn, jobs, advance)
        finally:
            if started:
                ray.shutdown()


def _ray_jobs(ray: Any, fn: Callable[[J], R], jobs: list[J],
              advance: Callable[[J, R], None]) -> list[R]:
    task = ray.remote(num_cpus=RAY_TASK_CPUS, max_retries=RAY_TASK_RETRIES,
                      retry_exceptions=False)(_apply)
    fn_ref = ray.put(fn)  # shipped once, not with every job
    refs = [task.remote(fn_ref, job) for job in jobs]
    index = {ref: k for k, ref in enumerate(refs)}
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                result = ray.get(ref)  # raise the job's own error as soon as it fails
                advance(jobs[index[ref]], result)
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
    return ray.get(refs)


def _apply(fn: Callable[[J], R], job: J) -> R:
    """One Ray task (Ray wraps Python functions only; ``fn`` may be any picklable callable)."""
    return fn(job)
