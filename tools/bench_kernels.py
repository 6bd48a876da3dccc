"""The compiled kernels against the numpy reference, side by side in one process.

    .venv/bin/python tools/bench_kernels.py [--repeat 3000] [--rounds 3]

``sm-drake bench``'s per-iteration figures (each block alone at t = 1.5 s of
the paper's run: the tick's computation with its port evaluations, the
update as Drake dispatches it, and the kernel alone), for blocks made with
``SM_DRAKE_KERNELS=compiled`` and with ``numpy``, in alternating rounds;
medians over the rounds, microseconds.
"""

from __future__ import annotations

import argparse
import os
import statistics

from sm_drake import kernels
from sm_drake.load import LoadScenario
from sm_drake.studies.bench import AlgorithmCosts

FIGURES = ("kernel", "kernel_new_sample", "reads", "function", "new_sample", "update")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    scenario = LoadScenario()
    rounds = {choice: [] for choice in kernels.CHOICES}
    for _ in range(args.rounds):
        for choice in kernels.CHOICES:
            os.environ[kernels.ENVIRONMENT] = choice
            rounds[choice].append(AlgorithmCosts(scenario, args.repeat))
    os.environ.pop(kernels.ENVIRONMENT)
    print(f"{'block':24s} {'figure':18s} {'compiled':>9s} {'numpy':>9s} {'ratio':>6s}")
    for name in rounds["compiled"][0]:
        for figure in FIGURES:
            values = {}
            for choice, runs in rounds.items():
                if figure in runs[0][name]:
                    values[choice] = statistics.median(r[name][figure]["median_us"] for r in runs)
            if not values:
                continue
            compiled, numpy = values.get("compiled"), values.get("numpy")
            ratio = f"{compiled / numpy:6.2f}" if compiled and numpy else ""
            cells = [f"{v:9.2f}" if v is not None else f"{'-':>9s}" for v in (compiled, numpy)]
            print(f"{name:24s} {figure:18s} {cells[0]} {cells[1]} {ratio}")


if __name__ == "__main__":
    main()
