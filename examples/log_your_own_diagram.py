"""Log the scheme and a system of your own to one MCAP file, for Foxglove and ``sm-drake figures``.

AddTrackingLog adds the project's MCAP logger to any diagram: every block's
signals, the robot's state, /tf and /scene (the channels ``sm-drake run``
writes, docs/log.md), and any vector port you name, with its fields.

    python examples/log_your_own_diagram.py logs/mine.mcap
    sm-drake figures logs/mine.mcap
"""

import math
import sys

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import FirstOrderLowPassFilter

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.log.tracking_log import AddTrackingLog

out = sys.argv[1] if len(sys.argv) > 1 else "logs/mine.mcap"
scenario = LoadScenario()
builder = DiagramBuilder()
handles = AddTrackingControl(builder, scenario)

# A system of your own: the tcp's velocity through a 10 Hz low-pass filter.
smooth = builder.AddSystem(FirstOrderLowPassFilter(time_constant=1 / (2 * math.pi * 10), size=3))
builder.Connect(handles.kinematic_controller.GetOutputPort("p_dot"), smooth.get_input_port())

channels = {"tcp_filtered": (smooth.get_output_port(), [("p_dot", 3, "m/s")])}  # name -> (port, fields)
log = AddTrackingLog(builder, handles, channels=channels)
simulator = Simulator(builder.Build())
ApplySimulatorConfig(handles.simulator_config, simulator)
with log.Open(out, overwrite=True):  # the file is complete and closed when the block ends
    simulator.AdvanceTo(2.0)
print(f"wrote {out}: open it in Foxglove (/tcp_filtered.p_dot[0] beside /kinematic_controller.p_dot[0])")
