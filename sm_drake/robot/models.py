"""Robot models shipped with sm-drake and how to load them into Drake.

The models live in the ``models/`` directory of the repository, registered as
the package ``sm_drake`` (``models/package.xml``), so they load by URL::

    from pydrake.multibody.plant import MultibodyPlant
    from sm_drake.robot.models import AddModel, PUMA560_URL

    plant = MultibodyPlant(time_step=0.0)
    puma = AddModel(plant, PUMA560_URL)
    plant.Finalize()

Any URDF, SDFormat or MJCF file path, or a ``package://`` URL, loads the same
way; a missing or malformed file raises :class:`ModelError` with one line
naming the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from sm_drake.scenario import (  # the paper's robot: the scenario's defaults, here for the model's users
    PUMA560_CHARACTERISTIC_FRAMES,
    PUMA560_NOZZLE_FRAME,
    PUMA560_TASK_JOINTS,
    PUMA560_TCP_FRAME,
    PUMA560_URL,
)

__all__ = [
    "PUMA560_CHARACTERISTIC_FRAMES",
    "PUMA560_NOZZLE_FRAME",
    "PUMA560_POSES_URL",
    "PUMA560_TASK_JOINTS",
    "PUMA560_TCP_FRAME",
    "PUMA560_URL",
    "AddModel",
    "ConfigureParser",
    "LoadNamedPoses",
    "MakePlant",
    "ModelError",
    "models_dir",
    "resolve",
]

PACKAGE_NAME = "sm_drake"
PUMA560_POSES_URL = "package://sm_drake/puma560/poses.yaml"


class ModelError(RuntimeError):
    """A robot model, or a named thing in it, could not be loaded."""


def models_dir() -> Path:
    """The directory holding ``package.xml`` of the ``sm_drake`` models.

    In a source checkout or an editable install it is ``<repo>/models``; a
    built wheel carries it as ``sm_drake/models``.
    """
    package = Path(__file__).resolve().parent.parent  # sm_drake/
    for candidate in (package / "models", package.parent / "models"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise ModelError(f"the sm_drake models directory (with package.xml) is missing next to {package}")


def ConfigureParser(parser: Parser) -> Parser:
    """Registers the ``sm_drake`` package with ``parser`` and makes it strict.

    Strict parsing turns Drake's model warnings (for example an unknown
    element, or a massless link replaced by a default one) into errors.
    """
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))
    parser.SetStrictParsing()
    return parser


def resolve(source: str | Path) -> Path:
    """The file behind ``source``: a ``package://`` URL or a file path.

    Raises:
        ModelError: the package is unknown or the file does not exist.
    """
    text = str(source)
    if text.startswith("package://"):
        package, _, relative = text.removeprefix("package://").partition("/")
        if package != PACKAGE_NAME:
            raise ModelError(f"unknown package in {text!r}: expected package://{PACKAGE_NAME}/...")
        path = models_dir() / relative
    else:
        path = Path(text)
    if not path.is_file():
        raise ModelError(f"model file not found: {text}")
    return path


def AddModel(plant: MultibodyPlant, source: str | Path = PUMA560_URL) -> ModelInstanceIndex:
    """Adds the one model in ``source`` (URL or path) to an unfinalized plant.

    Raises:
        ModelError: the file is missing, malformed, or holds no single model.
    """
    path = resolve(source)
    parser = ConfigureParser(Parser(plant))
    try:
        instances = parser.AddModels(str(path))
    except RuntimeError as error:
        # Drake's parse errors are one line, "<file>:<line>: error: <what>".
        message = str(error).strip().splitlines()[0]
        raise ModelError(f"cannot load robot model {source}: {message}") from None
    if len(instances) != 1:
        raise ModelError(f"{source} holds {len(instances)} models; expected exactly one robot")
    (instance,) = instances
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    if not any(joint.num_velocities() > 0 for joint in joints):
        raise ModelError(f"{source} has no movable joints; expected a robot")
    return instance


def MakePlant(
    source: str | Path = PUMA560_URL, time_step: float = 0.0
) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """A finalized MultibodyPlant holding only the robot in ``source``.

    Used for the controller's own model (kinematics, inverse dynamics); the
    simulated robot is added to a diagram's plant with :func:`AddModel`.
    """
    plant = MultibodyPlant(time_step=time_step)
    instance = AddModel(plant, source)
    plant.Finalize()
    return plant, instance


def LoadNamedPoses(source: str | Path = PUMA560_POSES_URL) -> dict[str, np.ndarray]:
    """Named configurations (name -> joint angles, rad) from a poses YAML file.

    Raises:
        ModelError: the file is missing or is not a map of name to a list of
            numbers of one length.
    """
    path = resolve(source)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ModelError(f"{source}: not valid YAML ({error.problem})") from None
    if not isinstance(data, dict) or not data:
        raise ModelError(f"{source}: expected a map of pose name to joint angles")
    poses: dict[str, np.ndarray] = {}
    for name, values in data.items():
        try:
            q = np.array(values, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"{source}: pose {name!r} is not a list of numbers") from None
        if q.ndim != 1 or not np.all(np.isfinite(q)):
            raise ModelError(f"{source}: pose {name!r} is not a list of finite numbers")
        poses[str(name)] = q
    lengths = {len(q) for q in poses.values()}
    if len(lengths) != 1:
        raise ModelError(f"{source}: poses have different lengths {sorted(lengths)}")
    return poses
