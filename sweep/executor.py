"""Running the sweep's time-domain runs: in-process, a local process pool, or Dask.

Every run is the task :func:`measure_run` (one simulation, its spectra at the kept bins),
whose result is a small JSON-ready dict, so results travel cheaply and go straight into
the checkpoint. A failed task is retried once; a second failure is yielded as a failure
record (never dropped).

JIT compilation is paid once per worker, not per task: kernels are ``cache=True``, the
parent warms the rig up before a fork-based pool starts (children inherit the compiled
code), and on Dask :func:`_warm_up` runs once on every worker before tasks are submitted.
The local pool is started once per command and reused by its later sweeps; a sweep whose
estimated cost is below the pool's start-up runs in this process (:func:`execute`).
"""

from __future__ import annotations

import atexit
import concurrent.futures as cf
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from .errors import InputError
from .injection import RunSpec, spectra_at, tone_phasors
from .rig import Rig, check_run

EXECUTORS = ("local", "dask")
#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT_S = 10


def measure_run(rig: Rig, spec: RunSpec) -> dict:
    """Simulate one run and return its spectra at ``spec.bins_hz``.

    Returns
    -------
    dict
        ``{"index", "status": "ok", "bins_hz": [str], "v": [[re, im]], "i": [[re, im]],
        "wall_s", "cpu_s"}`` (spectra in V and A, two-sided, referred to t = 0; wall and
        CPU time of the task, s); with ``spec.windows``, ``"windows": [{"shift", "v",
        "i"}]``, the same bins over each earlier window (:mod:`sweep.uncertainty`).
    """
    start = time.perf_counter()
    cpu = time.process_time()
    tones_hz = [float(f) for f in spec.tones_hz]
    phasors = list(tone_phasors(spec, rig.v_base_v))
    # the record starts at the earliest analysis window; recording earlier does not change
    # the simulation (the runners only drop the samples before t_record, and the shifts are
    # whole recorded samples, so the decimation grid is the same)
    res = rig.run(spec.t_end_s, dt=spec.dt_s, tones_hz=tones_hz, tone_phasors=phasors,
                  t_record=spec.t_record_s, decimate=spec.decimate)
    t, v, i = check_run(res, spec.n_window)
    vs = spectra_at(t, v, spec.bins_hz, spec.settle_s, spec.window_s, spec.sample_s)
    is_ = spectra_at(t, i, spec.bins_hz, spec.settle_s, spec.window_s, spec.sample_s)
    rec = {
        "index": spec.index,
        "status": "ok",
        "bins_hz": [str(f) for f in spec.bins_hz],
        "v": _pairs(vs),
        "i": _pairs(is_),
    }
    if spec.windows:
        rec["windows"] = []
        for shift in spec.windows:
            t0 = spec.settle_s - shift * spec.sample_s
            rec["windows"].append({
                "shift": int(shift),
                "v": _pairs(spectra_at(t, v, spec.bins_hz, t0, spec.window_s, spec.sample_s)),
                "i": _pairs(spectra_at(t, i, spec.bins_hz, t0, spec.window_s, spec.sample_s))})
    rec["wall_s"] = time.perf_counter() - start
    rec["cpu_s"] = time.process_time() - cpu
    return rec


def _pairs(z) -> list[list[float]]:
    """Complex values as JSON-ready ``[re, im]`` pairs."""
    return [[float(x.real), float(x.imag)] for x in z]


def _failure(spec: RunSpec, errors: list[str]) -> dict:
    return {"index": spec.index, "status": "failed", "errors": errors}


def describe_failure(exc: BaseException) -> str:
    """One line for a failed task: the exception and where it was raised (``study`` and the
    sweep report a lost operating point or run with it)."""
    last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    where = f" at {last[0].filename}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


# -- the local pool ----------------------------------------------------------------------
#: Wall time a forked pool adds before its first result, s: measured 0.1 s for 2 workers on
#: the project's 2-core machine (4 runs of 0.1 simulated s: 0.003 s in-process, 0.10-0.11 s
#: in a fresh pool of 2). A sweep runs in this process when its estimated CPU time ``W`` is
#: below ``POOL_START_S * n / (n - 1)`` (then ``W`` < ``POOL_START_S + W / n``). The
#: paper-sim seed plan (16 runs, estimated 0.39 CPU s, 0.31 s measured) sits at the
#: crossover: ``apsam sweep`` in-process and in a pool of 2 measured 2.32 and 2.29 s wall
#: (medians of 7, load average 4.5-5.9), the pool 0.08 CPU s dearer; it goes to the pool.
POOL_START_S = 0.1

_POOL: cf.ProcessPoolExecutor | None = None
_POOL_WORKERS = 0


def _pool_task(rig: Rig, spec: RunSpec) -> dict:
    return measure_run(rig, spec)


def _warm_up(rig: Rig) -> bool:
    rig.warm_up()
    return True


def _worker_init(parent_pid: int) -> None:
    """Pool worker initializer. SIGINT is the parent's to handle: a Ctrl-C reaches the whole
    process group, and a worker that raised KeyboardInterrupt mid-queue printed its own
    traceback and could die holding the pool's queue locks (the parent then hung in its
    join). The parent blocks SIGINT across the fork (:func:`local_pool`), so the child
    starts with it blocked and unblocks it only once it is ignored. On Linux the worker is
    also killed when the parent dies, however it dies (a worker ignoring SIGINT would
    otherwise outlive a parent killed before it could kill its pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int) -> None:
    """``prctl(PR_SET_PDEATHSIG, SIGKILL)`` where there is one (Linux); then, if the parent
    is already gone (it died before the call), exit at once."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1  # <linux/prctl.h>
        libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the parent's abandon_pool must do
        return
    if os.getppid() != parent_pid:
        os._exit(1)


def local_pool(workers: int) -> cf.ProcessPoolExecutor:
    """The process pool of this command, started once and reused by every later sweep with
    the same number of workers (``reproduce`` and ``study`` run many sweeps). The rig
    travels with each task (a few kB pickled); forked workers inherit the kernels the
    parent has loaded. Workers ignore SIGINT (:func:`_worker_init`); an interrupted
    parent kills them (:func:`abandon_pool`)."""
    global _POOL, _POOL_WORKERS
    if _POOL is not None and (_POOL_WORKERS != workers or getattr(_POOL, "_broken", False)):
        _close_pool()
    if _POOL is None:
        methods = multiprocessing.get_all_start_methods()
        # fork: children inherit the parent's compiled kernels and imported modules
        ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        # known before any worker exists, so that an interrupt at any moment finds it
        _POOL = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                       initializer=_worker_init, initargs=(os.getpid(),))
        _POOL_WORKERS = workers
        # a fork-based pool forks all its workers on the first submit: do it now, with
        # SIGINT blocked so that no child can receive one before its initializer ran, and
        # any Ctrl-C meanwhile held until every worker is registered (:func:`_held_sigint`)
        with _held_sigint():
            _POOL.submit(int)
    return _POOL


@contextmanager
def _held_sigint():
    """SIGINT blocked in this thread and its Python handler held until the block's end,
    then run once if a Ctrl-C came meanwhile.

    Blocking the signal alone is not enough: a mask is per thread, so a Ctrl-C sent to the
    process group reaches another thread of this process (OpenBLAS's, numba's), whose C
    handler trips Python's flag, and the main thread raised KeyboardInterrupt at its next
    bytecode, inside the executor's loop that forks the workers: a worker forked but not
    yet entered in the pool's table was never killed or reaped, died with its parent (its
    PDEATHSIG) and was left a zombie (CI: once in 20 interrupts of ``apsam study``)."""

    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is None):
        # handlers run in the main thread only; None: a handler not set from Python, which
        # could not be put back
        yield
        return
    came = []
    before = signal.signal(signal.SIGINT, lambda signum, frame: came.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # one pending runs `came` now
        signal.signal(signal.SIGINT, before)
    if came:
        if callable(before):
            before(signal.SIGINT, None)  # the command's own Ctrl-C handling, now
        elif before == signal.SIG_DFL:
            signal.raise_signal(signal.SIGINT)


def _close_pool() -> None:
    """Shut the pool down gracefully (its workers idle): the end of a command."""
    global _POOL
    if _POOL is not None:
        _POOL.shutdown(wait=True, cancel_futures=True)
        _POOL = None


def abandon_pool() -> None:
    """Kill the pool's workers and drop the pool without waiting for their runs: after an
    interrupt (or a consumer that stopped early) the runs are not wanted, and a graceful
    join would wait for the runs in progress. The killed workers are reaped here (at most
    about a second), so none is left behind, not even as a zombie; a second call (a second
    Ctrl-C arriving meanwhile) reaps the ones the first had not reached."""
    global _POOL
    pool, _POOL = _POOL, None
    if pool is not None:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        _KILLED.extend(procs)
        for proc in procs:
            try:
                proc.kill()  # SIGKILL: the workers ignore SIGINT, their runs are disposable
            except (OSError, AttributeError):
                pass
        pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + 1.0
    while _KILLED:
        _KILLED[0].join(timeout=max(0.0, deadline - time.monotonic()))
        if _KILLED[0].exitcode is None and not _reaped(_KILLED[0].pid):
            if time.monotonic() >= deadline:
                break  # not dead within the second: leave it to init
            time.sleep(0.001)
            continue
        _KILLED.pop(0)


def _reaped(pid: int) -> bool:
    """Whether the child ``pid`` is gone: reaped now, or already by another thread. The
    pool's own management thread joins the workers it sees die, so a join here can find
    the worker reaped and report no exit code; taking that for "not dead yet" stopped the
    reaping of the other workers, which the process's exit then left as zombies (measured
    under load: once in 20 interrupts)."""
    try:
        return os.waitpid(pid, os.WNOHANG)[0] == pid
    except ChildProcessError:
        return True


#: Workers killed by :func:`abandon_pool` and not reaped yet.
_KILLED: list = []


atexit.register(_close_pool)

def estimate_cpu_s(rig: Rig, specs: list[RunSpec]) -> float:
    """Estimated CPU time of ``specs``, s, from the rig's measured cost of a step
    (``rig.step_cpu_s``, ``rig.tone_cpu_s``)."""
    return sum(s.t_end_s / s.dt_s * (rig.step_cpu_s + rig.tone_cpu_s * (len(s.tone_k) - 1))
               for s in specs)


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _run_serial(rig: Rig, specs: list[RunSpec]) -> Iterator[dict]:
    for spec in specs:
        errors = []
        for _ in range(2):
            try:
                yield measure_run(rig, spec)
                break
            except Exception as exc:  # a failed run is retried once, then reported
                errors.append(describe_failure(exc))
        else:
            yield _failure(spec, errors)


def drain(submit, futures: dict, max_attempts: int = 2) -> Iterator[dict]:
    """Yield results of ``futures`` (future -> (spec, errors)) as they complete, resubmitting
    a failed task until it has been tried ``max_attempts`` times (``submit(spec)`` returns
    the new future; a sweep's runs and a study's operating points both go through here)."""
    while futures:
        done, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
        for fut in done:
            spec, errors = futures.pop(fut)
            exc = fut.exception()
            if exc is None:
                yield fut.result()
                continue
            errors = [*errors, describe_failure(exc)]
            if len(errors) < max_attempts:
                futures[submit(spec)] = (spec, errors)
            else:
                yield _failure(spec, errors)


def _run_pool(rig: Rig, specs: list[RunSpec], workers: int) -> Iterator[dict]:
    pool = local_pool(workers)
    done = False
    try:
        futures = {pool.submit(_pool_task, rig, s): (s, []) for s in specs}
        yield from drain(lambda s: pool.submit(_pool_task, rig, s), futures)
        done = True
    finally:
        if not done:
            # on an interrupt (or a consumer that stops early) the runs in progress and the
            # queued ones are not wanted: kill the workers rather than wait for them
            abandon_pool()


@contextmanager
def dask_client(scheduler):
    """Context manager yielding a Dask client for ``scheduler``.

    Parameters
    ----------
    scheduler : str or distributed.Client
        Scheduler address (``tcp://host:port``), connected to for the ``with`` block and
        closed after it (waiting at most :data:`CONNECT_TIMEOUT_S` s), or a connected
        client, yielded as it is and left open.

    Raises
    ------
    InputError
        Without the ``distributed`` package, without an address, or when the scheduler
        cannot be reached.
    """
    try:
        import distributed
    except ImportError:
        raise InputError("--executor dask needs the 'distributed' package "
                         "(pip install 'apsam[dask]')") from None
    own = not isinstance(scheduler, distributed.Client)
    if own and not scheduler:
        raise InputError("--executor dask needs --scheduler ADDRESS")
    try:
        client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        yield client
    except BaseException:
        # interrupted (or failed): give the cluster back without waiting on it
        if own:
            _close_quickly(client)
        raise
    if own:
        client.close()


def _close_quickly(client) -> None:
    """Close ``client`` within about a second (an interrupt must not wait on the cluster)."""
    try:
        client.close(timeout=1)
    except Exception:  # the cluster is being abandoned; nothing to report
        pass


def cancel_quietly(client, futures) -> None:
    """Cancel ``futures`` on the cluster (queued tasks are dropped; a task already running
    finishes on its worker and its result is discarded)."""
    try:
        client.cancel(list(futures), force=True)
    except Exception:  # best effort while abandoning the cluster
        pass


def _run_dask(rig: Rig, specs: list[RunSpec], scheduler) -> Iterator[dict]:
    with dask_client(scheduler) as client:
        import distributed

        rig_f = client.scatter(rig, broadcast=True)
        client.run(_warm_up, rig)
        futures = {}
        for s in specs:
            futures[client.submit(measure_run, rig_f, s, pure=False)] = (s, [])
        pending = dict(futures)
        ac = distributed.as_completed(list(pending))
        try:
            yield from _collect_dask(client, rig_f, ac, pending)
        except BaseException:  # interrupted: no task of ours left queued on the cluster
            cancel_quietly(client, pending)
            raise


def _collect_dask(client, rig_f, ac, pending: dict) -> Iterator[dict]:
    """Yield the records of the Dask futures in ``pending`` as ``ac`` completes them,
    resubmitting a failed task once."""
    for fut in ac:
        spec, errors = pending.pop(fut)
        if fut.status == "finished":
            yield fut.result()
            continue
        try:
            fut.result()
        except Exception as exc:  # retried once, then reported
            errors = [*errors, describe_failure(exc)]
        if len(errors) < 2:
            new = client.submit(measure_run, rig_f, spec, pure=False)
            pending[new] = (spec, errors)
            ac.add(new)
        else:
            yield _failure(spec, errors)


def execute(rig: Rig, specs: Iterable[RunSpec], *, workers: int | None = None,
            executor: str = "local", scheduler=None, in_process: bool | None = None,
            info: dict | None = None) -> Iterator[dict]:
    """Run ``specs`` and yield each run's record as it completes (in completion order).

    Parameters
    ----------
    rig : Rig
    specs : iterable of RunSpec
    workers : int, optional
        Local processes (default: all cores); 1 runs in this process.
    executor : {"local", "dask"}
    scheduler : str or distributed.Client, optional
        Dask scheduler address (``tcp://host:port``) or a connected client.
    in_process : bool, optional
        Local executor: True runs in this process, False in a pool of ``workers``; None
        (default) chooses by the estimated cost (:data:`POOL_START_S`): small sweeps are
        faster here than in a pool.
    info : dict, optional
        Filled with how the runs were executed (``mode``, ``workers``,
        ``estimated_cpu_s``).
    """
    specs = list(specs)
    info = {} if info is None else info
    if executor not in EXECUTORS:
        raise InputError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "dask":
        info.update(mode="dask")
        yield from _run_dask(rig, specs, scheduler)
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise InputError(f"--workers must be >= 1, got {n}")
    n = min(n, max(1, len(specs)))
    # the parent warms up before a fork, so children inherit the loaded kernels
    rig.warm_up()
    est = estimate_cpu_s(rig, specs)
    if in_process is None:
        in_process = n == 1 or est <= POOL_START_S * n / (n - 1)
    info.update(mode="in-process" if in_process else "pool", workers=1 if in_process else n,
                estimated_cpu_s=est)
    if in_process:
        yield from _run_serial(rig, specs)
    else:
        yield from _run_pool(rig, specs, n)
