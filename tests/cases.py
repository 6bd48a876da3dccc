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

# The appendix's Main Loop as printed: phi_RR from the sampled qdot, no chattering margin in the SAA,
# its eq. (11) on line 8's p_dot_d from the held tcp, the joint command not capped (docs/choices.md).
# Joint 4 rings at 10-12 Hz above its limit.
LITERAL = [
    "redundancy_resolution.phi_velocity=measured",
    "speed_auto_regulation.qdot_margin=0",
    "speed_auto_regulation.tcp_between_samples=held",
    "limits.saturate_qdot_d=false",
]
# The fixed margin, the earlier defaults: phi_RR in the kinematic framework, the SAA's fixed
# chattering margin of 0.2 on the joint speeds, eq. (11) on the held tcp, the joint command not capped.
FIXED_MARGIN = [
    "speed_auto_regulation.qdot_margin=0.2",
    "speed_auto_regulation.tcp_between_samples=held",
    "limits.saturate_qdot_d=false",
]


def BreakPathSource(monkeypatch, after: float = 0.05) -> None:
    """The path source's p_ref turns NaN once lambda passes ``after`` while the run runs (the checks
    before it, which would refuse a path that is not finite, see the path as it is)."""
    from sm_drake.blocks.path_source import PathSource

    calculate = PathSource._CalcSignals

    def broken(self, context, s):
        calculate(self, context, s)
        if s[0] > after:
            s[3:6] = float("nan")

    monkeypatch.setattr(PathSource, "_CalcSignals", broken)
