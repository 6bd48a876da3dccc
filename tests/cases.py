"""Scenario overrides more than one test module uses."""

# The 4-joint arm asked for a flower 1 cm beyond its reach: it stretches out and stops (trapped).
UNREACHABLE = [
    "path.centre=[0.86, 0.0, 0.30]",
    "path.radius=0.1",
    "path_conditioning.constraints.0.y_a=0.5",
    "path_conditioning.constraints.0.y_b=-0.5",
    "path_conditioning.constraints.0.z_c=0.8",
    "path_conditioning.constraints.0.z_d=-0.2",
]

# The appendix's Main Loop as printed: phi_RR from the sampled qdot, no chattering margin in the SAA
# (the defaults before issue 11; docs/choices.md). Joint 4 rings at 10-12 Hz above its limit.
LITERAL = ["redundancy_resolution.phi_velocity=measured", "speed_auto_regulation.qdot_margin=0"]
