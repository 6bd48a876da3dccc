"""Scenarios: every value of a run, as typed dataclasses loaded from YAML.

The defaults are the paper's Section 7 case study (the PUMA-560 painting the
flower (40) on a canvas); ``sm_drake/scenarios/puma560_spray_painting.yaml``
restates them with their sources. Files load with Drake's ``yaml_load_typed``,
so every field is typed and an unknown key is an error. Constraint lists hold
tagged entries (``!Canvas``, ``!Walls``, ...), one per constraint type.

Units are in the comments: m, rad, s, m/s, rad/s, 1/s.
"""

import copy
import csv
import math
import os
import re
import reprlib
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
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


class ScenarioError(ValueError):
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
    # command is capped at its limits instead (limits.saturate_qdot_d); before issue 24 qdot_margin
    # was 0.2 (docs/choices.md).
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
    trap_time: float = 2.0  # stop as trapped when lambda stands still this long (0: never), s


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


def scenario_path(name_or_path: str) -> Path:
    """The file of a packaged scenario name, or the path given."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        return candidate
    return SCENARIOS_DIR / f"{name_or_path}.yaml"


def available_scenarios() -> list[str]:
    return sorted(path.stem for path in SCENARIOS_DIR.glob("*.yaml"))


def LoadScenario(name_or_path: str = DEFAULT_SCENARIO, overrides: list[str] = ()) -> Scenario:
    """Loads a scenario by packaged name or path, then applies ``key=value`` overrides.

    Overrides use dotted field names (``path_conditioning.amplitude=0.2``,
    ``redundancy_resolution.constraints.0.K=0.05``); the value is YAML.

    Raises:
        ScenarioError: missing file, unknown or mistyped field, bad override.
    """
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ", ".join(available_scenarios())
        raise ScenarioError(f"no scenario {name_or_path!r}: not a file, nor one of: {known}")
    scenario = _LoadTyped(str(path), schema=Scenario, filename=str(path), defaults=Scenario())
    _ResolveRobotFiles(scenario, path.resolve().parent)
    _ReadPathFile(scenario, path.resolve().parent)
    written = WrittenFields(path.read_text())
    for override in overrides:
        scenario = apply_override(scenario, override)
        written |= _OverrideFields(override)
    if scenario.robot.model != PUMA560_URL:
        from sm_drake.robot.defaults import ApplyRobotDefaults  # reads the model: the one import upward

        scenario = ApplyRobotDefaults(scenario, written, where=str(path))
    return scenario


def _ResolveRobotFiles(scenario: Scenario, base_dir: Path) -> None:
    """Makes ``robot.model`` (a path, not a ``package://`` URL) and the folders of ``robot.packages``
    absolute, a relative one taken as relative to ``base_dir`` (the scenario file's folder)."""
    robot = scenario.robot
    if not str(robot.model).startswith("package://") and not Path(robot.model).is_absolute():
        robot.model = os.path.normpath(base_dir / robot.model)
    robot.packages = {
        name: folder if Path(folder).is_absolute() else os.path.normpath(base_dir / folder)
        for name, folder in robot.packages.items()
    }


def WrittenFields(text: str) -> set[str]:
    """The dotted fields a scenario's YAML text writes (``robot.q0``, ``redundancy_resolution.constraints``,
    ``redundancy_resolution.constraints.0.points``, ...): what is not in it takes its default."""
    written: set[str] = set()
    visited: set[tuple[int, str]] = set()

    def walk(node, prefix: str) -> None:
        if (id(node), prefix) in visited:  # an alias seen at this place already
            return
        visited.add((id(node), prefix))
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                name = f"{prefix}{key.value}"
                written.add(name)
                walk(value, f"{name}.")
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, f"{prefix}{i}.")

    walk(yaml.compose(text, Loader=yaml.SafeLoader), "")
    return written


def _OverrideFields(override: str) -> set[str]:
    """The fields a ``key=value`` override writes: the key, every field above it, and those in its value."""
    key, _, value = override.partition("=")
    parts = key.strip().split(".")
    above = {".".join(parts[: i + 1]) for i in range(len(parts))}
    try:
        inner = WrittenFields(value)
    except yaml.YAMLError:
        inner = set()
    return above | {f"{key.strip()}.{name}" for name in inner}


def apply_override(scenario: Scenario, override: str) -> Scenario:
    """A copy of ``scenario`` with one ``dotted.key=value`` override applied (value parsed as YAML)."""
    scenario = copy.deepcopy(scenario)  # the caller's scenario stays as it was
    key, sep, value = override.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(
            f"override {override!r}: expected key=value, e.g. path_conditioning.amplitude=0.2"
        )
    if "\n" in value or "\r" in value:  # the value is one YAML value: a second line would set a second field
        raise ScenarioError(f"override {key.strip()!r}: a value of several lines; expected one line")
    parts = key.strip().split(".")
    # Walk to the dataclass that holds the last field.
    chain = [scenario]
    for part in parts[:-1]:
        chain.append(_child(chain[-1], part, key))
    parent, name = chain[-1], parts[-1]
    if not is_dataclass(parent) or name not in {f.name for f in fields(parent)}:
        raise ScenarioError(f"override {key!r}: unknown field {name!r}{_known(parent)}{_MovedHint(name)}")
    if is_dataclass(getattr(parent, name)) and not isinstance(_ParseValue(value, key), dict):
        section = key.strip()
        raise ScenarioError(
            f"override {key!r}: {section} is a section; set one of its fields ({section}.<field>=value)"
            f"{_known(getattr(parent, name))}"
        )
    replaced = _LoadTyped(
        f"override {key}={value}", schema=type(parent), data=f"{name}: {value}", defaults=parent
    )
    # Put the new object back up the chain.
    for holder, part in zip(reversed(chain[:-1]), reversed(parts[:-1]), strict=True):
        if isinstance(holder, list):
            holder[int(part)] = replaced
        else:
            setattr(holder, part, replaced)
        replaced = holder
    scenario = chain[0] if len(chain) > 1 else replaced
    if isinstance(scenario, Scenario):
        _ReadPathFile(scenario, Path.cwd())  # a file named on the command line: from the current folder
    return scenario


def _child(holder, part: str, key: str):
    if isinstance(holder, list):
        try:
            return holder[int(part)]
        except (ValueError, IndexError):
            raise ScenarioError(
                f"override {key!r}: {part!r} is not an index of a list of {len(holder)}"
            ) from None
    if is_dataclass(holder) and part in {f.name for f in fields(holder)}:
        return getattr(holder, part)
    raise ScenarioError(f"override {key!r}: unknown field {part!r}{_known(holder)}")


class _TagsAsMappings(yaml.SafeLoader):
    """YAML that reads a tagged value (``!Waypoints {...}``) as its plain mapping."""


_TagsAsMappings.add_multi_constructor("!", lambda loader, _, node: loader.construct_mapping(node))


def _ParseValue(value: str, key: str):
    try:
        return yaml.load(value, Loader=_TagsAsMappings)
    except yaml.YAMLError as error:
        raise ScenarioError(f"override {key!r}: {_one_line(error)}") from None


# Fields that moved to the limits section (sm-drake 0.1 scenarios had them in speed_auto_regulation).
MOVED_TO_LIMITS = ("p_dot_max", "qdot_max", "saturate_commands")


def _MovedHint(text: str) -> str:
    moved = [name for name in MOVED_TO_LIMITS if re.search(rf"\b{name}\b", text)]
    if not moved:
        return ""
    return f"; {', '.join(moved)} moved to the limits section ({', '.join(f'limits.{n}' for n in moved)})"


def _known(holder) -> str:
    if is_dataclass(holder):
        return f"; known: {', '.join(f.name for f in fields(holder))}"
    return ""


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())


# robot.base_pose and robot.packages at their defaults, as yaml_dump_typed writes them: left out of
# a dump, so that a scenario's dump (a log's metadata, a plan's digest) is what it was before they existed.
_DEFAULT_ROBOT_PLACEMENT = (
    "  base_pose:\n    translation: [0.0, 0.0, 0.0]\n    rpy: [0.0, 0.0, 0.0]\n  packages: {}\n"
)


def DumpScenario(scenario: Scenario) -> str:
    """The scenario as YAML (loads back to an equal scenario).

    ``robot.base_pose`` and ``robot.packages`` are left out while at their
    defaults (the identity, none).
    """
    return yaml_dump_typed(scenario).replace(_DEFAULT_ROBOT_PLACEMENT, "", 1)


def ParseScenario(text: str, where: str = "scenario") -> Scenario:
    """A scenario from YAML text (what :func:`DumpScenario` wrote, or a file's contents).

    Raises:
        ScenarioError: the text is not a scenario; the message starts with ``where``.
    """
    return _LoadTyped(where, schema=Scenario, data=text, defaults=Scenario())


def ReadWaypointsFile(file: str | Path, where: str = "path.file") -> tuple[list[list[float]], list[float]]:
    """(points, lambdas) from a CSV of rows ``x,y,z`` (m) or ``lambda,x,y,z``; a first row that is not
    numbers is a header, ``#`` starts a comment. lambdas is empty for three columns.

    Raises:
        ScenarioError: the file is missing, too big, or a row is not 3 or 4 finite numbers.
    """
    path = Path(file)
    try:
        if not path.is_file():  # a folder, a device or a pipe would not end or not be a CSV
            what = "not a file" if path.exists() else "no such file"
            raise ScenarioError(f"{where} = {str(file)!r}: {what}; expected a CSV of points")
        with open(path, "rb") as f:
            data = f.read(MAX_WAYPOINTS_FILE_BYTES + 1)
        if len(data) > MAX_WAYPOINTS_FILE_BYTES:
            raise ScenarioError(f"{where} = {str(file)!r}: over {MAX_WAYPOINTS_FILE_BYTES:,} bytes")
        text = data.decode()
    except (OSError, UnicodeDecodeError, ValueError) as error:
        if isinstance(error, ScenarioError):
            raise
        raise ScenarioError(f"{where} = {str(file)!r}: cannot be read ({_one_line(error)})") from None
    rows = [
        (number, row)
        for number, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and "".join(row).strip() and not row[0].lstrip().startswith("#")
    ]
    if rows and not all(_IsNumber(x) for x in rows[0][1]):
        rows = rows[1:]  # the header
    values = []
    for number, row in rows:
        if len(row) not in (3, 4) or not all(_finite(x) for x in row):
            raise ScenarioError(
                f"{where} = {str(file)!r}, line {number}: {_SHORT.repr(row)}; expected 3 finite numbers "
                "x,y,z (m) or 4, lambda,x,y,z"
            )
        values.append([float(x) for x in row])
    widths = {len(row) for row in values}
    if len(widths) > 1:
        raise ScenarioError(f"{where} = {str(file)!r}: rows of 3 and of 4 numbers; expected one kind")
    if widths == {4}:
        return [row[1:] for row in values], [row[0] for row in values]
    return values, []


def _IsNumber(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _ReadPathFile(scenario: Scenario, folder: Path) -> None:
    """Reads a waypoints file into the path's points (a relative name from ``folder``), so the
    scenario carries the path itself (its log and its plans)."""
    path = scenario.path
    if isinstance(path, Waypoints) and path.file:
        CheckWaypointsSource(path)
        file = Path(path.file)
        path.points, path.lambdas = ReadWaypointsFile(file if file.is_absolute() else folder / file)
        path.file = ""


def CheckWaypointsSource(path: Waypoints, where: str = "path") -> None:
    """Points, or a file of them, not both (and not neither)."""
    if path.points and path.file:
        raise ScenarioError(
            f"{where}: {len(path.points)} points and {where}.file = {path.file!r}; expected one of them"
        )
    if not (path.points or path.file):
        raise ScenarioError(f"{where}.points = []: expected points or {where}.file")


# What a run can do, and what the validation holds every scenario to:
MAX_TICKS = 2_000_000  # duration_max / algorithm_period
MIN_TICKS_PER_PATH = 100  # (lambda_end - lambda_start) / (lambda_dot_d T)
MAX_VECTOR = 1000  # values in one list of numbers (q0, qdot0, qdot_max, ...)
MAX_JOINT_SPEED = 100.0  # rad/s, |qdot0|: no industrial joint comes near it
MIN_ACCURACY = 1e-10  # the plant's integrator: at 1e-15 a run is 17 times slower, at 1e-100 Drake gives up
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")  # a scenario or constraint name: also a file name
_NAME_EXPECTED = (
    "letters, digits, '_', '.' or '-' (at most 100, no path separator), starting with a letter or digit"
)
MAX_SCENARIO_BYTES = 1_000_000  # a scenario file or override: far more than any robot cell needs
MAX_WAYPOINTS_FILE_BYTES = 2_000_000  # a CSV of waypoints: 10,000 points (sm_drake.paths.MAX_WAYPOINTS)


def _LoadTyped(where: str, **kwargs):
    """Drake's ``yaml_load_typed``; any error (YAML syntax, unknown field, wrong type, a key given
    twice, a text over :data:`MAX_SCENARIO_BYTES`) as one line."""
    try:
        text = kwargs["data"] if "data" in kwargs else _ReadBounded(Path(kwargs["filename"]), where)
        if len(text) > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"{where}: {len(text)} bytes; a scenario has at most {MAX_SCENARIO_BYTES}")
        _RejectDuplicateKeys(yaml.compose(text, Loader=yaml.SafeLoader), where)
        return yaml_load_typed(**kwargs)
    except (RuntimeError, ValueError, TypeError, AssertionError, yaml.YAMLError, UnicodeDecodeError) as error:
        if isinstance(error, ScenarioError):
            raise
        hint = _MovedHint(str(error)) if "unknown" in str(error) else ""
        raise ScenarioError(f"{where}: {_one_line(error)}{hint}") from None
    except AttributeError as error:  # Drake's loader, given a scalar or a list where a map goes
        given = _one_line(error).split()[0].strip("'")
        kind = {"int": "number", "float": "number", "str": "text", "bool": "boolean"}.get(given, given)
        raise ScenarioError(
            f"{where}: expected a map of name to value (robot.packages: name -> folder), not a {kind}"
        ) from None


def _ReadBounded(path: Path, where: str) -> str:
    """A scenario file's text, read no further than :data:`MAX_SCENARIO_BYTES` + 1 bytes (a 1 GB file is
    refused without reading it into memory)."""
    with open(path, "rb") as f:
        data = f.read(MAX_SCENARIO_BYTES + 1)
    if len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            f"{where}: over {MAX_SCENARIO_BYTES} bytes; a scenario has at most {MAX_SCENARIO_BYTES}"
        )
    return data.decode()


def _RejectDuplicateKeys(node, where: str, visited: set[int] | None = None) -> None:
    """A YAML mapping that gives a key twice is an error (YAML loaders keep the last silently).

    Each node is looked at once: an alias (``*name``) names a node already seen, so a text of
    aliases of aliases (a "billion laughs") is checked in time linear in its length.
    """
    visited = set() if visited is None else visited
    if id(node) in visited:
        return
    visited.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    raise ScenarioError(
                        f"{where}: line {key.start_mark.line + 1}: key {key.value!r} given twice"
                    )
                seen.add(key.value)
            _RejectDuplicateKeys(value, where, visited)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _RejectDuplicateKeys(item, where, visited)


def _finite(value) -> bool:
    try:
        return bool(math.isfinite(float(value)))
    except (TypeError, ValueError):
        return False


_SHORT = reprlib.Repr()
_SHORT.maxlist, _SHORT.maxstring, _SHORT.maxother = 8, 60, 60


class Checker:
    """The rules a configuration's fields are held to; each raises :class:`ScenarioError` in one line.

    ``path`` names the field as a scenario names it (``speed_auto_regulation.alpha``);
    the ``Check*Config`` functions beside each block take the prefix as ``where``.
    """

    def require(self, path: str, value, ok: bool, expected: str) -> None:
        if not ok:  # a value shown in full would make no one line of a 2-million-element list
            raise ScenarioError(f"{path} = {_SHORT.repr(value)}: expected {expected}")

    def positive(self, path: str, value, unit: str) -> None:
        self.require(path, value, _finite(value) and float(value) > 0, f"a finite number > 0 ({unit})")

    @staticmethod
    def finite(value) -> bool:
        """Whether ``value`` is a finite number (anything else, None or a text, is not)."""
        return _finite(value)

    def number(self, path: str, value, unit: str) -> None:
        self.require(path, value, _finite(value), f"a finite number ({unit})")

    def at_least(self, path: str, value, low: float, expected: str) -> None:
        self.require(path, value, _finite(value) and float(value) >= low, expected)

    def fraction(self, path: str, value, expected: str = "a fraction in [0, 1) of the limit") -> None:
        self.require(path, value, _finite(value) and 0 <= float(value) < 1, expected)

    def vector(self, path: str, value, size: int | None, unit: str, nonzero: bool = False) -> None:
        if isinstance(value, list) and len(value) > MAX_VECTOR:
            self.require(path, value, False, f"at most {MAX_VECTOR} values, not {len(value)}")
        ok = isinstance(value, list) and (size is None or len(value) == size) and len(value) > 0
        ok = ok and all(_finite(x) for x in value)
        if ok and nonzero:
            ok = any(float(x) != 0 for x in value)
        size_text = f"{size} " if size else ""
        what = "non-zero " if nonzero else ""
        self.require(path, value, ok, f"a {what}list of {size_text}finite numbers ({unit})")

    def name(self, path: str, value) -> None:
        self.require(path, value, bool(_NAME.fullmatch(str(value))), _NAME_EXPECTED)

    def bound_factor(self, path: str, value) -> None:
        ok = _finite(value) and (float(value) == 0 or float(value) >= 1)
        self.require(path, value, ok, "0 (the fixed amplitude) or a factor >= 1 on the lower bound")

    def cut_off(self, path: str, alpha, period: float) -> None:
        """Section 6: T << pi/alpha; required here as alpha T <= 0.1 pi."""
        self.positive(path, alpha, "rad/s")
        self.require(
            path,
            alpha,
            float(alpha) * period <= 0.1 * math.pi,
            f"alpha T << pi (at most {0.1 * math.pi / period:.4g} rad/s)",
        )

    def multiple(self, path: str, value, period: float, what: str) -> None:
        """A whole multiple (>= 1) of ``period``, named ``what`` (:func:`ticks_per_sample`'s rule)."""
        self.positive(path, value, "s")
        try:
            ticks_per_sample(float(value), period)
        except (ValueError, OverflowError):
            self.require(path, value, False, f"a whole multiple of {what} = {period} s")


def CheckName(name: str, where: str = "name") -> None:
    """A scenario's name: also the default log's file name."""
    Checker().name(where, name)


def CheckSimulationConfig(sim: SimulationConfig, where: str = "simulation") -> None:
    """The run's periods and durations (the algorithm period every block runs at)."""
    c = Checker()
    c.positive(f"{where}.algorithm_period", sim.algorithm_period, "s")
    T = float(sim.algorithm_period)
    c.positive(f"{where}.duration_max", sim.duration_max, "s")
    c.require(
        f"{where}.duration_max",
        sim.duration_max,
        sim.duration_max / T <= MAX_TICKS,
        f"at most {MAX_TICKS:,} ticks of {where}.algorithm_period = {T:g} s "
        f"(about {MAX_TICKS * 200e-6 / 60:.0f} minutes of computing at 200 us a tick)",
    )
    c.at_least(f"{where}.trap_time", sim.trap_time, 0, "a number >= 0 (s; 0 turns trap detection off)")
    c.require(
        f"{where}.integrator_accuracy",
        sim.integrator_accuracy,
        _finite(sim.integrator_accuracy) and MIN_ACCURACY <= float(sim.integrator_accuracy) < 1,
        f"a number in [{MIN_ACCURACY:g}, 1) (finer asks more of double precision than it holds)",
    )
    schemes = GetIntegrationSchemes()
    c.require(
        f"{where}.integration_scheme",
        sim.integration_scheme,
        sim.integration_scheme in schemes,
        f"one of Drake's integration schemes: {', '.join(schemes)}",
    )
    c.at_least(f"{where}.transient", sim.transient, 0, "a number >= 0 (s)")


def PlantSimulatorConfig(sim: SimulationConfig) -> SimulatorConfig:
    """The Drake ``SimulatorConfig`` a run applies (``ApplySimulatorConfig``): the plant's scheme,
    steps of at most the algorithm period, the accuracy for a scheme that controls its error."""
    return SimulatorConfig(
        integration_scheme=sim.integration_scheme,
        max_step_size=sim.algorithm_period,
        accuracy=sim.integrator_accuracy,
        use_error_control=True,  # Drake's fixed-step schemes ignore it
    )


def CheckRobotConfig(robot: RobotConfig, where: str = "robot") -> None:
    """The robot's fields that need no model (its sizes are checked once the model is loaded)."""
    c = Checker()
    BasePoseTransform(robot.base_pose, f"{where}.base_pose")
    for name, folder in robot.packages.items():
        c.require(
            f"{where}.packages.{name}",
            folder,
            name != "sm_drake",
            "a name of your own (sm_drake is sm-drake's)",
        )
        c.require(
            f"{where}.packages", name, bool(_NAME.fullmatch(str(name))), f"package names of {_NAME_EXPECTED}"
        )
        c.require(f"{where}.packages.{name}", folder, bool(str(folder)), "a folder")
    c.vector(f"{where}.q0", robot.q0, None, "rad")
    c.vector(f"{where}.qdot0", robot.qdot0, None, "rad/s")
    c.vector(f"{where}.tool_axis", robot.tool_axis, 3, "1", nonzero=True)
    c.require(f"{where}.task_joints", robot.task_joints, len(robot.task_joints) > 0, "at least one joint")
    for name in ("task_joints", "characteristic_frames"):
        names = getattr(robot, name)
        c.require(f"{where}.{name}", names, len(set(names)) == len(names), "names given once each")
    c.require(
        f"{where}.qdot0",
        robot.qdot0,
        all(_finite(x) and abs(float(x)) <= MAX_JOINT_SPEED for x in robot.qdot0),
        f"speeds of at most {MAX_JOINT_SPEED:g} rad/s",
    )


def BasePoseTransform(pose: BasePose, where: str = "robot.base_pose") -> RigidTransform:
    """``pose`` as Drake's ``RigidTransform`` (the rigid motion of the model as its file writes it, m, rad).

    Raises:
        ScenarioError: ``translation`` or ``rpy`` is not 3 finite numbers.
    """
    c = Checker()
    c.vector(f"{where}.translation", pose.translation, 3, "m")
    c.vector(f"{where}.rpy", pose.rpy, 3, "rad")
    return RigidTransform(
        RollPitchYaw(np.asarray(pose.rpy, dtype=float)), np.asarray(pose.translation, dtype=float)
    )


def CheckLimitsConfig(limits: LimitsConfig, where: str = "limits") -> None:
    """The speed limits' values (their count against the robot: :func:`JointSpeedLimits`)."""
    c = Checker()
    c.positive(f"{where}.p_dot_max", limits.p_dot_max, "m/s")
    c.vector(f"{where}.qdot_max", limits.qdot_max, None, "rad/s")
    for i, value in enumerate(limits.qdot_max):
        c.positive(f"{where}.qdot_max[{i}]", value, "rad/s")


def JointSpeedLimits(limits: LimitsConfig, num_velocities: int, where: str = "limits") -> np.ndarray:
    """``limits.qdot_max`` for every velocity of the robot, rad/s: the one place it is read.

    Raises:
        ScenarioError: a bad value, or neither one speed nor one per velocity.
    """
    CheckLimitsConfig(limits, where)
    qdot_max = np.asarray(limits.qdot_max, dtype=float)
    Checker().require(
        f"{where}.qdot_max",
        limits.qdot_max,
        qdot_max.size in (1, num_velocities),
        f"one speed, or {num_velocities}, one per velocity of the robot (rad/s)",
    )
    return np.broadcast_to(qdot_max.ravel(), (num_velocities,)).copy()
