"""Scenarios: every value of a run, as typed dataclasses, and the rules they are held to.

The dataclasses (``config``), the ``Checker`` the blocks check their sections
with (``checker``), the checks of the sections no block owns (``rules``), YAML
text (``parse``), ``--set`` overrides (``overrides``) and waypoints files
(``waypoints``). The package hands on their public names:
``from sm_drake.scenario import Scenario, Checker``. Loading a scenario file,
which for another robot reads its model, is :mod:`sm_drake.load`.
"""

from sm_drake.scenario.checker import MAX_VECTOR, ArgumentError, Checker, FieldPaths
from sm_drake.scenario.config import (
    ALGORITHM_PERIOD_S,
    DEFAULT_SCENARIO,
    PUMA560_CHARACTERISTIC_FRAMES,
    PUMA560_NOZZLE_FRAME,
    PUMA560_TASK_JOINTS,
    PUMA560_TCP_FRAME,
    PUMA560_URL,
    ROBOT_PERIOD_S,
    BasePose,
    Canvas,
    Flower,
    JointControllerConfig,
    JointRange,
    KinematicControllerConfig,
    LimitsConfig,
    Panel,
    PathConditioningConfig,
    PerturbationConfig,
    Plane,
    PointPlane,
    Raster,
    RedundancyResolutionConfig,
    RobotConfig,
    Scenario,
    ScenarioError,
    ScenarioNote,
    ScenarioWarning,
    SimulationConfig,
    SpeedAutoRegulationConfig,
    SprayGunConfig,
    ToolOrientation,
    Walls,
    Waypoints,
    ticks_per_sample,
)
from sm_drake.scenario.overrides import apply_override
from sm_drake.scenario.parse import MAX_SCENARIO_BYTES, MOVED_TO_LIMITS, DumpScenario, ParseScenario
from sm_drake.scenario.rules import (
    MAX_JOINT_SPEED,
    MAX_TICKS,
    MIN_ACCURACY,
    MIN_TICKS_PER_PATH,
    BasePoseTransform,
    CheckLimitsConfig,
    CheckName,
    CheckRobotConfig,
    CheckSimulationConfig,
    JointSpeedLimits,
    PlantSimulatorConfig,
)
from sm_drake.scenario.waypoints import MAX_WAYPOINTS_FILE_BYTES, CheckWaypointsSource, ReadWaypointsFile
