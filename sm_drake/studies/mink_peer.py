"""The peer a user would pick instead: mink's differential IK with the scheme's constraints.

mink (MuJoCo kinematics, one QP a tick through ``qpsolvers``) is the optional
``peers`` extra (``pip install 'sm-drake[peers]'``). :class:`MinkPeer` loads the
scenario's own URDF into MuJoCo (the Drake frames the URDF adds, tcp and
characteristic points, become MuJoCo sites at the poses Drake gives them) and
solves, every tick, the QP of the project's QP baseline
(:mod:`sm_drake.studies.baselines`) in mink's terms, over Δq = qdot dt:

    min  |J Δq - (p_ref_dot + K_p (p_ref - p)) dt|^2 / 2 + eps |Δq|^2 / 2
    s.t. n_j . (J_i Δq) <= -sigma_ij dt / K_ij    (planes on the tcp and on characteristic points)
         grad beta . Δq <= -(beta - beta_max) dt / K   (the tool's cone)
         grad sigma_q . Δq <= -sigma_q dt / K          (the joint ranges)
         |Δq_i| <= qdot_max,i dt                        (mink's VelocityLimit)

the tracking as a mink :class:`~mink.Task` (:class:`PointTask`), each
constraint family as a mink :class:`~mink.Limit` (:class:`PlaneLimit`,
:class:`ConeLimit`, :class:`JointRangeLimit`), solver daqp. :class:`MinkResolvedRate`
puts it in the robot loop in place of Fig. 1's chain (``SimulateBaseline(scenario,
"mink")``), so its runs are checked by the same Drake kinematics as the others'.

:func:`sm_drake.studies.peers.PeerTicks` times it beside the scheme.
"""

from __future__ import annotations

import importlib
import math
import time

import numpy as np

from sm_drake.blocks.path_conditioning import WorkspaceConstraints
from sm_drake.blocks.redundancy_resolution import ConfigurationConstraints
from sm_drake.constraints import JointLimits, PointPlanes, ToolCone, WorkspacePlanes
from sm_drake.robot.kinematics import FindFrame, RobotKinematics
from sm_drake.robot.models import MakePlant, resolve
from sm_drake.scenario import JointSpeedLimits, Scenario
from sm_drake.scenario.rules import BasePoseTransform
from sm_drake.studies.resolved_rate import DAMPING, ResolvedRate

SOLVER = "daqp"  # of the QP solvers qpsolvers offers mink, the fastest on these QPs (BENCHMARKS.md)
PEER_SCENARIOS = ("puma560_spray_painting", "panda_wall_painting")


def Available() -> bool:
    """Whether the peers extra (mink and its solver) is installed."""
    try:
        importlib.import_module("mink")
        importlib.import_module(SOLVER)
    except ImportError:
        return False
    return True


def MujocoModel(scenario: Scenario):
    """The scenario's robot as a MuJoCo model with a site per frame the controller uses.

    Returns (model, Drake plant, Drake instance): the plant is the robot's own
    Drake model, which gives each frame's body and pose (URDF ``<frame>``
    elements are Drake's extension, which MuJoCo does not read).
    """
    import mujoco

    robot = scenario.robot
    path = resolve(robot.model, robot.packages)
    X_WB = BasePoseTransform(robot.base_pose)
    plant, instance = MakePlant(path, packages=robot.packages, base_pose=X_WB)
    spec = mujoco.MjSpec.from_file(str(path))
    for body in spec.worldbody.bodies:  # where the robot stands: its model moved by the base pose
        X = X_WB.multiply(_Transform(body.pos, body.quat))
        body.pos, body.quat = X.translation(), X.rotation().ToQuaternion().wxyz()
    frames = {robot.tcp_frame, *robot.characteristic_frames}
    for name in sorted(frames):
        frame = FindFrame(plant, instance, name)
        X_BF = frame.GetFixedPoseInBodyFrame()
        spec.body(frame.body().name()).add_site(
            name=name, pos=X_BF.translation(), quat=X_BF.rotation().ToQuaternion().wxyz()
        )
    return spec.compile(), plant, instance


def _Transform(pos, quat):
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform

    w, x, y, z = (float(v) for v in quat)
    return RigidTransform(Quaternion(w, x, y, z), np.asarray(pos, dtype=float))


def _Jacobian(configuration, site: int, out: np.ndarray, rotational: bool = False) -> np.ndarray:
    """A site's translational (or rotational) Jacobian in world, written into ``out`` (3, nv)."""
    import mujoco

    if rotational:
        mujoco.mj_jacSite(configuration.model, configuration.data, None, out, site)
    else:
        mujoco.mj_jacSite(configuration.model, configuration.data, out, None, site)
    return out


def _Classes():
    """mink's Task and Limit subclasses for the scheme's task and constraints (mink imported here)."""
    import mink
    from mink.limits.limit import Constraint

    class PointTask(mink.Task):
        """A site's position driven towards a target: J Δq = -gain (p - target).

        With target = p_ref + p_ref_dot / K_p and gain = K_p dt this is the
        baselines' J qdot = p_ref_dot + K_p (p_ref - p).
        """

        def __init__(self, model, site: str, gain: float):
            super().__init__(cost=np.ones(3), gain=gain)
            self.site = model.site(site).id
            self.target = np.zeros(3)
            self._J = np.empty((3, model.nv))

        def compute_error(self, configuration) -> np.ndarray:
            return configuration.data.site_xpos[self.site] - self.target

        def compute_jacobian(self, configuration) -> np.ndarray:
            return _Jacobian(configuration, self.site, self._J)

    class PlaneLimit(mink.Limit):
        """Planes n_j . p_i <= d_j on sites, control-barrier style: n_j . J_i Δq <= -sigma_ij dt / K_ij.

        Rows planes outer, sites inner, as the project's constraint objects name them.
        """

        def __init__(self, model, sites, normals, offsets, K):
            self.sites = [model.site(name).id for name in sites]
            self.normals = np.asarray(normals, dtype=float)
            self.offsets = np.repeat(np.asarray(offsets, dtype=float), len(self.sites))
            self.K = np.asarray(K, dtype=float)
            self._J = np.empty((len(self.sites), 3, model.nv))

        def sigma(self, configuration) -> np.ndarray:
            P = configuration.data.site_xpos[self.sites]  # (k, 3)
            return (self.normals @ P.T).ravel() - self.offsets

        def compute_qp_inequalities(self, configuration, dt: float):
            J = self._J  # (k, 3, nv)
            for i, site in enumerate(self.sites):
                _Jacobian(configuration, site, J[i])
            G = (self.normals @ J).transpose(1, 0, 2).reshape(-1, J.shape[2])  # n_j . J_i
            return Constraint(G=G, h=-self.sigma(configuration) * dt / self.K)

    class ConeLimit(mink.Limit):
        """The tool axis within beta_max of a normal: grad beta . Δq <= -(beta - beta_max) dt / K."""

        def __init__(self, model, site: str, axis, normal, beta_max: float, K: float):
            self.site = model.site(site).id
            self.axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
            self.normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
            self.beta_max, self.K = float(beta_max), float(K)
            self._G, self._Jw = np.zeros((1, model.nv)), np.empty((3, model.nv))

        def _cross(self, configuration) -> tuple[np.ndarray, float]:
            """(a x n, beta) for the tool axis a in world."""
            a = configuration.data.site_xmat[self.site].reshape(3, 3) @ self.axis
            n = self.normal
            w = np.array([a[1] * n[2] - a[2] * n[1], a[2] * n[0] - a[0] * n[2], a[0] * n[1] - a[1] * n[0]])
            return w, math.atan2(math.sqrt(w @ w), a @ n)

        def sigma(self, configuration) -> np.ndarray:
            return np.array([self._cross(configuration)[1] - self.beta_max])

        def compute_qp_inequalities(self, configuration, dt: float):
            w, beta = self._cross(configuration)
            s = math.sqrt(w @ w)
            G = self._G
            if s > 1e-12:  # beta = 0, the cone's apex, has no gradient (nor needs one)
                G[0] = -(w / s) @ _Jacobian(configuration, self.site, self._Jw, rotational=True)
            else:
                G[0] = 0.0
            return Constraint(G=G.copy(), h=np.array([-(beta - self.beta_max) * dt / self.K]))

    class JointRangeLimit(mink.Limit):
        """|q_i - q_mid,i| <= dq_max,i / 2, normalised: sign(q_norm,i) / half_i Δq_i <= -sigma_i dt / K_i."""

        def __init__(self, model, joints, q_mid, dq_max, K):
            self.qpos = np.array([model.joint(name).qposadr[0] for name in joints])
            self.dofs = np.array([model.joint(name).dofadr[0] for name in joints])
            self.q_mid, self.half = np.asarray(q_mid, float), np.asarray(dq_max, float) / 2.0
            self.K = np.asarray(K, dtype=float)
            self.nv = model.nv

        def _normalized(self, configuration) -> np.ndarray:
            return (configuration.data.qpos[self.qpos] - self.q_mid) / self.half

        def sigma(self, configuration) -> np.ndarray:
            return np.abs(self._normalized(configuration)) - 1.0

        def compute_qp_inequalities(self, configuration, dt: float):
            q_norm = self._normalized(configuration)
            G = np.zeros((len(self.dofs), self.nv))
            G[np.arange(len(self.dofs)), self.dofs] = np.sign(q_norm) / self.half
            return Constraint(G=G, h=-(np.abs(q_norm) - 1.0) * dt / self.K)

    class HeldJoints(mink.Limit):
        """Joints outside the task held still: Δq_i = 0 as two inequalities."""

        def __init__(self, model, dofs):
            E = np.eye(model.nv)[list(dofs)]
            self.G, self.h = np.vstack([E, -E]), np.zeros(2 * len(dofs))

        def compute_qp_inequalities(self, configuration, dt: float):
            return Constraint(G=self.G, h=self.h)

    return PointTask, PlaneLimit, ConeLimit, JointRangeLimit, HeldJoints


class MinkPeer:
    """mink solving the scenario's task under its PCA and RRS constraints, one QP a tick.

    Args:
        scenario: the robot, limits, constraints, K_p and tick period of the run.
        solver: a ``qpsolvers`` solver name.

    Raises:
        ModuleNotFoundError: the peers extra is not installed.
        ValueError: a constraint of the scenario has no mink limit here.
    """

    def __init__(self, scenario: Scenario, solver: str = SOLVER):
        import mink

        self._mink = mink
        PointTask, PlaneLimit, ConeLimit, JointRangeLimit, HeldJoints = _Classes()
        model, plant, instance = MujocoModel(scenario)
        self.model = model
        self.solver = solver
        # daqp's default primal tolerance, 1e-6 on Δq, is 2e-3 rad/s at 0.5 ms: asked 1e-9 instead.
        self._options = {"primal_tol": 1e-9} if solver == "daqp" else {}
        self.dt = scenario.simulation.algorithm_period
        self.K_p = scenario.kinematic_controller.K_p
        robot = scenario.robot
        # The robot's joints in Drake's order (q and qdot of the loop) and in MuJoCo's.
        joints = [
            plant.get_joint(j) for j in plant.GetJointIndices(instance) if plant.get_joint(j).num_velocities()
        ]
        joints.sort(key=lambda joint: joint.position_start())
        self.joint_names = [joint.name() for joint in joints]
        self._qpos = np.array([model.joint(name).qposadr[0] for name in self.joint_names])
        self._dofs = np.array([model.joint(name).dofadr[0] for name in self.joint_names])
        if model.nq != len(joints) or model.nv != len(joints):
            raise ValueError(f"mink peer: the MuJoCo model has {model.nq} positions, Drake's {len(joints)}")
        self.configuration = mink.Configuration(model)
        self.task = PointTask(model, robot.tcp_frame, gain=self.K_p * self.dt)
        qdot_max = JointSpeedLimits(scenario.limits, len(joints))
        task_joints = list(robot.task_joints)
        speeds = {name: qdot_max[self.joint_names.index(name)] for name in task_joints}
        limits = [mink.VelocityLimit(model, speeds)]
        held = [model.joint(name).dofadr[0] for name in self.joint_names if name not in task_joints]
        if held:
            limits.append(HeldJoints(model, held))
        points = list(robot.characteristic_frames)
        for c in WorkspaceConstraints(scenario.path_conditioning):
            if not isinstance(c, WorkspacePlanes):
                raise ValueError(f"mink peer: no limit for the workspace constraint {type(c).__name__}")
            limits.append(PlaneLimit(model, [robot.tcp_frame], c.normals, c.offsets, c.K))
        for c in ConfigurationConstraints(scenario.redundancy_resolution):
            if isinstance(c, PointPlanes):
                sites = [points[i] for i in c.points]
                limits.append(PlaneLimit(model, sites, c.normals, c.offsets, c.K))
            elif isinstance(c, JointLimits):
                limits.append(JointRangeLimit(model, task_joints, c.q_mid, 2 * c.half_range, c.K))
            elif isinstance(c, ToolCone):
                limits.append(
                    ConeLimit(
                        model, robot.tcp_frame, robot.tool_axis, c.canvas_normal.n_W, c.beta_max, c.K[0]
                    )
                )
            else:
                raise ValueError(f"mink peer: no limit for the configuration constraint {type(c).__name__}")
        self.limits = limits
        self._key = None
        self._qpos_full = np.zeros(model.nq)
        self._drake = RobotKinematics(
            plant,
            instance,
            tcp_frame=robot.tcp_frame,
            characteristic_frames=robot.characteristic_frames,
            task_joints=robot.task_joints,
            tool_axis=robot.tool_axis,
        )

    def set_positions(self, q: np.ndarray) -> None:
        """Sets q (rad, Drake's joint order): mink's forward kinematics, once per new sample."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._key:
            return
        self._qpos_full[self._qpos] = q
        self.configuration.update(self._qpos_full)
        self._key = key

    def forget(self) -> None:
        """Drops the memo: the next ``set_positions`` runs mink's kinematics again (for benchmarks)."""
        self._key = None

    def tcp_position(self) -> np.ndarray:
        return self.configuration.data.site_xpos[self.task.site]

    def solve(self, p_ref: np.ndarray, p_ref_dot: np.ndarray) -> np.ndarray:
        """qdot (rad/s, Drake's joint order) for the tick; NoSolutionFound if the QP has none."""
        self.task.target = p_ref + p_ref_dot / self.K_p
        v = self._mink.solve_ik(
            self.configuration,
            [self.task],
            self.dt,
            self.solver,
            damping=DAMPING,
            limits=self.limits,
            **self._options,
        )
        return v[self._dofs]

    def solver_call(self, p_ref: np.ndarray, p_ref_dot: np.ndarray):
        """A call of the QP solver alone on the tick's QP as mink builds it (what bounds mink's tick)."""
        import qpsolvers

        self.task.target = p_ref + p_ref_dot / self.K_p
        problem = self._mink.build_ik(self.configuration, [self.task], self.dt, DAMPING, self.limits)
        return lambda: qpsolvers.solve_problem(problem, solver=self.solver, **self._options)

    def sigma(self) -> np.ndarray:
        """Every constraint's sigma at the configuration, in the limits' order (not the speed limits)."""
        return np.concatenate([lim.sigma(self.configuration) for lim in self.limits if hasattr(lim, "sigma")])

    def drake_tcp_position(self, q: np.ndarray) -> np.ndarray:
        """The tcp of Drake's model at q (for checking the two models agree)."""
        self._drake.set_positions(np.asarray(q, dtype=float))
        return np.array(self._drake.tcp_position())

    def drake_points(self, q: np.ndarray) -> np.ndarray:
        """The characteristic points of Drake's model at q, (k, 3)."""
        self._drake.set_positions(np.asarray(q, dtype=float))
        return np.array(self._drake.point_positions())

    def points(self) -> np.ndarray:
        """The characteristic points of the MuJoCo model at the configuration, (k, 3)."""
        data = self.configuration.data
        return np.array([data.site_xpos[self.model.site(n).id] for n in self._drake.characteristic_frames])


class MinkResolvedRate(ResolvedRate):
    """:class:`MinkPeer` as a block of the robot loop: the baselines' ports, mink's kinematics and QP.

    p, e_p and p_dot_d are computed from MuJoCo's tcp, as a mink user would;
    ``status`` is 1 where the QP had no solution (qdot_d = 0 then).
    """

    def __init__(self, kinematics: RobotKinematics, scenario: Scenario):
        super().__init__(kinematics, scenario.kinematic_controller.K_p, [("status", None, "1")])
        self.peer = MinkPeer(scenario)
        self._no_solution = self.peer._mink.NoSolutionFound

    def _CalcSignals(self, context, s):
        peer = self.peer
        peer.set_positions(self._q.Eval(context))
        p = peer.tcp_position()
        p_ref, p_ref_dot = self._p_ref.Eval(context), self._p_ref_dot.Eval(context)
        e_p = p_ref - p
        at = self._at
        start = time.perf_counter()
        try:
            s[at["qdot_d"]] = peer.solve(p_ref, p_ref_dot)
            s[at["status"]] = 0.0
        except self._no_solution:
            s[at["qdot_d"]] = 0.0  # stop rather than command garbage
            s[at["status"]] = 1.0
        s[at["solve_time"]] = time.perf_counter() - start
        s[at["p"]] = p
        s[at["e_p"]] = e_p
        s[at["p_dot_d"]] = p_ref_dot + self.K_p * e_p
