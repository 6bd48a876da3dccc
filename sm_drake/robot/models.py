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

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, QuaternionFloatingJoint, RpyFloatingJoint, WeldJoint

from sm_drake.errors import SmDrakeError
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
    "RobotBaseBody",
    "RobotBasePose",
    "models_dir",
    "resolve",
]

PACKAGE_NAME = "sm_drake"
PUMA560_POSES_URL = "package://sm_drake/puma560/poses.yaml"


class ModelError(SmDrakeError, RuntimeError):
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


def ConfigureParser(
    parser: Parser, packages: Mapping[str, str | Path] | None = None, model_file: str | Path | None = None
) -> Parser:
    """Registers the packages a model needs with ``parser`` and makes it strict.

    The packages: ``sm_drake`` (the shipped models), then ``packages`` (name ->
    folder, the scenario's ``robot.packages``), then every ``package.xml`` in
    the folders at and above ``model_file`` (a ROS-style package finds its own
    meshes), a name already registered keeping its folder. Strict parsing
    turns Drake's model warnings (for example an unknown element) into errors.

    Raises:
        ModelError: a package's folder does not exist, or a name is given two folders.
    """
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))
    for name, folder in (packages or {}).items():
        path = Path(folder)
        if not path.is_dir():
            raise ModelError(f"robot.packages.{name} = {str(folder)!r}: expected a folder; it is not one")
        if package_map.Contains(name):
            if Path(package_map.GetPath(name)).resolve() != path.resolve():
                raise ModelError(
                    f"robot.packages.{name} = {str(folder)!r}: package {name!r} is "
                    f"{package_map.GetPath(name)} already"
                )
            continue
        package_map.Add(name, str(path))
    if model_file is not None:
        for folder in Path(model_file).resolve().parents:
            xml = folder / "package.xml"
            if xml.is_file():
                name = _PackageXmlName(xml)
                if name and not package_map.Contains(name):
                    try:
                        package_map.AddPackageXml(str(xml))
                    except RuntimeError as error:
                        raise ModelError(f"cannot read {xml}: {str(error).strip().splitlines()[0]}") from None
    parser.SetStrictParsing()
    return parser


def _PackageXmlName(xml: Path) -> str | None:
    """The ``<name>`` of a ROS ``package.xml``, or None if it has none."""
    match = re.search(r"<name>\s*([^<\s]+)\s*</name>", xml.read_text(errors="replace"))
    return match.group(1) if match else None


def resolve(source: str | Path, packages: Mapping[str, str | Path] | None = None) -> Path:
    """The file behind ``source``: a ``package://`` URL or a file path.

    A URL's package is ``sm_drake`` or one of ``packages`` (name -> folder).

    Raises:
        ModelError: the package is unknown or the file does not exist.
    """
    text = str(source)
    if text.startswith("package://"):
        package, _, relative = text.removeprefix("package://").partition("/")
        folders = {PACKAGE_NAME: models_dir(), **{k: Path(v) for k, v in (packages or {}).items()}}
        if package not in folders:
            known = ", ".join(f"package://{name}/..." for name in folders)
            raise ModelError(f"unknown package in {text!r}: expected one of {known} (robot.packages)")
        path = folders[package] / relative
    else:
        path = Path(text)
    if not path.is_file():
        shown = text if text.isprintable() else repr(text)  # a NUL or a newline written as an escape
        raise ModelError(f"model file not found: {shown}")
    return path


def AddModel(
    plant: MultibodyPlant,
    source: str | Path = PUMA560_URL,
    *,
    packages: Mapping[str, str | Path] | None = None,
    base_pose: RigidTransform | None = None,
    X_WB: RigidTransform | None = None,
) -> ModelInstanceIndex:
    """Adds the one model in ``source`` (URL or path) to an unfinalized plant, its base welded to the world.

    Args:
        packages: package name -> folder, for ``package://`` URLs of the model
            and its meshes (:func:`ConfigureParser`).
        base_pose: the model as its file writes it, moved by this rigid
            transform of the world (m, rad); None or the identity: where the
            file puts it.
        X_WB: instead, the pose in the world its base body must have (m, rad):
            how the controller's model copies the robot of a plant of yours.

    A model whose file welds its base to ``world`` (the PUMA's ``base_weld``)
    keeps that weld, moved; a model with a free base gets a weld named
    ``world_weld`` from the world to its base body (the scheme drives fixed
    bases only), at ``base_pose`` or ``X_WB``.

    Raises:
        ModelError: the file is missing, malformed, or holds no single model,
            or its base cannot be placed.
    """
    path = resolve(source, packages)
    parser = ConfigureParser(Parser(plant), packages, path)
    try:
        instances = parser.AddModels(str(path))
    except RuntimeError as error:
        # Drake's parse errors are one line, "<file>:<line>: error: <what>".
        message = str(error).strip().splitlines()[0]
        if "unknown package" in message:
            message += "; name its folder in robot.packages (name: folder), or put a package.xml in it"
        raise ModelError(f"cannot load robot model {source}: {message}") from None
    if len(instances) != 1:
        raise ModelError(f"{source} holds {len(instances)} models; expected exactly one robot")
    (instance,) = instances
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(instance)]
    if not any(joint.num_velocities() > 0 for joint in joints):
        raise ModelError(f"{source} has no movable joints; expected a robot")
    _PlaceBase(plant, instance, source, base_pose, X_WB)
    return instance


def RobotBaseBody(plant: MultibodyPlant, instance: ModelInstanceIndex):
    """The base body of the robot ``instance``: its one body no joint of the instance moves it from.

    Raises:
        ModelError: the instance has no such body, or more than one.
    """
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
    inboard = set()
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.parent_body().model_instance() == instance:
            inboard.add(int(joint.child_body().index()))
    roots = [body for body in bodies if int(body.index()) not in inboard]
    if len(roots) != 1:
        names = ", ".join(body.name() for body in roots) or "none"
        model = plant.GetModelInstanceName(instance)
        raise ModelError(f"model {model!r} has {len(roots)} base bodies ({names}); expected one robot arm")
    return roots[0]


# Joints from the world that are not the first joint of a fixed-base robot.
_NOT_ROBOT_JOINTS = (WeldJoint.kTypeName, QuaternionFloatingJoint.kTypeName, RpyFloatingJoint.kTypeName)


def _WorldJoint(plant: MultibodyPlant, body):
    """The joint from the world body to ``body``, or None."""
    world = plant.world_body().index()
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        if joint.child_body().index() == body.index() and joint.parent_body().index() == world:
            return joint
    return None


def _WeldPose(joint) -> RigidTransform:
    """X_PC of a weld joint: its child body's pose in its parent body."""
    X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
    X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
    return X_PF @ joint.X_FM() @ X_CM.inverse()


def _PlaceBase(
    plant, instance, source, base_pose: RigidTransform | None, X_WB: RigidTransform | None
) -> None:
    """Welds the model's base body to the world where ``base_pose`` or ``X_WB`` says (:func:`AddModel`)."""
    moved = base_pose is not None and not base_pose.IsExactlyIdentity()
    base = RobotBaseBody(plant, instance)
    joint = _WorldJoint(plant, base)
    if joint is None:  # a free base: Drake would give it a floating joint at Finalize
        X_file = plant.GetDefaultFloatingBaseBodyPose(base)  # an SDFormat <pose>; a URDF: the identity
        target = (
            X_WB if X_WB is not None else (base_pose if base_pose is not None else RigidTransform()) @ X_file
        )
        plant.AddJoint(WeldJoint("world_weld", plant.world_frame(), base.body_frame(), target))
        return
    if X_WB is None and not moved:
        return  # where the file puts it, untouched: the paper's PUMA bit for bit
    if joint.type_name() != WeldJoint.kTypeName:
        raise ModelError(
            f"{source}: its first joint {joint.name()!r} moves {base.name()!r} from the world itself; "
            "to place the robot (robot.base_pose), give it a base link welded to world"
        )
    target = X_WB if X_WB is not None else base_pose @ _WeldPose(joint)
    name = joint.name()
    plant.RemoveJoint(joint)
    plant.AddJoint(WeldJoint(name, plant.world_frame(), base.body_frame(), target))


def RobotBasePose(plant: MultibodyPlant, instance: ModelInstanceIndex) -> RigidTransform | None:
    """X_WB: the pose in the world of the robot's base body in a finalized ``plant`` (m, rad).

    None for a robot without a base body, its first joint moving from the world itself.

    Raises:
        ModelError: the base body is not welded to the world (a robot on a
            moving base, or a floating one): the scheme drives fixed bases.
    """
    base = RobotBaseBody(plant, instance)
    welded = {int(body.index()) for body in plant.GetBodiesWeldedTo(plant.world_body())}
    first = _WorldJoint(plant, base)
    if first is not None and first.type_name() not in _NOT_ROBOT_JOINTS:
        return None  # the robot's own first joint moves from the world
    if int(base.index()) not in welded:
        model = plant.GetModelInstanceName(instance)
        raise ModelError(
            f"the base body {base.name()!r} of {model!r} is not welded to the world; the scheme drives a "
            "robot on a fixed base"
        )
    return plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), base)


def MakePlant(
    source: str | Path = PUMA560_URL,
    time_step: float = 0.0,
    *,
    packages: Mapping[str, str | Path] | None = None,
    base_pose: RigidTransform | None = None,
    X_WB: RigidTransform | None = None,
) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """A finalized MultibodyPlant holding only the robot in ``source`` (placed as :func:`AddModel` says).

    Used for the controller's own model (kinematics, inverse dynamics); the
    simulated robot is added to a diagram's plant with :func:`AddModel`.
    """
    plant = MultibodyPlant(time_step=time_step)
    instance = AddModel(plant, source, packages=packages, base_pose=base_pose, X_WB=X_WB)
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
