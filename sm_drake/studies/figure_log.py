"""What the paper's figures read of an MCAP log (:func:`ReadLog`): the signals, the constraints'
names, the scenario, and the robot's frames at t = 0 from /tf."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from sm_drake.log.mcap_reader import LogReadError, ReadSignalLog
from sm_drake.scenario import ParseScenario, Scenario, ScenarioError


@dataclass
class Log:
    """What a figure needs, from one MCAP log."""

    t: dict[str, np.ndarray]  # topic -> message times, s
    channels: dict[str, dict[str, np.ndarray]]  # topic -> field -> (messages, ...) array
    constraints: dict[str, list[str]]  # block -> constraint names in array order
    scenario: Scenario
    robot_points_t0: dict[str, np.ndarray]  # frame -> world position at t = 0 (from /tf)
    robot_bodies: list[str]  # the robot's bodies in /tf (its frames but the nozzle and the tcp), in order
    derived: dict = field(default_factory=dict)  # what the claims compute from it, once


# The channels the figures and their claims draw on (the rest of a log is not read), and an open-loop
# replay's, to say that its log is not one to draw.
TOPICS = [
    "/path_source",
    "/speed_auto_regulation",
    "/path_conditioning",
    "/kinematic_controller",
    "/redundancy_resolution",
    "/joint_controller",
    "/robot",
    "/plan_player",
]


def ReadLog(path: str | Path) -> Log:
    """Reads what the figures draw of an sm-drake MCAP log (its :data:`TOPICS`, CRCs checked).

    Raises:
        LogReadError: not a readable sm-drake log.
    """
    path = Path(path)
    log = ReadSignalLog(path, TOPICS)
    metadata, times = log.metadata, log.times
    channels = dict(log.channels)
    for topic, messages in log.messages.items():  # a log of JSON channels (docs/log.md)
        try:
            channels[topic] = {name: np.array([m[name] for m in messages], float) for name in messages[0]}
        except (KeyError, TypeError, ValueError):
            raise LogReadError(f"{path}: {topic} holds messages of different fields or sizes") from None
    first_tf = None
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            if "/tf" in {c.topic for c in reader.get_summary().channels.values()}:
                for _, _, _, decoded in reader.iter_decoded_messages(topics=["/tf"]):
                    first_tf = decoded
                    break
    except Exception as error:  # read once already: only the protobuf decoding can fail here
        raise LogReadError(f"{path}: /tf does not decode ({type(error).__name__}: {error})") from None
    if "/plan_player" in channels:
        raise LogReadError(f"{path}: an open-loop replay's log has none of the scheme's signals to draw")
    if "constraints" not in metadata or "scenario" not in metadata or "/path_source" not in channels:
        raise LogReadError(f"{path}: not an sm-drake log (no constraints/scenario metadata or /path_source)")
    try:
        scenario = ParseScenario(metadata["scenario"]["yaml"], f"{path}: its scenario")
    except ScenarioError as error:  # a log of another version, or edited by hand
        raise LogReadError(str(error)) from None
    constraints = {
        block: names.split(",") if names else [] for block, names in metadata["constraints"].items()
    }
    named = {scenario.spray_gun.nozzle_frame, scenario.robot.tcp_frame}  # the rest of /tf: the bodies
    return Log(
        t={topic: ts / 1e9 for topic, ts in times.items()},
        channels=channels,
        constraints=constraints,
        scenario=scenario,
        robot_points_t0=_tf_positions(first_tf) if first_tf is not None else {},
        robot_bodies=[t.child_frame_id for t in first_tf.transforms if t.child_frame_id not in named]
        if first_tf is not None
        else [],
    )


def _tf_positions(message) -> dict[str, np.ndarray]:
    """World positions of every frame in one FrameTransforms message (chained to world)."""
    parent = {}
    for transform in message.transforms:
        q = transform.rotation
        R = _rotation(q.w, q.x, q.y, q.z)
        p = np.array([transform.translation.x, transform.translation.y, transform.translation.z])
        parent[transform.child_frame_id] = (transform.parent_frame_id, R, p)

    def world(frame):
        if frame == "world":
            return np.eye(3), np.zeros(3)
        up, R, p = parent[frame]
        R_up, p_up = world(up)
        return R_up @ R, R_up @ p + p_up

    return {frame: world(frame)[1] for frame in parent}


def _rotation(w, x, y, z) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def TcpSpeed(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """The tracked point's speed from its sampled positions (the sensors update every T_R)."""
    t, p = log.t["/kinematic_controller"], log.channels["/kinematic_controller"]["p"]
    period = log.scenario.joint_controller.period
    step = max(1, round(period / log.scenario.simulation.algorithm_period))
    return t[::step][1:], np.linalg.norm(np.diff(p[::step], axis=0), axis=1) / period
