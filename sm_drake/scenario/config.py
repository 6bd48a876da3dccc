"""The scenario's dataclasses: every value of a run, typed, as its YAML files write them.

The defaults are the paper's Section 7 case study (the PUMA-560 painting the
flower (40) on a canvas); ``sm_drake/scenarios/puma560_spray_painting.yaml``
restates them with their sources. Files load with Drake's ``yaml_load_typed``,
so every field is typed and an unknown key is an error. Constraint lists hold
tagged entries (``!Canvas``, ``!Walls``, ...), one per constraint type.

Units are in the comments: m, rad, s, m/s, rad/s, 1/s.
"""

import math
from dataclasses import dataclass, field

from sm_drake.errors import SmDrakeError

DEFAULT_SCENARIO = "puma560_spray_painting"

ALGORITHM_PERIOD_S = 0.0005  # T of all three algorithms (SAA, PCA, RRS), Section 7.3 (viii)
ROBOT_PERIOD_S = 0.005  # T_R: the joint controllers and the sensors, Section 7.3 (i)


def ticks_per_sample(sample_period: float, period: float) -> int:
    """T_R / T as an integer; raises ValueError if it is not a whole number >= 1."""
    ratio = sample_period / period
    ticks = round(ratio)
    if ticks < 1 or abs(ratio - ticks) > 1e-9 * ticks:
        raise ValueError(
            f"the sampling period {sample_period} s must be a whole multiple "
            f"of the algorithm period {period} s"
        )
    return ticks


# The paper's robot, the PUMA-560 of models/puma560 (docs/model.md).
PUMA560_URL = "package://sm_drake/puma560/puma560.urdf"

# Frames of the PUMA-560 model used by the paper's controller (Section 7).
PUMA560_TCP_FRAME = "tcp"
PUMA560_NOZZLE_FRAME = "nozzle"
# Characteristic points p1..p6 of Section 5.1 / 7.1.3, in order: see
# docs/choices.md for why these six.
PUMA560_CHARACTERISTIC_FRAMES = (
    "link1_end",
    "link2_end",
    "link3_end",
    "wrist_centre",
    "flange",
    "nozzle",
)
# Joints 1-5 move the tracked point; joint 6 turns the gun about its own axis.
PUMA560_TASK_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5")


class ScenarioError(SmDrakeError, ValueError):
    """A scenario file, name or override is wrong; the message is one line."""


class ScenarioWarning(UserWarning):
    """A scenario value that runs but is probably not what was meant."""


class ScenarioNote(ScenarioWarning):
    """A value a scenario left out, taken from elsewhere (the robot's model): where it came from."""


@dataclass
class BasePose:
    """Where the robot stands: its model as the file writes it, moved by this rigid transform of the world.

    ``rpy`` are Drake's ``RollPitchYaw``: R = R_z(yaw) R_y(pitch) R_x(roll), about
    the world's fixed axes. The identity leaves the model where its file puts it.
    """

    translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # m, in the world
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # roll, pitch, yaw, rad

    def IsIdentity(self) -> bool:
        return all(float(x) == 0.0 for x in [*self.translation, *self.rpy])


@dataclass
class RobotConfig:
    """The robot and its initial state, Section 7.3 (ix), (xiii)."""

    # URDF/SDFormat path or package://<name>/... URL (name: sm_drake or one of `packages`); a relative
    # path in a scenario file is relative to the file's folder.
    model: str = PUMA560_URL
    tcp_frame: str = PUMA560_TCP_FRAME  # the tracked point p
    characteristic_frames: list[str] = field(default_factory=lambda: list(PUMA560_CHARACTERISTIC_FRAMES))
    task_joints: list[str] = field(default_factory=lambda: list(PUMA560_TASK_JOINTS))
    tool_axis: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # in tcp_frame, 1
    q0: list[float] = field(default_factory=lambda: [-0.316, 1.368, -3.821, -0.401, 0.923, 0.0])  # rad
    qdot0: list[float] = field(default_factory=lambda: [0.0] * 6)  # rad/s
    base_pose: BasePose = field(default_factory=BasePose)  # where the robot stands in the world
    # Packages for package:// URLs of the model and its meshes: name -> folder (relative: to the
    # scenario file's folder). A package.xml at or above the model's file is found without it.
    packages: dict[str, str] = field(default_factory=dict)


@dataclass
class LimitsConfig:
    """The robot's speed limits, Section 7.3 (v), shared by the blocks that use them.

    The SAA keeps both (its groups W and J, eqs. (11)-(12)); with
    ``saturate_commands`` the kinematic controller caps p_dot_d and the RRS
    qdot_d at them, with ``saturate_qdot_d`` the RRS qdot_d alone; the spray
    gun's proportional flow is relative to ``p_dot_max``; the run's summary
    and the figures check both.
    """

    p_dot_max: float = 0.6  # the tcp's speed limit, m/s
    # One per velocity of the robot, or one for all of them, rad/s.
    qdot_max: list[float] = field(default_factory=lambda: [1.0] * 6)
    # Section 6's remedy for the initial transient: cap p_dot_d and qdot_d at the
    # limits before the RRS and the joint controller. Off: the paper's figures.
    saturate_commands: bool = False
    # Section 6's cap on qdot_d alone (scaled within qdot_max, its direction kept) before the joint
    # controller, so that the chattering of the SAA's joint constraint never reaches the joints
    # (docs/choices.md). saturate_commands caps qdot_d too. Off: the paper's Fig. 12c transient.
    saturate_qdot_d: bool = True


@dataclass
class Flower:
    """The flower of eq. (40), lambda in [lambda_start, lambda_end] (the default path)."""

    centre: list[float] = field(default_factory=lambda: [0.7818, -0.1501, 0.0266])  # m
    radius: float = 0.255  # m
    frequency: float = 4.0  # sin(frequency * lambda), 1
    phase: float = math.pi / 8  # rad
    lambda_start: float = 0.0  # 1
    lambda_end: float = 2 * math.pi  # 1


@dataclass
class Waypoints:
    """Points joined by a C2 cubic spline (Drake's ``CubicWithContinuousSecondDerivatives``).

    lambda is the chord length from the first point (m, so lambda_dot_d is the
    desired tcp speed, m/s) unless ``lambdas`` gives it at every point. A
    ``file`` (CSV rows ``x,y,z`` or ``lambda,x,y,z``, an optional header, a
    path relative to the scenario file) is read into ``points`` and
    ``lambdas`` when the scenario loads, so a log or a plan carries the path
    itself.
    """

    points: list[list[float]] = field(default_factory=list)  # m, each [x, y, z]
    lambdas: list[float] = field(default_factory=list)  # 1, strictly increasing; empty: chord length, m
    file: str = ""  # a CSV of the points, instead of points


@dataclass
class Raster:
    """A spray raster over the rectangle corner + a edge_u + b edge_v, a, b in [0, 1].

    Strokes run along ``edge_u``, each ``spacing`` further along ``edge_v``,
    alternating in direction; each turn is a quintic that joins two strokes
    with equal position, velocity and acceleration (C2), outside the
    rectangle. lambda is the length along the strokes and about along the
    turns (m).
    """

    corner: list[float] = field(default_factory=lambda: [0.65, 0.15, 0.3])  # m, where the first stroke starts
    edge_u: list[float] = field(default_factory=lambda: [0.0, -0.3, 0.0])  # m, the strokes
    edge_v: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.3])  # m, across the strokes
    spacing: float = 0.05  # m between strokes


@dataclass
class SpeedAutoRegulationConfig:
    """SAA, Section 7.3 (v); groups W (eq. (11)) and J (eq. (12))."""

    alpha: float = 20.0  # filter cut-off alpha_SA, rad/s
    lambda_dot_d: float = 1.0  # desired motion rate, 1/s
    f_initial: float = 0.0  # f_SA at t = 0, 1
    # The p_dot_d of eq. (11) between the 5 ms sensor samples: "extrapolated", from the tcp moved on
    # at its sampled velocity (the same as line 8's at the sampling tick), or "held", line 8's from
    # the held tcp, whose error grows with the sample's age (docs/choices.md).
    tcp_between_samples: str = "extrapolated"
    # Fixed chattering safety margins (Section 6 asks for margins "depending on the estimated
    # chattering amplitudes"): the SAA holds |p_dot_d| within (1 - p_dot_margin) limits.p_dot_max
    # and each |qdot_d,i| within (1 - qdot_margin) limits.qdot_max,i. None by default: the joint
    # command is capped at its limits instead (limits.saturate_qdot_d; a fixed qdot_margin
    # of 0.2 is measured against it in docs/choices.md).
    p_dot_margin: float = 0.0  # 1, a fraction of p_dot_max
    qdot_margin: float = 0.0  # 1, a fraction of each qdot_max,i


@dataclass
class Canvas:
    """Canvas planes a, b, c, d on p*_ref, eqs. (32)-(35), 7.3 (x), (iv)."""

    y_a: float = 0.07  # m
    y_b: float = -0.37  # m
    z_c: float = 0.177  # m
    z_d: float = -0.123  # m
    K: float = 0.03  # K_PC, s


@dataclass
class Plane:
    """A plane on p*_ref: normal . p <= offset."""

    name: str = "plane"
    normal: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])  # 1
    offset: float = 0.0  # m
    K: float = 0.03  # s


@dataclass
class Panel:
    """A canvas of any orientation: the rectangle corner + a edge_u + b edge_v (a, b in [0, 1]) widened
    by ``margin`` on every side, four planes square to it on p*_ref (a raster's rectangle, say)."""

    name: str = "panel"  # its planes: <name>_u0, <name>_u1 (across edge_u), <name>_v0, <name>_v1
    corner: list[float] = field(default_factory=lambda: [0.65, 0.15, 0.3])  # m
    edge_u: list[float] = field(default_factory=lambda: [0.0, -0.3, 0.0])  # m
    edge_v: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.3])  # m, perpendicular to edge_u
    margin: float = 0.0  # m, how far beyond the rectangle the planes are
    K: float = 0.03  # s


@dataclass
class PathConditioningConfig:
    """PCA, Section 7.3 (vi)."""

    alpha: float = 20.0  # filter cut-off alpha_PC, rad/s
    amplitude: float = 0.15  # |u_SMp|, m
    # 0: the fixed amplitude; f >= 1: u+ = f x its lower bound (22), at most `amplitude` (Section 6).
    amplitude_bound_factor: float = 0.0
    constraints: list[Canvas | Plane | Panel] = field(default_factory=lambda: [Canvas()])


@dataclass
class Walls:
    """Planes e, f beside the robot on the characteristic points, eqs. (36)-(37), 7.3 (xi)."""

    y_e: float = 0.01  # m
    y_f: float = -0.26  # m
    points: list[int] = field(default_factory=lambda: [1, 2, 3, 4, 5, 6])  # p_i, 1-based
    K: float = 0.1  # K_RR,pie and K_RR,pif, s


@dataclass
class PointPlane:
    """A plane on characteristic points: normal . p_i <= offset."""

    name: str = "g"
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, -1.0])  # 1
    offset: float = 1.0  # m
    points: list[int] = field(default_factory=lambda: [1, 2, 3, 4, 5, 6])  # 1-based
    K: float = 0.1  # s


@dataclass
class JointRange:
    """Joint limits on the task joints, eq. (38), 7.3 (xii)."""

    q_mid: list[float] = field(
        default_factory=lambda: [0.0, math.pi / 2, -math.pi / 2, math.pi / 6, 0.0]
    )  # rad
    dq_max: list[float] = field(default_factory=lambda: [5.55, 4.643, 4.521, 4.887, 3.491])  # rad
    K: float = 0.1  # K_RR,qi, s


@dataclass
class ToolOrientation:
    """Tool cone, eq. (39), 7.3 (xi), (iv)."""

    beta_max: float = 0.5  # rad
    K: float = 0.03  # K_RR,or, s
    canvas_normal: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])  # 1


@dataclass
class RedundancyResolutionConfig:
    """RRS, Section 7.3 (vii), (ii): no classical RRS (b_c = 0)."""

    alpha: float = 20.0  # filter cut-off alpha_RR, rad/s
    amplitude: float = 5.0  # |u_SMb|, rad/s
    # 0: the fixed amplitude; f >= 1: u+ = f x its lower bound (30), at most `amplitude` (Section 6).
    amplitude_bound_factor: float = 0.0
    # The joint velocity in phi (25): "commanded" (the previous qdot_d, the
    # kinematic framework of 5.1) or "measured" (the Main Loop's sensor qdot).
    phi_velocity: str = "commanded"
    # Damped least squares near singular configurations (docs/choices.md).
    singular_threshold: float = 0.02  # smallest singular value of J below which J+ is damped, m/rad
    max_damping: float = 0.05  # the damping at a singular configuration, m/rad
    constraints: list[Walls | JointRange | ToolOrientation | PointPlane] = field(
        default_factory=lambda: [Walls(), JointRange(), ToolOrientation()]
    )


@dataclass
class KinematicControllerConfig:
    """Section 7.3 (iii)."""

    K_p: float = 20.0  # position gain, 1/s


@dataclass
class JointControllerConfig:
    """Section 7.3 (i)."""

    K_dj: float = 100.0  # velocity gain, 1/s
    period: float = ROBOT_PERIOD_S  # T_R, also the sensors' sampling period, s


@dataclass
class SprayGunConfig:
    """The tool's on/off logic, Section 7.1.1 and 6."""

    nozzle_frame: str = "nozzle"  # the spray cone's apex; its z axis points at the target
    error_threshold: float = 0.01  # the gun is on while |e_p| is below this, m
    proportional_flow: bool = False  # flow proportional to the tcp speed (7.1.1), else 1 when on


@dataclass
class PerturbationConfig:
    """What a real cell adds (Monte Carlo studies); all zero: the paper's ideal cell."""

    # The controller's model: each body's mass and inertia times its factor,
    # one per body of the robot in the model's order; empty: none, 1.
    mass_scales: list[float] = field(default_factory=list)
    sensor_noise_q: float = 0.0  # standard deviation of noise on the sampled q, rad
    sensor_noise_qdot: float = 0.0  # on the sampled qdot, rad/s
    gain_error: float = 0.0  # the joint controller's K_dj is off by this fraction, 1
    latency_ticks: int = 0  # 1: the sensor readings one algorithm tick late
    seed: int = 0  # of the sensor noise


@dataclass
class SimulationConfig:
    """How the run is simulated."""

    algorithm_period: float = ALGORITHM_PERIOD_S  # T of SAA, PCA, RRS, 7.3 (viii), s
    duration_max: float = 30.0  # stop here if lambda has not reached lambda_end, s
    # The plant's integrator, one of Drake's schemes: a scheme without an error estimate
    # (runge_kutta2, explicit_euler) takes fixed steps of algorithm_period; one with it
    # (runge_kutta3, ...) controls its error to integrator_accuracy, 1.
    integration_scheme: str = "runge_kutta2"
    integrator_accuracy: float = 1e-6
    transient: float = 1.0  # the initial transient, excluded from tracking statistics, s
    trap_time: float = 2.0  # trapped: lambda still this long with constraints active (0: never), s


@dataclass
class Scenario:
    """A whole run. The defaults reproduce the paper's Section 7."""

    name: str = DEFAULT_SCENARIO
    robot: RobotConfig = field(default_factory=RobotConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    path: Flower | Waypoints | Raster = field(default_factory=Flower)  # tagged: !Waypoints, !Raster
    speed_auto_regulation: SpeedAutoRegulationConfig = field(default_factory=SpeedAutoRegulationConfig)
    path_conditioning: PathConditioningConfig = field(default_factory=PathConditioningConfig)
    kinematic_controller: KinematicControllerConfig = field(default_factory=KinematicControllerConfig)
    redundancy_resolution: RedundancyResolutionConfig = field(default_factory=RedundancyResolutionConfig)
    joint_controller: JointControllerConfig = field(default_factory=JointControllerConfig)
    spray_gun: SprayGunConfig = field(default_factory=SprayGunConfig)
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
