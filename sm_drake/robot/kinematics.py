"""Robot kinematics for the sliding-mode algorithms, computed by MultibodyPlant.

:class:`RobotKinematics` answers, for one configuration q at a time, what the
paper's algorithms need from the robot (Sections 2, 5 and 7):

========================  ==========  =========================================
quantity                  shape       paper
========================  ==========  =========================================
``tcp_position()``        (3,)        p = l(q), the tracked point, eq. (1)
``tcp_jacobian()``        (3, n)      J(q), eq. (2), over the n task joints
``tcp_velocity()``        (3,)        J(q) qdot, the tracked point's velocity
``point_positions()``     (k, 3)      characteristic points p_1..p_k, 5.1
``point_jacobians()``     (k, 3, n)   their Jacobians, for sigma_RR,pie/pif
``tool_axis()``           (3,)        unit spray-gun axis in world
``beta()``                scalar      angle to the canvas normal, eq. (39)
``beta_gradient()``       (n,)        d beta / d q over the task joints
``point_bias_``           (k, 3)      (dJ_i/dt) qdot: qdot^T H qdot of the
``accelerations()``                   points, for bound (31)
``beta_curvature()``      scalar      qdot^T H_beta qdot, for bound (31)
========================  ==========  =========================================

All quantities are in the world frame W, in metres and radians. It keeps one
plant context of its own (set it with :meth:`RobotKinematics.set_positions`
or :meth:`RobotKinematics.set_state`), so it can sit inside any LeafSystem
without touching the diagram's context. Every quantity is cached until the
state changes, and returned read-only; setting the state it already has
changes nothing, so blocks that read one held sensor sample share the work.

It is robot-agnostic: the plant, the tracked frame, the characteristic
frames, the tool axis and the task joints are all arguments. For the PUMA-560
of Section 7 use :meth:`RobotKinematics.Puma560`.

The redundancy resolution's linear algebra of eq. (5) (J+, N, a null-space
basis) is :mod:`sm_drake.robot.null_space`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    JacobianWrtVariable,
    JointIndex,
    ModelInstanceIndex,
)

from sm_drake import kernels
from sm_drake.robot.models import (
    PUMA560_CHARACTERISTIC_FRAMES,
    PUMA560_TASK_JOINTS,
    PUMA560_TCP_FRAME,
    PUMA560_URL,
    MakePlant,
    ModelError,
)


@dataclass(frozen=True)
class _BodyPoints:
    """Points fixed to one body, expressed in that body's frame B."""

    frame_B: Frame
    p_BP: np.ndarray  # (3, N), F-contiguous for Drake
    rows: slice | np.ndarray  # where these points go in the output arrays


def FindFrame(plant: MultibodyPlant, instance: ModelInstanceIndex, name: str) -> Frame:
    """The frame ``name`` of the model ``instance``; ModelError naming the frames it has."""
    if plant.HasFrameNamed(name, instance):
        return plant.GetFrameByName(name, instance)
    known = sorted(
        {plant.get_frame(i).name() for i in plant.GetFrameIndices(instance)} - {""},
    )
    model = plant.GetModelInstanceName(instance)
    raise ModelError(f"unknown frame {name!r} in model {model!r}; known frames: {', '.join(known)}")


class RobotKinematics:
    """Kinematics of one robot model in a finalized MultibodyPlant.

    Args:
        plant: a finalized plant holding the robot (it may hold more models).
        instance: the robot's model instance in ``plant``.
        tcp_frame: the frame whose origin is the tracked point p.
        characteristic_frames: frames whose origins are the characteristic
            points p_1..p_k of Section 5.1, in that order.
        task_joints: names of the joints whose velocities form the columns
            of every Jacobian, in order (n of them); joints not listed are
            held still by the task.
        tool_frame: the frame carrying the tool axis (default ``tcp_frame``).
        tool_axis: the tool axis, a vector in ``tool_frame`` (normalised).
        canvas_normal: the canvas normal n in world; beta is the angle
            between the tool axis and n (normalised).

    Raises:
        ModelError: a frame or joint name is not in the model.
        ValueError: an axis is zero or not finite.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        instance: ModelInstanceIndex,
        *,
        tcp_frame: str,
        characteristic_frames: Sequence[str] = (),
        task_joints: Sequence[str],
        tool_frame: str | None = None,
        tool_axis: Sequence[float] = (0.0, 0.0, 1.0),
        canvas_normal: Sequence[float] = (1.0, 0.0, 0.0),
    ):
        if not plant.is_finalized():
            raise ValueError("RobotKinematics needs a finalized MultibodyPlant")
        self._plant = plant
        self._instance = instance
        self._context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        self._nq = plant.num_positions(instance)
        self._nv = plant.num_velocities(instance)
        self._zero_v = np.zeros(self._nv)
        self._v_task = np.zeros(self._nv)  # v over the task joints, 0 elsewhere
        self._key = None  # the bytes of the (q, v) last set
        self.version = 0  # how many times the state changed
        # Results at the current state, cleared by set_state: several
        # constraints read the same point Jacobians within one tick.
        self._cache: dict[str, np.ndarray | float] = {}

        self._tcp = FindFrame(plant, instance, tcp_frame)
        self._tool = FindFrame(plant, instance, tool_frame or tcp_frame)
        self._tool_axis_T = _unit(tool_axis, "tool_axis")
        self.canvas_normal = CanvasNormal(canvas_normal)  # beta's when a caller gives none
        self.characteristic_frames = tuple(characteristic_frames)
        self.task_joints = tuple(task_joints)

        # Columns of the task joints in the plant's full velocity vector (for
        # Jacobians) and in the robot's own position and velocity vectors.
        instance_v = plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities()))
        instance_q = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions()))
        plant_columns, velocity_columns, position_columns = [], [], []
        for name in self.task_joints:
            if not plant.HasJointNamed(name, instance):
                model = plant.GetModelInstanceName(instance)
                raise ModelError(f"unknown joint {name!r} in model {model!r}")
            joint = plant.GetJointByName(name, instance)
            if joint.num_velocities() != 1 or joint.num_positions() != 1:
                raise ModelError(f"task joint {name!r} is not a one-degree-of-freedom joint")
            plant_columns.append(joint.velocity_start())
            velocity_columns.append(int(np.flatnonzero(instance_v == joint.velocity_start())[0]))
            position_columns.append(int(np.flatnonzero(instance_q == joint.position_start())[0]))
        self._plant_columns = _rows(plant_columns)
        self._columns = _rows(velocity_columns)
        self._position_columns = _rows(position_columns)
        self.n = len(plant_columns)

        # Group the characteristic points by body: one Drake call per body.
        frames = [FindFrame(plant, instance, name) for name in self.characteristic_frames]
        self.k = len(frames)
        groups: dict[str, list[tuple[int, np.ndarray]]] = {}
        body_frames: dict[str, Frame] = {}
        for row, frame in enumerate(frames):
            body_frames[frame.body().name()] = frame.body().body_frame()
            p_BP = frame.GetFixedPoseInBodyFrame().translation()
            groups.setdefault(frame.body().name(), []).append((row, p_BP))
        self._groups = [
            _BodyPoints(
                frame_B=body_frames[body],
                p_BP=np.asfortranarray(np.column_stack([p for _, p in members])),
                rows=_rows([row for row, _ in members]),
            )
            for body, members in groups.items()
        ]

        # The compiled kinematics of the joint tree (tcp, tool, then the characteristic frames), or
        # None: Drake's, one call per quantity (the reference the compiled one is tested against).
        self._kernel = kernels.Compiled()
        self._kernel_params = None
        if self._kernel is not None:
            self._kernel_params = kernels.KinematicsParams(
                plant, instance, [self._tcp, self._tool, *frames], plant_columns
            )
            if self._kernel_params is None:
                self._kernel = None
            self._kernel_views = kernels.KinematicsViews(2 + self.k, self.n)
            self._kernel_size = kernels.KinematicsOut(2 + self.k, self.n)
        self._q = plant.GetPositions(self._context, instance)
        self._stale = False

    @classmethod
    def Puma560(cls, source: str = PUMA560_URL, **overrides) -> RobotKinematics:
        """Kinematics of the paper's PUMA-560 with spray gun (Section 7).

        Tracked point ``tcp`` (0.45 m from the wrist centre on joint 6's
        axis), characteristic points p1..p6 = ``link1_end``, ``link2_end``,
        ``link3_end``, ``wrist_centre``, ``flange``, ``nozzle``, task joints
        1-5, tool axis z of ``tcp``, canvas normal +x.
        """
        plant, instance = MakePlant(source)
        arguments = dict(
            tcp_frame=PUMA560_TCP_FRAME,
            characteristic_frames=PUMA560_CHARACTERISTIC_FRAMES,
            task_joints=PUMA560_TASK_JOINTS,
        )
        arguments.update(overrides)
        kinematics = cls(plant, instance, **arguments)
        kinematics._owned_plant = plant  # keep the plant alive with its context
        return kinematics

    @property
    def plant(self) -> MultibodyPlant:
        return self._plant

    @property
    def num_positions(self) -> int:
        """Number of the robot's generalized positions (the length of q)."""
        return self._nq

    @property
    def num_velocities(self) -> int:
        """Number of the robot's generalized velocities (the length of qdot)."""
        return self._nv

    @property
    def task_velocity_indices(self) -> slice | np.ndarray:
        """Where the task joints are in the robot's velocity vector."""
        return self._columns

    def set_positions(self, q: np.ndarray) -> None:
        """Sets the configuration q (all of the robot's positions, rad); velocities become 0."""
        self.set_state(q, self._zero_v)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Sets q (rad) and the joint velocities v (rad/s) of the robot, all of its joints.

        Velocities only matter for the bias terms (``point_bias_accelerations``,
        ``beta_curvature``) and ``tcp_velocity``; only the task joints'
        velocities are kept, so those terms are along the task-joint velocities.
        Setting the state it already has keeps every computed quantity (the
        sensors hold a sample for 10 ticks); :attr:`version` counts the changes,
        so a user can memo what it derives from them.
        """
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        key = q.tobytes() + v.tobytes()  # an exact comparison, far cheaper than np.array_equal
        if key == self._key:
            return
        self._v_task[self._columns] = v[self._columns]
        self._q = q.copy()
        self._stale = True  # the plant's context, set when a Drake call needs it
        if self._kernel is None:
            self._sync()
        self._cache.clear()
        self._key = key
        self.version += 1

    def _sync(self) -> None:
        """Sets the plant's context to the state last set (the compiled kinematics does not need it)."""
        if self._stale:
            self._plant.SetPositions(self._context, self._instance, self._q)
            self._plant.SetVelocities(self._context, self._instance, self._v_task)
            self._stale = False

    def reach(self) -> tuple[np.ndarray, float]:
        """(o, r): the tracked point is never farther than r (m) from o, the first moving joint's origin
        in world (m), in any configuration.

        r sums the fixed distances between the origins of the moving joints on
        the chain from the world to the tcp, and the tcp (the joints of a
        revolute, universal or ball joint stay together), plus each prismatic
        joint's travel; a joint of another kind, or an unlimited prismatic
        joint, makes r infinite.
        """
        plant, world = self._plant, self._plant.world_body().index()
        joint_of_child = {}
        for index in map(JointIndex, range(plant.num_joints())):
            if plant.has_joint(index):  # a removed joint (a base weld moved) keeps its index
                joint = plant.get_joint(index)
                joint_of_child[joint.child_body().index()] = joint
        chain, body = [], self._tcp.body().index()
        while body != world and body in joint_of_child:
            joint = joint_of_child[body]
            if joint.num_velocities() > 0:
                chain.append(joint)
            body = joint.parent_body().index()
        chain.reverse()
        self._sync()
        points = [joint.frame_on_child().CalcPoseInWorld(self._context).translation() for joint in chain]
        points.append(self.tcp_position())
        radius = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        for joint in chain:
            kind = joint.type_name()
            if kind == "prismatic":
                radius += float(joint.position_upper_limits()[0] - joint.position_lower_limits()[0])
            elif kind not in ("revolute", "universal", "ball"):
                radius = math.inf
        return np.array(points[0]), radius

    def _compiled(self, key: str):
        """``key``'s quantity from the compiled kinematics: one call per state computes them all, and
        each is a view of its output made when first asked for."""
        out = self._cache.get("compiled")
        if out is None:
            out = np.empty(self._kernel_size)
            self._kernel.kinematics(self._kernel_params, self._q, self._v_task, out)
            out.flags.writeable = False
            self._cache["compiled"] = out
        value = self._cache.get(key)
        if value is None:
            part, shape = self._kernel_views[key]
            value = out[part].reshape(shape)
            if key == "a":  # the tool's rotation, then its axis
                value = _read_only(value @ self._tool_axis_T)
            self._cache[key] = value
        return value

    def forget(self) -> None:
        """Drops the memo: the next ``set_state`` computes everything again (for benchmarks)."""
        self._key = None

    def task_positions(self) -> np.ndarray:
        """q over the task joints, (n,), rad."""
        return self._q[self._position_columns].copy()

    def task_velocities(self) -> np.ndarray:
        """qdot over the task joints, (n,), rad/s (as given to ``set_state``)."""
        return self._v_task[self._columns].copy()

    def tcp_position(self) -> np.ndarray:
        """p = l(q): the tracked point in world, (3,), m."""
        p = self._cache.get("p")
        if p is None and self._kernel is not None:
            return self._compiled("p")
        if p is None:
            p = self._cache["p"] = _read_only(self._tcp.CalcPoseInWorld(self._context).translation())
        return p

    def tcp_velocity(self) -> np.ndarray:
        """J(q) qdot over the task joints: the tracked point's velocity, (3,), m/s."""
        p_dot = self._cache.get("p_dot")
        if p_dot is None and self._kernel is not None:
            return self._compiled("p_dot")
        if p_dot is None:
            p_dot = self._cache["p_dot"] = _read_only(self.tcp_jacobian() @ self.task_velocities())
        return p_dot

    def tcp_velocities(self, q_rows: np.ndarray, qdot_rows: np.ndarray) -> np.ndarray:
        """``tcp_velocity`` at each row of (q, qdot): (rows, 3), m/s, in one compiled pass where the
        kinematics is compiled (its state then stays as it was; else it is left at the last row)."""
        q_rows = np.ascontiguousarray(q_rows, dtype=float).reshape(len(q_rows), self.num_positions)
        qdot_rows = np.asarray(qdot_rows, dtype=float).reshape(len(q_rows), self.num_velocities)
        out = np.empty((len(q_rows), 3))
        if self._kernel is not None:
            v = np.zeros_like(qdot_rows)
            v[:, self._columns] = qdot_rows[:, self._columns]
            self._kernel.true_rows(self._kernel_params, None, q_rows, v, out, None)
            return out
        for i, (q_i, qdot_i) in enumerate(zip(q_rows, qdot_rows, strict=True)):
            self.set_state(q_i, qdot_i)
            out[i] = self.tcp_velocity()
        return out

    def tcp_jacobian(self) -> np.ndarray:
        """J(q) = dp/dq over the task joints, (3, n), m/rad."""
        J = self._cache.get("J")
        if J is None and self._kernel is not None:
            return self._compiled("J")
        if J is None:
            J = self._plant.CalcJacobianTranslationalVelocity(
                self._context,
                JacobianWrtVariable.kV,
                self._tcp,
                np.zeros(3),
                self._world,
                self._world,
            )[:, self._plant_columns]
            self._cache["J"] = J = _read_only(J)
        return J

    def point_positions(self) -> np.ndarray:
        """Characteristic points p_1..p_k in world, (k, 3), m."""
        P = self._cache.get("P")
        if P is None and self._kernel is not None:
            return self._compiled("P")
        if P is None:
            P = np.empty((self.k, 3))
            for group in self._groups:
                p_WP = self._plant.CalcPointsPositions(self._context, group.frame_B, group.p_BP, self._world)
                P[group.rows] = p_WP.T
            self._cache["P"] = P = _read_only(P)
        return P

    def point_jacobians(self) -> np.ndarray:
        """dp_i/dq over the task joints, (k, 3, n), m/rad.

        A point fixed to link j has zero columns for the joints after j.
        """
        Jp = self._cache.get("Jp")
        if Jp is None and self._kernel is not None:
            return self._compiled("Jp")
        if Jp is None:
            Jp = np.empty((self.k, 3, self.n))
            for group in self._groups:
                J = self._plant.CalcJacobianTranslationalVelocity(
                    self._context,
                    JacobianWrtVariable.kV,
                    group.frame_B,
                    group.p_BP,
                    self._world,
                    self._world,
                )
                Jp[group.rows] = J[:, self._plant_columns].reshape(group.p_BP.shape[1], 3, self.n)
            self._cache["Jp"] = Jp = _read_only(Jp)
        return Jp

    def point_bias_accelerations(self) -> np.ndarray:
        """(dJ_i/dt) qdot for each characteristic point, (k, 3), m/s^2.

        The acceleration of p_i when qdd = 0; its component along a unit
        vector u is qdot^T H qdot for the constraint u . p_i, the Hessian term
        of eq. (31).
        """
        A = self._cache.get("Ab")
        if A is None and self._kernel is not None:
            return self._compiled("Ab")
        if A is None:
            A = np.empty((self.k, 3))
            for group in self._groups:
                a = self._plant.CalcBiasTranslationalAcceleration(
                    self._context,
                    JacobianWrtVariable.kV,
                    group.frame_B,
                    group.p_BP,
                    self._world,
                    self._world,
                )
                A[group.rows] = a.T
            self._cache["Ab"] = A = _read_only(A)
        return A

    def tool_axis(self) -> np.ndarray:
        """The unit tool axis a in world, (3,)."""
        a = self._cache.get("a")
        if a is None and self._kernel is not None:
            return self._compiled("a")
        if a is None:
            a = self._tool.CalcRotationMatrixInWorld(self._context).matrix() @ self._tool_axis_T
            self._cache["a"] = a = _read_only(a)
        return a

    def beta(self, normal: CanvasNormal | None = None) -> float:
        """beta: angle between the tool axis and the canvas normal, rad, eq. (39).

        ``normal``: the canvas normal (default: the one this kinematics was made with).
        """
        normal = normal or self.canvas_normal
        a = self.tool_axis()
        w = normal.cross @ a  # a x n
        return math.atan2(math.sqrt(w @ w), a @ normal.n_W)

    def beta_gradient(self, normal: CanvasNormal | None = None) -> np.ndarray:
        """d beta / d q over the task joints, (n,), 1/1.

        With a' = omega x a, beta' = -omega . (a x n) / |a x n|, so the
        gradient is -J_w^T (a x n)/|a x n|. beta is not differentiable at
        beta = 0 (the apex of the cone), where this returns zeros; the
        orientation constraint only uses it near beta_max.
        """
        w = (normal or self.canvas_normal).cross @ self.tool_axis()  # a x n
        s = math.sqrt(w @ w)
        if s < 1e-12:
            return np.zeros(self.n)
        return -(w / s) @ self._tool_angular_jacobian()

    def beta_curvature(self, normal: CanvasNormal | None = None) -> float:
        """qdot^T H_beta qdot: d^2 beta / dt^2 at qdd = 0, rad/s^2 (for eq. (31)).

        With c = a . n and s = sin(beta): beta'' = -c''/s - c c'^2 / s^3, where
        c' = n . (omega x a) and c'' = n . (alpha x a + omega x (omega x a)),
        omega = J_w qdot and alpha = J_w' qdot the tool's bias angular
        acceleration. Zero at the apex beta = 0, like the gradient.
        """
        n_W = (normal or self.canvas_normal).n_W
        a = self.tool_axis()
        c = float(a @ n_W)
        s = math.sqrt(max(0.0, 1.0 - c * c))
        if s < 1e-12:
            return 0.0
        omega = self._tool_angular_jacobian() @ self.task_velocities()
        if self._kernel is not None:
            alpha = self._compiled("alpha_tool")
        else:
            alpha = (
                self._plant.CalcBiasSpatialAcceleration(
                    self._context, JacobianWrtVariable.kV, self._tool, np.zeros(3), self._world, self._world
                )
                .rotational()
                .copy()
            )
        a_dot = _cross(omega, a)
        a_ddot = _cross(alpha, a) + _cross(omega, a_dot)
        c_dot = float(n_W @ a_dot)
        c_ddot = float(n_W @ a_ddot)
        return -c_ddot / s - c * c_dot**2 / s**3

    def _tool_angular_jacobian(self) -> np.ndarray:
        J_w = self._cache.get("Jw")
        if J_w is None and self._kernel is not None:
            return self._compiled("Jw")
        if J_w is None:
            J_w = self._plant.CalcJacobianAngularVelocity(
                self._context, JacobianWrtVariable.kV, self._tool, self._world, self._world
            )[:, self._plant_columns]
            self._cache["Jw"] = J_w = _read_only(J_w)
        return J_w


class CanvasNormal:
    """A canvas normal n in world, unit, with the matrix of a -> a x n (for beta, eq. (39)).

    a x n = S a with S = -[n]x: a matrix product costs far less than np.cross.
    """

    def __init__(self, normal: Sequence[float]):
        self.n_W = n = _unit(normal, "canvas_normal")
        self.cross = np.array([[0.0, n[2], -n[1]], [-n[2], 0.0, n[0]], [n[1], -n[0], 0.0]])


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x x y for 3-vectors (np.cross costs 15 us on 3-vectors)."""
    return np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _rows(rows: list[int]) -> slice | np.ndarray:
    """A slice where the indices are consecutive (cheaper to index with), else an index array."""
    if not rows:
        return slice(0, 0)
    if rows == list(range(rows[0], rows[-1] + 1)):
        return slice(rows[0], rows[-1] + 1)
    return np.array(rows)


def _unit(vector: Sequence[float], name: str) -> np.ndarray:
    v = np.asarray(vector, dtype=float)
    with np.errstate(over="ignore"):
        norm = np.linalg.norm(v) if v.shape == (3,) else 0.0
    if norm in (0.0, np.inf) and v.shape == (3,) and np.all(np.isfinite(v)) and np.any(v != 0.0):
        # finite and non-zero, but its square overflows or underflows (a subnormal): scaled first
        v = v / np.abs(v).max()
        norm = np.linalg.norm(v)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"{name} must be a finite non-zero 3-vector, got {vector!r}")
    return v / norm
