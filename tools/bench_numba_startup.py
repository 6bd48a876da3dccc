"""What compiling the kernels with numba would cost each process before its first tick.

numba is not a dependency of sm-drake; install it in a scratch environment
(``pip install numba``) to run this. It times, in fresh processes, the import
of numba and the first call of a small kernel compiled with ``cache=True``
(the compiled code loaded from the cache after the first process), and the
call overhead of that kernel from Python.

    python tools/bench_numba_startup.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

KERNEL = '''
import time
start = time.perf_counter()
import numba
import numpy as np
imported = time.perf_counter()

@numba.njit(cache=True)
def saa(p_dot_d, qdot_d, bound_w, bound_j, f_prev, a, lambda_dot_d):
    """The SAA's tick, eqs. (11)-(15), for the groups W and J."""
    sigma_w = np.sqrt(p_dot_d[0] ** 2 + p_dot_d[1] ** 2 + p_dot_d[2] ** 2) - bound_w
    sigma_j = np.max(np.abs(qdot_d) - bound_j)
    f_w = a * f_prev[0] + (1.0 - a) * (0.0 if sigma_w >= 0.0 else 1.0)
    f_j = a * f_prev[1] + (1.0 - a) * (0.0 if sigma_j >= 0.0 else 1.0)
    return lambda_dot_d * f_w * f_j

args = (np.ones(3), np.ones(6), 0.6, np.ones(6), np.zeros(2), 0.99, 1.0)
saa(*args)
first = time.perf_counter()
calls = 100_000
for _ in range(calls):
    saa(*args)
print(imported - start, first - imported, (time.perf_counter() - first) / calls * 1e6)
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        script = Path(folder) / "kernel.py"
        script.write_text(KERNEL)
        rows = []
        for _ in range(args.runs + 1):  # the first process compiles and fills the cache
            out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
            rows.append([float(x) for x in out.stdout.split()])
    first, cached = rows[0], rows[1:]
    imports, calls, overheads = (statistics.median(column) for column in zip(*cached, strict=True))
    print(f"first process (compiling): import {first[0]:.2f} s, first call {first[1]:.2f} s")
    print(
        f"cached, median of {args.runs}: import {imports:.2f} s, first call {calls:.2f} s, "
        f"a call {overheads:.2f} us"
    )


if __name__ == "__main__":
    main()
