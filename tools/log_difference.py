"""The largest difference between two logs of one run, per channel and field (signals, not bytes).

    .venv/bin/python tools/log_difference.py A.mcap B.mcap

For a compiled kernel against its numpy reference: the logs have the same
messages at the same times when the runs take the same steps; this prints the
largest absolute and relative difference of every field that differs, and
says if the message times differ.
"""

from __future__ import annotations

import sys

import numpy as np

from sm_drake.log.mcap_reader import ReadSignalLog


def main(a: str, b: str) -> int:
    A, B = ReadSignalLog(a), ReadSignalLog(b)
    worst = 0.0
    for topic in sorted(A.channels):
        if topic not in B.channels or not np.array_equal(A.times[topic], B.times[topic]):
            print(f"{topic}: the message times differ")
            continue
        for name, x in A.channels[topic].items():
            y = B.channels[topic][name]
            if x.shape != y.shape:
                print(f"{topic}.{name}: shapes {x.shape} and {y.shape}")
                continue
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            if same.all():
                continue
            finite = np.isfinite(x) & np.isfinite(y)
            d = np.abs(x - y)[finite & ~same]
            scale = np.abs(x)[finite & ~same]
            largest = float(d.max()) if d.size else float("inf")
            relative = float((d / np.maximum(scale, 1e-300)).max()) if d.size else float("inf")
            worst = max(worst, largest)
            differ = int((~same).sum())
            print(f"{topic}.{name}: {differ} values differ, largest {largest:.3g} (relative {relative:.3g})")
    print(f"largest absolute difference: {worst:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
