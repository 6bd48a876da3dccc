"""Scenario overrides more than one test module uses."""

# The 4-joint arm (reach 0.85 m) asked for a flower whose petals reach 0.87 m: it stretches out and
# stops (trapped); the run warns of it before it starts.
UNREACHABLE = [
    "path.centre=[0.80, 0.0, 0.30]",
    "path.radius=0.35",
    "path_conditioning.constraints.0.y_a=0.5",
    "path_conditioning.constraints.0.y_b=-0.5",
    "path_conditioning.constraints.0.z_c=0.8",
    "path_conditioning.constraints.0.z_d=-0.2",
]

# The appendix's Main Loop as printed: phi_RR from the sampled qdot, no chattering margin in the SAA
# (the defaults before issue 11; docs/choices.md). Joint 4 rings at 10-12 Hz above its limit.
LITERAL = ["redundancy_resolution.phi_velocity=measured", "speed_auto_regulation.qdot_margin=0"]
