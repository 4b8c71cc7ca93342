"""Running the sweep's time-domain runs: in-process, a local process pool, or Dask.

Every run is the task :func:`measure_run` (one simulation, its spectra at the kept bins),
whose result is a small JSON-ready dict, so results travel cheaply and go straight into
the checkpoint. A failed task is retried once; a second failure is yielded as a failure
record (never dropped).

JIT compilation is paid once per worker, not per task: kernels are ``cache=True``, the
parent warms the rig up before a fork-based pool starts (children inherit the compiled
code), every local worker runs :meth:`Rig.warm_up` in its initializer, and on Dask
:func:`_warm_up` runs once on every worker before tasks are submitted.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import time
import traceback
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from apsam.errors import InputError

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
        "wall_s"}`` (spectra in V and A, two-sided, referred to t = 0).
    """
    start = time.perf_counter()
    res = rig.run(spec.t_end_s, dt=spec.dt_s, tones_hz=[float(f) for f in spec.tones_hz],
                  tone_phasors=list(tone_phasors(spec, rig.v_base_v)),
                  t_record=spec.settle_s, decimate=spec.decimate)
    t, v, i = check_run(res, spec.n_window)
    vs = spectra_at(t, v, spec.bins_hz, spec.settle_s, spec.window_s, spec.sample_s)
    is_ = spectra_at(t, i, spec.bins_hz, spec.settle_s, spec.window_s, spec.sample_s)
    return {
        "index": spec.index,
        "status": "ok",
        "bins_hz": [str(f) for f in spec.bins_hz],
        "v": [[float(z.real), float(z.imag)] for z in vs],
        "i": [[float(z.real), float(z.imag)] for z in is_],
        "wall_s": time.perf_counter() - start,
    }


def _failure(spec: RunSpec, errors: list[str]) -> dict:
    return {"index": spec.index, "status": "failed", "errors": errors}


def _describe(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    where = f" at {last[0].filename}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


# -- worker-side state of the local pool -------------------------------------------------
_WORKER_RIG: Rig | None = None


def _init_worker(rig: Rig) -> None:
    global _WORKER_RIG
    _WORKER_RIG = rig
    rig.warm_up()


def _pool_task(spec: RunSpec) -> dict:
    return measure_run(_WORKER_RIG, spec)


def _warm_up(rig: Rig) -> bool:
    rig.warm_up()
    return True


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _run_serial(rig: Rig, specs: list[RunSpec]) -> Iterator[dict]:
    rig.warm_up()
    for spec in specs:
        errors = []
        for _ in range(2):
            try:
                yield measure_run(rig, spec)
                break
            except Exception as exc:  # a failed run is retried once, then reported
                errors.append(_describe(exc))
        else:
            yield _failure(spec, errors)


def _drain(submit, futures: dict, max_attempts: int = 2) -> Iterator[dict]:
    """Yield results of ``futures`` (future -> (spec, errors)) as they complete, resubmitting
    a failed task until it has been tried ``max_attempts`` times."""
    while futures:
        done, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
        for fut in done:
            spec, errors = futures.pop(fut)
            exc = fut.exception()
            if exc is None:
                yield fut.result()
                continue
            errors = [*errors, _describe(exc)]
            if len(errors) < max_attempts:
                futures[submit(spec)] = (spec, errors)
            else:
                yield _failure(spec, errors)


def _run_pool(rig: Rig, specs: list[RunSpec], workers: int) -> Iterator[dict]:
    methods = multiprocessing.get_all_start_methods()
    # fork: children inherit the parent's compiled kernels and imported modules
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    rig.warm_up()
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                  initializer=_init_worker, initargs=(rig,))
    try:
        futures = {pool.submit(_pool_task, s): (s, []) for s in specs}
        yield from _drain(lambda s: pool.submit(_pool_task, s), futures)
    finally:
        # on an interrupt (or a consumer that stops early) drop the queued runs
        pool.shutdown(wait=True, cancel_futures=True)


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
    finally:
        if own:
            client.close()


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
        for fut in ac:
            spec, errors = pending.pop(fut)
            if fut.status == "finished":
                yield fut.result()
                continue
            try:
                fut.result()
            except Exception as exc:  # retried once, then reported
                errors = [*errors, _describe(exc)]
            if len(errors) < 2:
                new = client.submit(measure_run, rig_f, spec, pure=False)
                pending[new] = (spec, errors)
                ac.add(new)
            else:
                yield _failure(spec, errors)


def execute(rig: Rig, specs: Iterable[RunSpec], *, workers: int | None = None,
            executor: str = "local", scheduler=None) -> Iterator[dict]:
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
    """
    specs = list(specs)
    if executor not in EXECUTORS:
        raise InputError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "dask":
        yield from _run_dask(rig, specs, scheduler)
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise InputError(f"--workers must be >= 1, got {n}")
    n = min(n, max(1, len(specs)))
    if n == 1:
        yield from _run_serial(rig, specs)
    else:
        yield from _run_pool(rig, specs, n)
