"""Test-suite settings.

BLAS threads: the suite runs on 2 cores beside numba-compiled work; OpenBLAS's own threads
then slow the many small SVDs and eigenproblems by 10x or more (measured: a 400x201 SVD
0.4-0.7 s with default threads, 0.03 s with one). Set before numpy is imported.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
