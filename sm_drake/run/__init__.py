"""One run of a scenario: the run loop (``simulate``), its summary and its checks."""
