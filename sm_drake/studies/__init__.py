"""Studies of the scheme: the paper's figures, the benchmarks, the QP baselines and Monte Carlo."""
