"""Section 6's plans: what a plan is, making one offline, its files, checking and executing it."""
