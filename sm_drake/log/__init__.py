"""Logging a run: the MCAP sinks (every signal; /tf and /scene for Foxglove), reading and repairing logs."""
