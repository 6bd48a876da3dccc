"""Two schemes in one diagram, each with its robot, each logged to a file of its own.

AddTrackingControl(..., prefix="left/") puts "left/" before the name of every
system the scheme adds (left/plant, left/path_source, ...), so two schemes
share one DiagramBuilder; the default prefix "" keeps the names. Here the
PUMA-560 paints the paper's flower and the 4-joint arm its own, side by side
in one simulation; each scheme's log has the usual topics (its metadata
record ``scheme`` holds the prefix), so Foxglove and ``sm-drake figures``
read either.

    python examples/two_schemes.py logs/two_schemes
    sm-drake figures logs/two_schemes/right.mcap
"""

import sys
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.log.tracking_log import AddTrackingLog

out = Path(sys.argv[1] if len(sys.argv) > 1 else "logs/two_schemes")
duration = 2.0  # s
scenarios = {"left/": LoadScenario(), "right/": LoadScenario("arm4r_flower")}
builder = DiagramBuilder()
handles = {prefix: AddTrackingControl(builder, s, prefix=prefix) for prefix, s in scenarios.items()}
logs = {prefix: AddTrackingLog(builder, h) for prefix, h in handles.items()}  # left/mcap_log, ...
simulator = Simulator(builder.Build())
# One simulator runs both: their integration must agree (both scenarios: RK2 at 0.5 ms).
ApplySimulatorConfig(handles["left/"].simulator_config, simulator)
paths = {prefix: out / f"{prefix.strip('/')}.mcap" for prefix in scenarios}
with logs["left/"].Open(paths["left/"], overwrite=True), logs["right/"].Open(paths["right/"], overwrite=True):
    simulator.AdvanceTo(duration)  # (the first path source to reach its end would end the run of both)

for prefix, log in logs.items():
    t, rows = log.Recorded()
    controller = handles[prefix].kinematic_controller
    e_p = controller.signal_layout.unpack(rows["kinematic_controller"])["e_p"]  # (ticks, 3), m
    after = t > scenarios[prefix].simulation.transient
    worst = 1000 * np.linalg.norm(e_p[after], axis=1).max()
    name = scenarios[prefix].name
    print(f"{prefix} {name}: largest tracking error after 1 s {worst:.2f} mm; wrote {paths[prefix]}")
