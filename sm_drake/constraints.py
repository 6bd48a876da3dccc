"""Constraints of the three algorithms, as objects the algorithms take in lists.

Each object is a family of h scalar constraints sigma_i <= 0 with their names
(the paper's subscripts) and everything the algorithms need:

=====================  ===============================  =====================
algorithm              a constraint provides            types here
=====================  ===============================  =====================
PCA, eqs. (16)-(23)    ``evaluate(p)`` ->               :class:`WorkspacePlanes`
                       ``WorkspaceEvaluation``:
                       sigma (h,), gradient (h, 3),
                       hessian (h, 3, 3) at a point p
                       of the workspace (p*_ref);
                       plus K (h,)
RRS, eqs. (24)-(31)    ``evaluate(kinematics)`` ->      :class:`PointPlanes`,
                       ``ConfigurationEvaluation``:     :class:`JointLimits`,
                       sigma (h,), gradient (h, n),     :class:`ToolCone`
                       curvature qdot^T H qdot (h,);
                       plus K (h,)
SAA, eqs. (10)-(13)    ``sigma(p_dot_d, qdot_d)`` (h,)  :class:`WorkspaceSpeed`,
                                                        :class:`JointSpeed`
=====================  ===============================  =====================

An RRS constraint reads the robot through a
:class:`~sm_drake.robot.kinematics.RobotKinematics` already set to the sampled
state (q, qdot); its results are cached there, so two families on the same
points share one Drake call. To add a new kind (a sphere around an obstacle,
a cylinder), write a class with the same attributes and methods; the
algorithms need nothing else.

Units: metres for positions, radians for angles, m/s and rad/s for speeds,
seconds for the approach parameters K (eqs. (17), (25)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np

from sm_drake.robot.kinematics import CanvasNormal, RobotKinematics
from sm_drake.scenario import Checker


class WorkspaceEvaluation(NamedTuple):
    """A workspace constraint family at a point p: what the PCA needs of it (eqs. (16)-(23))."""

    sigma: np.ndarray  # (h,), sigma_i(p)
    gradient: np.ndarray  # (h, 3), d sigma_i / d p
    hessian: np.ndarray  # (h, 3, 3), d^2 sigma_i / d p^2


class ConfigurationEvaluation(NamedTuple):
    """A configuration constraint family at the robot's state: what the RRS needs of it (eqs. (24)-(31))."""

    sigma: np.ndarray  # (h,), sigma_i(q)
    gradient: np.ndarray  # (h, n), d sigma_i / d q over the task joints
    curvature: np.ndarray  # (h,), qdot^T H_i qdot, the second-order term of bound (31)


class WorkspaceConstraint(Protocol):
    """h constraints sigma_i(p) <= 0 on a workspace point p (the PCA's p*_ref)."""

    names: tuple[str, ...]
    K: np.ndarray
    unit: str

    def evaluate(self, p: np.ndarray) -> WorkspaceEvaluation:
        """sigma (h,), gradient (h, 3) and Hessian (h, 3, 3) at p."""
        ...


class ConfigurationConstraint(Protocol):
    """h constraints sigma_i(q) <= 0 on the robot's configuration (the RRS's)."""

    names: tuple[str, ...]
    K: np.ndarray
    unit: str

    def evaluate(self, kinematics: RobotKinematics) -> ConfigurationEvaluation:
        """sigma (h,), gradient (h, n) and qdot^T H qdot (h,) at the kinematics' state."""
        ...

    # Optional: ``sigma(kinematics) -> (h,)``, sigma alone, equal to evaluate()[0]; the checks
    # after a run (SigmaAlong) use it when a constraint has it (no Jacobians to compute).


class SpeedConstraint(Protocol):
    """h velocity constraints sharing one SAA switch and filter (Section 7.1.1)."""

    name: str
    names: tuple[str, ...]
    unit: str

    def sigma(self, p_dot_d: np.ndarray, qdot_d: np.ndarray) -> np.ndarray:
        """sigma (h,) for the commanded velocities."""
        ...


def EvaluateAll(constraints: Sequence, at, empty):
    """Stacks ``c.evaluate(at)`` of several constraint families into one evaluation of their kind.

    ``empty`` is the result for no constraints (arrays with zero rows), a
    :class:`WorkspaceEvaluation` or :class:`ConfigurationEvaluation`; the
    stacked result is of its type. A constraint of one's own may return a plain
    3-tuple in the same order.
    """
    if not constraints:
        return empty
    if len(constraints) == 1:
        return constraints[0].evaluate(at)
    parts = [c.evaluate(at) for c in constraints]
    stacked = [np.concatenate(x) for x in zip(*parts, strict=True)]
    return empty._make(stacked) if hasattr(empty, "_make") else tuple(stacked)


def SigmaAlong(
    constraints: Sequence, kinematics, q_rows: np.ndarray, *, workspace: bool = False
) -> np.ndarray:
    """sigma of every constraint at each configuration of ``q_rows``, (rows, h); h may be 0.

    Configuration constraints are evaluated at the kinematics, workspace
    constraints (``workspace=True``) at its tracked point.
    """
    h = sum(len(c.names) for c in constraints)
    out = np.empty((len(q_rows), h))
    if h == 0:
        return out
    for i, q in enumerate(q_rows):
        kinematics.set_positions(q)
        at = kinematics.tcp_position() if workspace else kinematics
        out[i] = np.concatenate([_Sigma(c, at) for c in constraints])
    return out


def _Sigma(constraint, at) -> np.ndarray:
    """A constraint's sigma at ``at``: by its ``sigma`` method if it has one, else from evaluate()."""
    sigma = getattr(constraint, "sigma", None)
    return sigma(at) if sigma is not None else constraint.evaluate(at)[0]


def _numbers(value, what: str, shape=None) -> np.ndarray:
    """``value`` as a float array (broadcast to ``shape``), or a one-line ValueError naming ``what``."""
    try:
        array = np.asarray(value, dtype=float)
        return np.broadcast_to(array, shape).copy() if shape is not None else array
    except (TypeError, ValueError):
        raise ValueError(
            f"{what} must be numbers{f' of shape {shape}' if shape else ''}, got {value!r}"
        ) from None


def _approach(c: Checker, K: float | Sequence[float], h: int) -> np.ndarray:
    """The approach parameters K, s: one for all h constraints or one each, finite and > 0."""
    if np.ndim(K) == 0:
        c.positive("K", K, "s")
    else:
        c.vector("K", K, h, "s")
        for i, k in enumerate(np.asarray(K, dtype=float)):
            c.positive(f"K[{i}]", k, "s")
    return np.broadcast_to(np.asarray(K, dtype=float), (h,)).copy()


def JointSpeedLimitArray(c: Checker, qdot_max, size: int | None = None) -> np.ndarray:
    """``qdot_max`` as an array: joint speed limits (``size`` of them; any number: None), each
    finite and > 0 rad/s (the rule of :class:`JointSpeed` and the RRS's ``qdot_max``)."""
    c.vector("qdot_max", qdot_max, size, "rad/s")
    speeds = np.asarray(qdot_max, dtype=float)
    for i, speed in enumerate(speeds):
        c.positive(f"qdot_max[{i}]", speed, "rad/s")
    return speeds


def _plane(c: Checker, name: str, normal, offset) -> None:
    """One plane of a scenario: a name of its own (a log field), a normal, an offset."""
    c.name("name", name)
    c.vector("normal", normal, 3, "1", nonzero=True)
    c.number("offset", offset, "m")
    c.require("normal", normal, _scalable(normal, offset), "a length that keeps offset / |normal| finite")


def _scalable(normal, offset) -> bool:
    """Whether a plane's offset divided by its normal's length is a finite number (the normal and the
    offset already checked finite, the normal non-zero)."""
    n, d = np.asarray(normal, dtype=float), float(offset)
    largest = np.abs(n).max()
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return bool(np.isfinite(d / largest / np.linalg.norm(n / largest)))


def _ordered(c: Checker, names: tuple[str, str], upper, lower) -> None:
    """Two parallel planes, ``upper`` above ``lower`` (m)."""
    c.number(names[0], upper, "m")
    c.number(names[1], lower, "m")
    c.require(names[0], upper, float(upper) > float(lower), f"> {names[1]} = {lower} (the planes ordered)")


def _unit_rows(normals, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals, their norms); computed without overflow for huge entries."""
    normals = np.atleast_2d(_numbers(normals, f"{what}: normals"))
    if normals.ndim != 2 or normals.shape[1] != 3:
        raise ValueError(f"{what}: normals must be 3-vectors, got shape {normals.shape}")
    c = Checker(what)
    for i, normal in enumerate(normals):
        c.vector(f"normals[{i}]", normal, 3, "1", nonzero=True)
    largest = np.abs(normals).max(axis=1)
    scaled = normals / largest[:, None]
    with np.errstate(over="ignore"):  # a length beyond the largest float: inf, and offset / inf = 0
        norms = largest * np.linalg.norm(scaled, axis=1)
    return scaled / np.linalg.norm(scaled, axis=1)[:, None], norms


class WorkspacePlanes:
    """Planes bounding the workspace reference: sigma_i = n_i . p - d_i <= 0.

    The allowed side is where n_i . p <= d_i; n_i is normalised (and d_i
    with it), so sigma_i is a distance in metres, as Section 6 recommends.

    Args:
        names: one name per plane.
        normals: (h, 3) outward normals.
        offsets: (h,) d_i, m.
        K: approach parameter(s) K_PC,i, s.
    """

    unit = "m"  # of sigma

    def __init__(self, names: Sequence[str], normals, offsets, K: float | Sequence[float]):
        self.names = tuple(names)
        h = len(self.names)
        self.normals, scale = _unit_rows(normals, "WorkspacePlanes")
        with np.errstate(over="ignore"):  # an overflow is refused just below, as non-finite
            self.offsets = _numbers(offsets, "WorkspacePlanes: offsets", (h,)) / scale
        if self.normals.shape[0] != h or not np.all(np.isfinite(self.offsets)):
            raise ValueError(f"WorkspacePlanes: need {h} normals and finite offsets")
        self.K = _approach(Checker("WorkspacePlanes"), K, h)
        self._hessian = np.zeros((h, 3, 3))

    @classmethod
    def Plane(cls, name: str, normal, offset: float, K: float) -> WorkspacePlanes:
        """One plane n . p <= d, named ``name`` (a scenario's ``!Plane``)."""
        _plane(Checker("WorkspacePlanes.Plane"), name, normal, offset)
        return cls([name], [normal], [offset], K)

    @classmethod
    def Canvas(cls, y_a: float, y_b: float, z_c: float, z_d: float, K: float) -> WorkspacePlanes:
        """The canvas of Section 7.1.2, eqs. (32)-(35): y in [y_b, y_a], z in [z_d, z_c]."""
        c = Checker("WorkspacePlanes.Canvas")
        _approach(c, K, 4)
        _ordered(c, ("y_a", "y_b"), y_a, y_b)
        _ordered(c, ("z_c", "z_d"), z_c, z_d)
        y_a, y_b, z_c, z_d = (float(x) for x in (y_a, y_b, z_c, z_d))
        normals = [[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
        return cls(("a", "b", "c", "d"), normals, [y_a, -y_b, z_c, -z_d], K)

    @classmethod
    def Panel(cls, corner, edge_u, edge_v, margin: float, K: float, name: str = "panel") -> WorkspacePlanes:
        """A canvas of any orientation: the rectangle ``corner + a edge_u + b edge_v`` (a, b in [0, 1],
        m) widened by ``margin`` (m) on every side, as four planes square to it (``<name>_u0``,
        ``<name>_u1`` across edge_u, ``<name>_v0``, ``<name>_v1`` across edge_v)."""
        check = Checker("WorkspacePlanes.Panel")
        _approach(check, K, 4)
        check.name("name", name)
        check.vector("corner", corner, 3, "m")
        check.vector("edge_u", edge_u, 3, "m", nonzero=True)
        check.vector("edge_v", edge_v, 3, "m", nonzero=True)
        check.at_least("margin", margin, 0, "a number >= 0 (m)")
        c, U, V = (np.asarray(x, dtype=float) for x in (corner, edge_u, edge_v))
        width, height = np.linalg.norm(U), np.linalg.norm(V)
        square = abs(U @ V) <= 1e-6 * width * height
        check.require("edge_v", edge_v, square, "perpendicular to edge_u (a rectangle)")
        u, v, margin = U / width, V / height, float(margin)
        normals = [-u, u, -v, v]
        offsets = [-u @ c + margin, u @ c + width + margin, -v @ c + margin, v @ c + height + margin]
        names = [f"{name}_{side}" for side in ("u0", "u1", "v0", "v1")]
        return cls(names, normals, offsets, K)

    def evaluate(self, p: np.ndarray) -> WorkspaceEvaluation:
        return WorkspaceEvaluation(self.normals @ p - self.offsets, self.normals, self._hessian)


class PointPlanes:
    """Planes that characteristic points of the robot must stay behind.

    sigma = n_j . p_i(q) - d_j <= 0 for every plane j and every listed point
    i (eqs. (36)-(37)); named ``p{i}{plane}``, planes outer, points inner
    (p1e..p6e, p1f..p6f).

    Args:
        plane_names: one name per plane (``"e"``, ``"f"``).
        normals: (planes, 3) normals; the allowed side is n . p <= d.
        offsets: (planes,) d_j, m.
        points: indices into the kinematics' characteristic points (0 = p1).
        K: approach parameter(s) K_RR, s.
    """

    unit = "m"  # of sigma

    def __init__(self, plane_names: Sequence[str], normals, offsets, points: Sequence[int], K):
        self.normals, scale = _unit_rows(normals, "PointPlanes")
        planes = len(plane_names)
        with np.errstate(over="ignore"):  # an overflow is refused just below, as non-finite
            self.offsets = _numbers(offsets, "PointPlanes: offsets", (planes,)) / scale
        if self.normals.shape[0] != planes or not np.all(np.isfinite(self.offsets)):
            raise ValueError(f"PointPlanes: need {planes} normals and finite offsets")
        try:
            self.points = np.array(list(points), dtype=int)
        except (TypeError, ValueError):
            raise ValueError(f"PointPlanes: points must be indices >= 0, got {points!r}") from None
        if self.points.ndim != 1 or len(self.points) == 0 or np.any(self.points < 0):
            raise ValueError(
                f"PointPlanes: points must be indices >= 0 of characteristic points, got {points}"
            )
        self.names = tuple(f"p{i + 1}{plane}" for plane in plane_names for i in self.points)
        self.K = _approach(Checker("PointPlanes"), K, len(self.names))
        self._offsets = np.repeat(self.offsets, len(self.points))

    @classmethod
    def Plane(cls, name: str, normal, offset: float, points: Sequence[int], K: float) -> PointPlanes:
        """One plane n . p <= d that the listed points stay behind (a scenario's ``!PointPlane``)."""
        c = Checker("PointPlanes.Plane")
        _approach(c, K, 1)
        _plane(c, name, normal, offset)
        return cls([name], [normal], [offset], points, K)

    @classmethod
    def Walls(cls, y_e: float, y_f: float, points: Sequence[int], K: float) -> PointPlanes:
        """The two vertical planes of Section 7.1.3: y_f <= y_i <= y_e, eqs. (36)-(37)."""
        c = Checker("PointPlanes.Walls")
        _approach(c, K, 1)
        _ordered(c, ("y_e", "y_f"), y_e, y_f)
        y_e, y_f = float(y_e), float(y_f)
        return cls(("e", "f"), [[0, 1, 0], [0, -1, 0]], [y_e, -y_f], points, K)

    def sigma(self, kinematics: RobotKinematics) -> np.ndarray:
        P = kinematics.point_positions()[self.points]  # (k, 3)
        return (self.normals @ P.T).ravel() - self._offsets

    def evaluate(self, kinematics: RobotKinematics) -> ConfigurationEvaluation:
        Jp = kinematics.point_jacobians()[self.points]  # (k, 3, n)
        A = kinematics.point_bias_accelerations()[self.points]  # (k, 3)
        sigma = self.sigma(kinematics)
        # gradient[j, i] = n_j^T J_i, stacked planes outer, points inner.
        gradient = np.einsum("jc,icn->jin", self.normals, Jp).reshape(-1, Jp.shape[2])
        curvature = (self.normals @ A.T).ravel()
        return ConfigurationEvaluation(sigma, gradient, curvature)


class JointLimits:
    """Joint ranges, eq. (38): sigma_i = |q_norm,i| - 1 <= 0.

    q_norm,i = (q_i - q_mid,i) / (dq_max,i / 2), over the task joints in order.

    Args:
        q_mid: (n,) mid positions, rad.
        dq_max: (n,) ranges of motion, rad.
        K: approach parameter(s) K_RR,qi, s.
        names: default ``q1``..``qn``.
    """

    unit = "1"  # of sigma

    def __init__(self, q_mid, dq_max, K, names: Sequence[str] | None = None):
        c = Checker("JointLimits")
        c.vector("q_mid", q_mid, None, "rad")
        n = len(q_mid)
        c.vector("dq_max", dq_max, n, "rad")
        for j, value in enumerate(np.asarray(dq_max, dtype=float)):
            c.positive(f"dq_max[{j}]", value, "rad")
        self.q_mid = np.asarray(q_mid, dtype=float)
        self.half_range = np.asarray(dq_max, dtype=float) / 2.0
        self.names = tuple(names) if names is not None else tuple(f"q{i + 1}" for i in range(n))
        self.K = _approach(c, K, n)
        self._curvature = np.zeros(n)

    def normalized(self, q: np.ndarray) -> np.ndarray:
        """q_norm over the task joints, 1/1."""
        return (q - self.q_mid) / self.half_range

    def sigma(self, kinematics: RobotKinematics) -> np.ndarray:
        return np.abs(self.normalized(kinematics.task_positions())) - 1.0

    def evaluate(self, kinematics: RobotKinematics) -> ConfigurationEvaluation:
        q_norm = self.normalized(kinematics.task_positions())
        gradient = np.diag(np.sign(q_norm) / self.half_range)
        return ConfigurationEvaluation(np.abs(q_norm) - 1.0, gradient, self._curvature)


class ToolCone:
    """Tool orientation, eq. (39): sigma = beta - beta_max <= 0.

    beta is the angle between the tool axis (``RobotKinematics(tool_axis=...)``)
    and this constraint's ``canvas_normal`` (in world).
    """

    unit = "rad"  # of sigma

    def __init__(self, beta_max: float, K: float, name: str = "or", canvas_normal=(1.0, 0.0, 0.0)):
        c = Checker("ToolCone")
        self.K = _approach(c, K, 1)
        ok = c.finite(beta_max) and 0 < float(beta_max) < math.pi
        c.require("beta_max", beta_max, ok, "an angle in (0, pi) (rad)")
        c.vector("canvas_normal", canvas_normal, 3, "1", nonzero=True)
        self.beta_max = float(beta_max)
        self.names = (name,)
        self.canvas_normal = CanvasNormal(canvas_normal)

    def sigma(self, kinematics: RobotKinematics) -> np.ndarray:
        return np.array([kinematics.beta(self.canvas_normal) - self.beta_max])

    def evaluate(self, kinematics: RobotKinematics) -> ConfigurationEvaluation:
        n = self.canvas_normal
        sigma = self.sigma(kinematics)
        return ConfigurationEvaluation(
            sigma, kinematics.beta_gradient(n)[None, :], np.array([kinematics.beta_curvature(n)])
        )


class WorkspaceSpeed:
    """Speed of the workspace command, eq. (11): sigma = |p_dot_d| - (1 - margin) p_dot_max <= 0.

    ``margin`` is Section 6's chattering safety margin, a fraction of the
    limit the SAA keeps in reserve (0: the paper's eq. (11) as printed).
    """

    unit = "m/s"  # of sigma

    def __init__(self, p_dot_max: float, name: str = "W", margin: float = 0.0):
        c = Checker("WorkspaceSpeed")
        c.positive("p_dot_max", p_dot_max, "m/s")
        c.fraction("margin", margin)
        self.p_dot_max = float(p_dot_max)
        self.margin = float(margin)
        self._bound = (1.0 - self.margin) * self.p_dot_max
        self.name = name
        self.names = (name,)

    def sigma(self, p_dot_d: np.ndarray, qdot_d: np.ndarray) -> np.ndarray:
        return np.array([np.sqrt(p_dot_d @ p_dot_d) - self._bound])


class JointSpeed:
    """Joint speeds, eq. (12): sigma_i = |qdot_d,i| - (1 - margin) qdot_max,i <= 0, one switch for all.

    ``margin`` as for :class:`WorkspaceSpeed`.
    """

    unit = "rad/s"  # of sigma

    def __init__(self, qdot_max, name: str = "J", margin: float = 0.0):
        c = Checker("JointSpeed")
        self.qdot_max = JointSpeedLimitArray(c, qdot_max)
        c.fraction("margin", margin)
        self.margin = float(margin)
        self._bound = (1.0 - self.margin) * self.qdot_max
        self.name = name
        self.names = tuple(f"{name}{i + 1}" for i in range(len(self.qdot_max)))

    def sigma(self, p_dot_d: np.ndarray, qdot_d: np.ndarray) -> np.ndarray:
        return np.abs(qdot_d) - self._bound
