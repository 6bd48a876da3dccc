"""A constraint of your own: a new class with the constraint methods, no change to the algorithms.

Here the elbow (characteristic point p3) must keep out of a sphere, a lamp
hanging beside the robot: sigma = r - |p3 - c| <= 0. The RRS takes any
object with ``names``, ``K``, ``unit`` and ``evaluate(kinematics)`` (see
sm_drake.constraints); it moves the elbow in the robot's null space, so the
tool still paints the flower.

    python examples/your_own_constraint.py
"""

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.constraints import ConfigurationEvaluation
from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario


class SphereKeepOut:
    """Characteristic points outside a sphere: sigma_i = radius - |p_i - centre| <= 0, m."""

    unit = "m"  # of sigma

    def __init__(self, name: str, centre, radius: float, points, K: float):
        self.centre, self.radius = np.asarray(centre, dtype=float), float(radius)
        self.points = np.asarray(points, dtype=int)  # indices of the characteristic points (0 = p1)
        self.names = tuple(f"p{i + 1}{name}" for i in self.points)
        self.K = np.full(len(self.points), float(K))  # approach parameter, s, eq. (25)

    def evaluate(self, kinematics):
        """sigma (h,), its gradient over the task joints (h, n) and qdot^T H qdot (h,), eq. (25), (31)."""
        P = kinematics.point_positions()[self.points]  # (h, 3)
        J = kinematics.point_jacobians()[self.points]  # (h, 3, n)
        a = kinematics.point_bias_accelerations()[self.points]  # J' qdot, (h, 3)
        v = J @ kinematics.task_velocities()  # (h, 3)
        d = P - self.centre
        distance = np.linalg.norm(d, axis=1)
        u = d / distance[:, None]
        sigma = self.radius - distance
        gradient = -np.einsum("hc,hcn->hn", u, J)
        # |d|'' at qdd = 0 is u . a + (|v|^2 - (u . v)^2) / |d|; sigma'' is minus it.
        uv = np.einsum("hc,hc->h", u, v)
        curvature = -(np.einsum("hc,hc->h", u, a) + (np.einsum("hc,hc->h", v, v) - uv**2) / distance)
        return ConfigurationEvaluation(sigma, gradient, curvature)


def ClosestApproach(lamp=None) -> tuple[float, float]:
    """(how far p3 came inside the lamp's sphere, the largest tracking error) over 3 s, m."""
    scenario = LoadScenario()
    T = scenario.simulation.algorithm_period
    builder = DiagramBuilder()
    extra = [lamp] if lamp is not None else []
    handles = AddTrackingControl(builder, scenario, configuration_constraints=extra)
    points = LogVectorOutput(handles.redundancy_resolution.GetOutputPort("points"), builder, publish_period=T)
    e_p = LogVectorOutput(handles.kinematic_controller.GetOutputPort("e_p"), builder, publish_period=T)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(handles.simulator_config, simulator)
    simulator.AdvanceTo(3.0)
    context = simulator.get_context()
    p3 = points.FindLog(context).data()[6:9].T  # x, y, z of p3 at every tick
    inside = LAMP.radius - np.linalg.norm(p3 - LAMP.centre, axis=1)
    error = np.linalg.norm(e_p.FindLog(context).data().T, axis=1)
    t = e_p.FindLog(context).sample_times()
    return float(inside.max()), float(error[t > 1.0].max())


LAMP = SphereKeepOut("lamp", centre=[0.22, -0.15, 0.40], radius=0.10, points=[2], K=0.1)
for label, lamp in (("without the constraint", None), ("with it", LAMP)):
    inside, error = ClosestApproach(lamp)
    print(
        f"{label}: the elbow comes {inside * 1e3:+.1f} mm into the lamp; tracking error {error * 1e3:.2f} mm"
    )
