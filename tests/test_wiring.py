"""The diagram drawn with its signals: the demultiplexers' outputs carry the names of the signals."""

from __future__ import annotations

import re

from pydrake.systems.framework import DiagramBuilder

from sm_drake.diagram import AddTrackingControl
from sm_drake.load import LoadScenario
from sm_drake.wiring import DemultiplexedSignals, Graphviz


def test_the_graphviz_names_each_demultiplexed_signal_and_changes_nothing_else():
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, LoadScenario(), prefix="left/")
    diagram = builder.Build()
    drake, ours = diagram.GetGraphvizString(max_depth=1), Graphviz(diagram)
    redundancy = DemultiplexedSignals(handles.redundancy_resolution)
    assert len(redundancy) == 11 and redundancy[10] == "qdot_d_sat"  # y10, beside y1
    labels = re.findall(r'<TD PORT="(y\d+)" BORDER="1" >(\w+)</TD>', ours)
    for block in ("path_source", "path_conditioning", "kinematic_controller", "redundancy_resolution"):
        node = ours[ours.index(f"name=left/{block}_signals\n") :]
        node = node[: node.index("</TABLE>")]
        signals = DemultiplexedSignals(getattr(handles, block))
        shown = re.findall(r'<TD PORT="y(\d+)" BORDER="1" >(\w+)</TD>', node)
        assert [(int(i), s) for i, s in shown] == list(enumerate(signals))
    assert ("y10", "qdot_d_sat") in labels and not any(label == port for port, label in labels)
    undone = re.sub(r'(<TD PORT="(y\d+)" BORDER="1" >)\w+(</TD>)', r"\g<1>\g<2>\g<3>", ours)
    assert undone == re.sub(r'(<TD PORT="(y\d+)" BORDER="1" >)\w+(</TD>)', r"\g<1>\g<2>\g<3>", drake)
    assert ours.count("->") == drake.count("->")  # the same edges
