"""Compose the scheme into your own diagram and tap any signal by its port name.

AddTrackingControl adds the PUMA-560 and every block of Fig. 1; every signal
of a block is an output port of its own name (sizes and units: each block's
module docstring). The diagram starts where the scenario does, so a plain
Simulator given the run's integration (handles.simulator_config) runs exactly
what ``sm-drake run`` runs.

    python examples/tap_any_signal.py
"""

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario

scenario = LoadScenario()
T = scenario.simulation.algorithm_period
builder = DiagramBuilder()
handles = AddTrackingControl(builder, scenario)
rrs = handles.redundancy_resolution
sigma = LogVectorOutput(rrs.GetOutputPort("sigma"), builder, publish_period=T)  # one per RRS constraint
f_rr = LogVectorOutput(rrs.GetOutputPort("f_rr"), builder, publish_period=T)  # g = B f_RR, rad/s
command = LogVectorOutput(handles.qdot_d_command(), builder, publish_period=T)  # what the robot gets
diagram = builder.Build()

simulator = Simulator(diagram)
ApplySimulatorConfig(handles.simulator_config, simulator)  # the plant's RK2 at 0.5 ms, as sm-drake runs it
simulator.AdvanceTo(2.0)

context = simulator.get_context()
after = sigma.FindLog(context).sample_times() > 1.0  # after the initial transient
worst = sigma.FindLog(context).data()[:, after].max(axis=1)
units = {name: c.unit for c in rrs.constraints for name in c.names}  # m, 1 or rad, by constraint
for name, value in zip(rrs.names, worst, strict=True):
    if value > -0.01:  # the constraints that came within 0.01 of their limit
        print(f"sigma_{name}: largest {value:+.4f} {units[name]}")
print(f"largest |f_rr|: {abs(f_rr.FindLog(context).data()[:, after]).max():.3f} rad/s")
print(f"largest |qdot_d| sent: {abs(command.FindLog(context).data()[:, after]).max():.3f} rad/s")
