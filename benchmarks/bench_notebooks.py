"""Execution time of the teaching notebooks (docs/notebooks/), one fresh kernel each.

Issue 16 asks that all five execute in at most 3 minutes on this machine (2 cores, shared).
For each notebook: the wall time of the execution (kernel start to last cell) and the
kernel's own CPU time (``time.process_time`` read by an appended cell; it includes the
sweeps, which run in the kernel's process with ``workers=1``). The machine's load average is
printed beside them, since wall time on a shared machine follows the load and CPU time does
not. Notebooks run in the static mode (``APSAM_LESSONS_STATIC=1``) unless ``--widgets``.

Run: ``python3 benchmarks/bench_notebooks.py [--widgets] [NOTEBOOK ...]``
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "docs" / "notebooks"


def main(argv=None) -> int:
    import nbformat
    from nbclient import NotebookClient

    sys.path.insert(0, str(NB_DIR))
    import render  # the kernel spec that runs this interpreter

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", type=Path)
    ap.add_argument("--widgets", action="store_true", help="run with ipywidgets")
    args = ap.parse_args(argv)
    notebooks = args.notebooks or sorted(NB_DIR.glob("[0-9][0-9]_*.ipynb"))
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; load average {os.getloadavg()[0]:.1f}")
    total_wall = total_cpu = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["JUPYTER_PATH"] = str(render.kernel_dir(Path(tmp)))
        os.environ["APSAM_LESSONS_STATIC"] = "0" if args.widgets else "1"
        for path in notebooks:
            nb = nbformat.read(path, as_version=4)
            nb.cells.append(nbformat.v4.new_code_cell(
                "import time as _t\nprint(_t.process_time())"))
            t0 = time.perf_counter()
            NotebookClient(nb, timeout=900, kernel_name=render.KERNEL,
                           resources={"metadata": {"path": str(NB_DIR)}}).execute()
            wall = time.perf_counter() - t0
            cpu = float(nb.cells[-1].outputs[0]["text"])
            total_wall += wall
            total_cpu += cpu
            print(f"{path.name:36s} wall {wall:6.1f} s   kernel CPU {cpu:5.1f} s   "
                  f"load {os.getloadavg()[0]:.1f}")
    print(f"{'total':36s} wall {total_wall:6.1f} s   kernel CPU {total_cpu:5.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
