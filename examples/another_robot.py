"""Another robot through the same blocks: a scenario for a Franka Emika Panda, written in Python.

A robot needs its model (URDF or SDFormat, an actuator per joint), the frames
the scheme reads (the tracked point, the characteristic points the
configuration constraints act on), its task joints, its limits and a start
configuration; the rest of the scenario is the paper's. The packaged
``panda_wall_painting.yaml`` is this scenario as a file.

    python examples/another_robot.py
"""

from sm_drake.run.simulate import simulate
from sm_drake.run.summary import summarize
from sm_drake.scenario import (
    Canvas,
    Flower,
    JointRange,
    LimitsConfig,
    PathConditioningConfig,
    RedundancyResolutionConfig,
    RobotConfig,
    Scenario,
    SimulationConfig,
    ToolOrientation,
    Walls,
)

joints = [f"panda_joint{i}" for i in range(1, 8)]
scenario = Scenario(
    name="my_panda",
    robot=RobotConfig(
        model="package://sm_drake/panda/panda.urdf",  # or a path to your own file
        tcp_frame="tcp",  # the tracked point: 0.15 m beyond the spray gun's nozzle
        characteristic_frames=["elbow", "wrist", "flange", "nozzle"],  # p1..p4
        task_joints=joints,  # all seven: four degrees of redundancy for a 3-D task
        tool_axis=[0.0, 0.0, 1.0],  # the gun's axis in the tcp frame
        q0=[-0.0527, -0.1298, -0.0321, -1.9244, 0.2622, 1.6788, 0.594],
        qdot0=[0.0] * 7,
    ),
    limits=LimitsConfig(p_dot_max=0.3, qdot_max=[2.175] * 4 + [2.61] * 3),  # Franka's datasheet
    path=Flower(centre=[0.65, 0.0, 0.45], radius=0.15),  # the flower on a wall at x = 0.65 m
    path_conditioning=PathConditioningConfig(
        amplitude=0.1, constraints=[Canvas(y_a=0.12, y_b=-0.12, z_c=0.58, z_d=0.32)]
    ),
    redundancy_resolution=RedundancyResolutionConfig(
        constraints=[
            Walls(y_e=0.07, y_f=-0.07, points=[1, 2]),  # the elbow and the wrist between two walls
            JointRange(  # 90 % of each joint's range
                q_mid=[0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0],
                dq_max=[5.215, 3.173, 5.215, 2.702, 5.215, 3.393, 5.215],
            ),
            ToolOrientation(beta_max=0.2, canvas_normal=[1.0, 0.0, 0.0]),
        ]
    ),
    simulation=SimulationConfig(duration_max=3.0),
)

if __name__ == "__main__":
    result = simulate(scenario)
    print(summarize(result).format("examples/another_robot.py"))
