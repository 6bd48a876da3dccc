"""Your own path: a Drake PiecewisePolynomial through points of your own, followed by the PUMA-560.

A path is anything that gives v, v' and v'' at lambda: here Drake's C2 cubic
spline through eight points of a wave on the paper's canvas (x = 0.7818 m),
with lambda the chord length in m so that the SAA's lambda_dot_d is the tcp's
desired speed. ``AddTrackingControl(..., path=)`` takes any Drake Trajectory
(or any object with the methods of ``sm_drake.paths.Path``) and checks that
it is C2 and within the robot's reach; the canvas, the walls, the joint
ranges and the speed limits are the scenario's. In a scenario file the same
path is ``path: !Waypoints {points: [...]}``.

    python examples/your_own_path.py
"""

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario

# A wave across the canvas from where the flower starts (the tcp is 36 mm from it at q0): 0.3 m along y,
# one period of 0.1 m up and down in z.
s = np.linspace(0.0, 1.0, 8)
points = np.vstack([np.full(8, 0.7818), -0.1501 + 0.3 * s, 0.0266 + 0.1 * np.sin(2 * np.pi * s)])  # 3 x 8, m
chords = np.linalg.norm(np.diff(points, axis=1), axis=0)
breaks = np.concatenate([[0.0], np.cumsum(chords)])  # lambda: the chord length, m
wave = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(breaks, points, False)

scenario = LoadScenario(overrides=["speed_auto_regulation.lambda_dot_d=0.3"])  # 0.3 m/s along the path
T = scenario.simulation.algorithm_period
builder = DiagramBuilder()
handles = AddTrackingControl(builder, scenario, path=wave)
error = LogVectorOutput(handles.kinematic_controller.GetOutputPort("e_p"), builder, publish_period=T)
lam = LogVectorOutput(handles.path_source.GetOutputPort("lambda"), builder, publish_period=T)
diagram = builder.Build()

simulator = Simulator(diagram)
ApplySimulatorConfig(handles.simulator_config, simulator)
simulator.AdvanceTo(scenario.simulation.duration_max)  # the path source ends the run at lambda's end

context = simulator.get_context()
t = lam.FindLog(context).sample_times()
after = t > scenario.simulation.transient
e_p = np.linalg.norm(error.FindLog(context).data()[:, after], axis=0)
print(f"path: {wave.get_number_of_segments()} cubic pieces, lambda in [0, {wave.end_time():.4f}] m")
print(f"lambda reached {lam.FindLog(context).data()[0, -1]:.4f} at t = {t[-1]:.3f} s")
print(f"tracking error after {scenario.simulation.transient:g} s: max {1e3 * e_p.max():.2f} mm")
