"""What runs the scheme: one run loop (``simulate``), its summary, plans, baselines, benchmarks, Monte Carlo
studies and the figures."""
