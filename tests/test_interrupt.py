"""Ctrl-C is always clean: ``apsam sweep`` and ``apsam study`` interrupted at 20 random
moments each (start-up, imports, kernel loading, the pool's runs, writing the outputs) end
with status 130 within 2 s of the signal, print no traceback and leave no process behind;
a second Ctrl-C ends at once.

The signal goes to the command's whole process group, as a terminal's Ctrl-C does (so the
pool's workers receive it too). Each command runs in a session of its own, so a leftover
worker is any process still in that group after the command exited. The moments are drawn
uniformly over the length of an uninterrupted run of the same command, measured first
(seeded, so a failure can be replayed). A signal inside the interpreter's own start-up (its
``site`` module, before the first line of the package runs) is counted apart: no code of
the package can handle it. 2 s is the bound users were promised: the exit
itself takes a few tens of ms when the workers are killed rather than joined.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

#: Trials per command.
N_TRIALS = 20
#: Longest accepted time from the signal to the command's exit, s.
EXIT_BOUND_S = 2.0
#: Waiting longer than this means the command hung (killed, and the trial fails).
HANG_S = 20.0
#: Longest wait for an uninterrupted run, s.
FULL_RUN_S = 600.0


def _apsam() -> list[str]:
    """The console script next to this interpreter (what a user runs), else ``-m``."""
    script = Path(sys.executable).with_name("apsam")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-m", "apsam.app.cli"]


def _group_members(pgid: int) -> list[str]:
    """Processes still in process group ``pgid`` (``pgrep -g``)."""
    out = subprocess.run(["pgrep", "-a", "-g", str(pgid)], capture_output=True, text=True)
    return [line for line in out.stdout.splitlines() if line.strip()]


def _ctrl_c_as_in_a_shell() -> None:
    """In the child before it runs the command: SIGINT at its default, as a shell starts a
    foreground command. A test process may ignore SIGINT (pytest-xdist's workers do), and an
    ignored disposition is inherited: Python then installs no handler and the command, as
    any Unix program started so, rightly ignores Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture(autouse=True)
def _ctrl_c_raises_here():
    """This process's SIGINT at Python's default handler for the in-process tests
    (pytest-xdist's workers ignore SIGINT), restored afterwards."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def _run(cmd: list[str], cwd: Path, err: Path, delay: float | None,
         second_after: float | None = None) -> dict:
    """Run ``cmd``; after ``delay`` s send SIGINT to its group (and a second one
    ``second_after`` s later). Returns the outcome of the trial."""
    with open(err, "wb") as stderr:
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True, preexec_fn=_ctrl_c_as_in_a_shell)
        sent = None
        if delay is not None:
            time.sleep(delay)
            if proc.poll() is None:
                sent = time.monotonic()
                os.killpg(proc.pid, signal.SIGINT)
                if second_after is not None:
                    time.sleep(second_after)
                    if proc.poll() is None:
                        os.killpg(proc.pid, signal.SIGINT)
        try:
            # an uninterrupted run may take long on a loaded machine; after a signal, the
            # command has HANG_S to end before it counts as hung
            proc.wait(timeout=HANG_S if sent is not None else FULL_RUN_S)
            hung = False
        except subprocess.TimeoutExpired:
            hung = True
        t_end = time.monotonic()
        left = _group_members(proc.pid)
        if hung or left:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.read_text()
    if sent is not None and proc.returncode == 0 and "interrupted" not in text:
        # the command had done its job and was already exiting when the signal came (an
        # interrupted command says so and ends with 130): nothing was interrupted
        sent = None
    return {"rc": proc.returncode, "hung": hung, "left": left, "duration": t_end - t0,
            "exit_s": None if sent is None else t_end - sent, "stderr": text,
            "delay": delay}


def _clean(t: dict) -> bool:
    """An interrupted trial ended as it should: status 130, or death by SIGINT (-2 here; a
    shell reports both as 130: the latter when the signal comes before Python installs its
    handler or after it removed it at the very end of a finished command), in time, no
    traceback, no process left."""
    return (t["rc"] in (130, -signal.SIGINT) and not t["hung"] and not t["left"]
            and t["exit_s"] <= EXIT_BOUND_S and "Traceback" not in t["stderr"])


def _check_trials(name: str, cmd_of, tmp_path: Path, seed: int) -> None:
    """Time an uninterrupted run, then interrupt runs at random moments until
    :data:`N_TRIALS` were interrupted (the machine's load changes a run's length: a run that
    finished before its signal is not counted, and the moments are drawn below its length
    from then on)."""
    full = _run(cmd_of(tmp_path / "full"), tmp_path, tmp_path / "full.err", None)
    assert full["rc"] == 0, full["stderr"][-2000:]
    rng = np.random.default_rng(seed)
    length, trials, k = full["duration"], [], 0
    while sum(t["exit_s"] is not None for t in trials) < N_TRIALS and k < 2 * N_TRIALS:
        t = _run(cmd_of(tmp_path / f"t{k}"), tmp_path, tmp_path / f"t{k}.err",
                 float(rng.uniform(0.0, length)))
        if t["exit_s"] is None:  # finished before the signal: nothing to interrupt
            assert t["rc"] == 0, t
            length = min(length, t["duration"])
        trials.append(t)
        k += 1
    bad, before_python = [], []
    for t in trials:
        if t["exit_s"] is None:  # finished before the signal: nothing to interrupt
            continue
        if "init_import_site" in t["stderr"]:
            # the interpreter's own start-up, before any of the package's code: its site
            # module (here a .pth file of the machine's own) raised the KeyboardInterrupt
            before_python.append(t)
            continue
        if not _clean(t):
            bad.append({k: t[k] for k in ("delay", "rc", "hung", "left", "exit_s", "stderr")})
    interrupted = [t for t in trials if t["exit_s"] is not None and t not in before_python]
    times = sorted(t["exit_s"] for t in interrupted)
    print(f"{name}: full run {full['duration']:.2f} s; {len(interrupted) - len(bad)}/"
          f"{len(interrupted)} interrupted runs clean; exit after the signal "
          f"{times[0]:.3f} .. {times[-1]:.3f} s (median {np.median(times):.3f} s); "
          f"{len(before_python)} in the interpreter's site start-up, "
          f"{len(trials) - len(interrupted) - len(before_python)} finished before the signal")
    assert not bad, "\n".join(repr(b) for b in bad)
    assert len(interrupted) + len(before_python) >= N_TRIALS


def _sweep_cmd(out: Path) -> list[str]:
    # 102 single-tone runs on a pool of two workers: about 3 s, most of it the pool's runs
    # and start-up (imports, loading the cached kernels)
    return [*_apsam(), "sweep", "--scenario", "paper-sim", "--df", "40", "--no-multitone",
            "--workers", "2", "--quiet", "--out", str(out.with_suffix(".csv"))]


def _study_cmd(out: Path) -> list[str]:
    # two operating points on a pool of two workers, coarse tolerances: about 9 s
    return [*_apsam(), "study", "--scenario", "paper-sim", "--grid-param",
            "rsc.kp=0.15,0.1", "--workers", "2", "--tol-sigma", "0.5", "--tol-omega", "5",
            "--max-points", "300", "--quiet", "--out", str(out)]


def test_sweep_interrupted_at_random_moments(tmp_path):
    _check_trials("sweep", _sweep_cmd, tmp_path, seed=20261222)


def test_study_interrupted_at_random_moments(tmp_path):
    _check_trials("study", _study_cmd, tmp_path, seed=20261223)


def test_second_interrupt_ends_at_once(tmp_path):
    """A second Ctrl-C 50 ms after the first, during the pool's runs: status 130, no
    traceback, no worker left."""
    full = _run(_study_cmd(tmp_path / "full"), tmp_path, tmp_path / "full.err", None)
    length = full["duration"]
    for k in range(4):
        t = _run(_study_cmd(tmp_path / f"s{k}"), tmp_path, tmp_path / f"s{k}.err",
                 delay=0.6 * length, second_after=0.05)
        if t["exit_s"] is not None:
            break
        # finished before the signal (the machine's load changed the run's length)
        assert t["rc"] == 0, t
        length = min(length, t["duration"])
    assert t["exit_s"] is not None, "every run finished before its signal"
    assert t["rc"] == 130 and not t["hung"] and not t["left"], t
    assert "Traceback" not in t["stderr"], t["stderr"]
    assert t["exit_s"] <= EXIT_BOUND_S


@pytest.fixture
def dask_scheduler(tmp_path):
    """A Dask scheduler and two single-thread workers in processes of their own session,
    killed with their whole group afterwards."""
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "wb")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--port", str(port), "--no-dashboard"], stdout=log,
                              stderr=log, start_new_session=True)]
    import distributed

    deadline = time.monotonic() + 60
    while True:
        try:
            distributed.Client(address, timeout=2).close()
            break
        except OSError:
            assert time.monotonic() < deadline, "no Dask scheduler"
    procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                   address, "--nworkers", "2", "--nthreads", "1",
                                   "--no-dashboard"], stdout=log, stderr=log,
                                  start_new_session=True))
    try:
        yield address
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        log.close()


def _tasks_processing(address: str) -> int:
    """Tasks the scheduler still has processing on its workers."""
    import distributed

    with distributed.Client(address, timeout=10) as client:
        return sum(client.run_on_scheduler(
            lambda dask_scheduler: [len(w.processing)
                                    for w in dask_scheduler.workers.values()]))


def test_dask_sweep_interrupted_leaves_no_task(tmp_path, dask_scheduler):
    """On Dask the workers are the cluster's: an interrupted sweep ends the same way (130,
    <= 2 s, no traceback) and leaves no task of its own queued there (a task already on a
    worker finishes its one run, about 0.1 s, and is discarded): 2 s later none is
    processing."""
    def cmd(out):
        return [*_apsam(), "sweep", "--scenario", "paper-sim", "--df", "40", "--no-multitone",
                "--executor", "dask", "--scheduler", dask_scheduler, "--quiet", "--out",
                str(out.with_suffix(".csv"))]

    full = _run(cmd(tmp_path / "full"), tmp_path, tmp_path / "full.err", None)
    assert full["rc"] == 0, full["stderr"][-2000:]
    rng = np.random.default_rng(20261224)
    for k, delay in enumerate(rng.uniform(0.3 * full["duration"], full["duration"], 4)):
        t = _run(cmd(tmp_path / f"d{k}"), tmp_path, tmp_path / f"d{k}.err", float(delay))
        if t["exit_s"] is None:
            continue
        assert _clean(t), t
        time.sleep(2.0)
        assert _tasks_processing(dask_scheduler) == 0


@pytest.mark.skipif(bool(os.environ.get("PYTEST_XDIST_WORKER")),
                    reason="sends SIGINT to the test process itself: under pytest-xdist that "
                           "is the worker, whose own SIGINT handling ends it; runs with "
                           "`python3 -m pytest tests/test_interrupt.py`")
def test_interrupt_while_the_pool_starts_leaves_no_worker(monkeypatch):
    """A Ctrl-C that arrives while the pool forks its workers (SIGINT blocked, delivered
    when the fork is done) finds the pool, so the interrupt handling kills its workers."""
    import concurrent.futures as cf

    from sweep import executor

    real_submit = cf.ProcessPoolExecutor.submit

    def submit_then_ctrl_c(self, *args, **kwargs):
        future = real_submit(self, *args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)  # pending until the pool start unblocks it
        return future

    monkeypatch.setattr(cf.ProcessPoolExecutor, "submit", submit_then_ctrl_c)
    executor._close_pool()
    with pytest.raises(KeyboardInterrupt):
        executor.local_pool(2)
    pool = executor._POOL
    assert pool is not None  # known to the interrupt handling
    procs = list(pool._processes.values())
    assert len(procs) == 2
    executor.abandon_pool()
    assert executor._POOL is None
    for p in procs:  # killed: each ends (and is reaped) within moments
        p.join(timeout=5.0)
    assert all(p.exitcode is not None for p in procs)


#: A Ctrl-C reaching a thread other than the main one while the pool forks (the main thread
#: blocks SIGINT then, other threads do not), then the interrupt handling; prints the
#: children of the process still alive afterwards.
_CTRL_C_IN_ANOTHER_THREAD = """
import os, signal, threading
import multiprocessing.process as mpp
signal.signal(signal.SIGINT, signal.default_int_handler)
from sweep import executor

go, sent = threading.Event(), threading.Event()
def ctrl_c_here():  # started before the pool, so with SIGINT unblocked
    go.wait()
    signal.pthread_kill(threading.get_ident(), signal.SIGINT)  # C handler runs in this thread
    sent.set()
threading.Thread(target=ctrl_c_here, daemon=True).start()

real_start = mpp.BaseProcess.start
def start_then_ctrl_c(self):
    real_start(self)  # the worker forked, not yet in the pool's table
    if not go.is_set():
        go.set()
        sent.wait()  # Python code: the main thread's next check of the signal flag
mpp.BaseProcess.start = start_then_ctrl_c
try:
    executor.local_pool(2)
    raised = False
except KeyboardInterrupt:
    raised = True
executor.abandon_pool()
me = str(os.getpid())
left = []
for d in filter(str.isdigit, os.listdir("/proc")):
    try:
        with open(f"/proc/{d}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):  # ended meanwhile
        continue
    if fields[1] == me:
        left.append(d + ":" + fields[0])
print(raised, " ".join(left) or "-", flush=True)
os._exit(0)  # a worker left behind would keep the exit handlers' join waiting
"""


def test_ctrl_c_in_another_thread_while_the_pool_forks_leaves_no_worker():
    """The Ctrl-C that left a worker behind on CI (once in 20 interrupts of ``apsam
    study``): delivered to another thread while the pool forks, it raised in the main thread
    between a worker's fork and its entry in the pool's table, so the interrupt handling
    never killed it. Now it is held until the pool is whole: the KeyboardInterrupt still
    comes, and no child of the process is left (alive or zombie)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc")
    out = subprocess.run([sys.executable, "-c", _CTRL_C_IN_ANOTHER_THREAD],
                         capture_output=True, text=True, timeout=120,
                         preexec_fn=_ctrl_c_as_in_a_shell)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "-"], out.stdout


#: A Ctrl-C that comes while a C callback runs (Python cannot raise it there: ctypes ignores
#: it), and the work it interrupted then failing, through the console script's entry.
_CTRL_C_IN_A_C_CALLBACK = """
import ctypes, os, signal
from apsam.app.cli import dispatch

def fake_main(argv=None):
    def callback():
        os.kill(os.getpid(), signal.SIGINT)
        return sum(range(100))  # Python code: the handler runs here, inside the callback
    ctypes.CFUNCTYPE(ctypes.c_long)(callback)()
    raise RuntimeError("the interrupted work, left broken")

dispatch.main = fake_main
signal.signal(signal.SIGINT, signal.default_int_handler)
dispatch.entry()
"""


def test_ctrl_c_inside_a_c_callback_is_reported_as_the_interrupt():
    """CI, 1 interrupt of ``apsam sweep`` in 20: the Ctrl-C came while llvmlite's object-cache
    callback ran (numba compiling its runtime at start-up); ctypes printed it as an ignored
    exception's traceback and the interrupted work's failure printed another. Now: status
    130, "interrupted", no traceback."""
    out = subprocess.run([sys.executable, "-c", _CTRL_C_IN_A_C_CALLBACK], capture_output=True,
                         text=True, timeout=120, preexec_fn=_ctrl_c_as_in_a_shell)
    assert out.returncode == 130, out.stderr[-2000:]
    assert "Traceback" not in out.stderr and "Exception ignored" not in out.stderr, out.stderr
    assert out.stderr.strip().splitlines()[-1] == "apsam: interrupted", out.stderr


def test_workers_die_with_their_parent(tmp_path):
    """A parent that dies without killing its pool (here os._exit) takes its workers with it
    (Linux: the parent-death signal)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the parent-death signal is Linux's")
    code = ("import os; from sweep import executor; pool = executor.local_pool(2); "
            "pool.submit(int).result(); "
            "print(' '.join(str(p.pid) for p in pool._processes.values()), flush=True); "
            "os._exit(0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    pids = [int(p) for p in out.stdout.split()]
    assert len(pids) == 2, out.stderr
    deadline = time.monotonic() + 5.0
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.05)
        alive = [p for p in pids if _alive(p)]
    assert not alive


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (not gone, not a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_swallowed_interrupt_still_ends_the_command(tmp_path):
    """A KeyboardInterrupt that the command's code swallows (or that a C extension turns
    into another exception, which is caught as that) must not leave the command running:
    the first Ctrl-C's watchdog ends it :data:`apsam.app.cli.dispatch.STOP_WITHIN_S` later,
    status 130, one line."""
    # the first Ctrl-C's handler runs and its KeyboardInterrupt is swallowed at once (as a C
    # extension's start-up or a broad except would); the command then sleeps on for 20 s
    code = ("import signal, sys, time\n"
            "from apsam.app.cli import dispatch\n"
            "def swallowing(signum, frame):\n"
            "    try:\n"
            "        dispatch._first_interrupt(signum, frame)\n"
            "    except KeyboardInterrupt:\n"
            "        pass\n"
            "signal.signal(signal.SIGINT, swallowing)\n"
            "print('ready', flush=True)\n"
            "time.sleep(20)\n"
            "sys.exit(0)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            start_new_session=True)
    assert proc.stdout.readline().strip() == "ready"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=10)  # without the watchdog: 20 s, a failure here
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 130, (proc.returncode, err)
    assert time.monotonic() - sent <= EXIT_BOUND_S + 1.0
    assert "Traceback" not in err and "stopped at once" in err
