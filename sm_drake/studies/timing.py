"""What the benchmarks share: a block's context alone, and one control tick as calls to time.

:func:`StandaloneContext` gives a block its own context with the state and
inputs it had in a run; :func:`TickCalls` makes one 0.5 ms tick of a
controller in its loop into calls (``sm-drake bench``'s control tick and the
peers' rounds time them).
"""

from __future__ import annotations


def StandaloneContext(block, run_context):
    """A context of ``block`` alone, with the state and input values it had in the run."""
    block_context = block.GetMyContextFromRoot(run_context)
    context = block.CreateDefaultContext()
    context.SetDiscreteState(block_context.get_discrete_state().Clone())
    for i in range(block.num_input_ports()):
        port = block.get_input_port(i)
        port.FixValue(context, port.Eval(block_context))
    return context


def TickCalls(context, tick_blocks, slow_blocks, output_port, forgets=()) -> dict:
    """One 0.5 ms tick of a controller in its loop, as calls: ``tick`` (the output evaluated, every
    block of ``tick_blocks`` updated), ``setup`` (the diagram's discrete state reset to the same values,
    so that every block recomputes), ``new`` (the same, every kinematics memo dropped by ``forgets``:
    a tick at a new sample) and ``slow`` (each 5 ms block's update)."""
    state = context.get_discrete_state().Clone()
    subcontexts = [(b, b.GetMyContextFromRoot(context)) for b in tick_blocks]
    output_context = output_port.get_system().GetMyContextFromRoot(context)

    def tick():
        output_port.Eval(output_context)
        for block, block_context in subcontexts:
            block.EvalUniquePeriodicDiscreteUpdate(block_context)

    def setup():
        context.SetDiscreteState(state)

    def new():
        context.SetDiscreteState(state)
        for forget in forgets:
            forget()

    slow = [
        (lambda b=b, c=c: b.EvalUniquePeriodicDiscreteUpdate(c))
        for b, c in ((b, b.GetMyContextFromRoot(context)) for b in slow_blocks)
    ]
    return {"tick": tick, "setup": setup, "new": new, "slow": slow}


def CompiledTickCalls(scenario, at: float) -> dict:
    """One tick of the scheme in the compiled Main Loop (``sm_drake.run.main_loop``: every block's kernel
    in one call, Section 6's integrator robot) at t = ``at`` s of its offline run, as :func:`TickCalls`'
    calls (no 5 ms blocks: the integrator's sample is part of the tick)."""
    import copy

    import numpy as np
    from pydrake.systems.framework import DiagramBuilder

    from sm_drake.diagram import AddTrackingControl
    from sm_drake.run.main_loop import CompiledMainLoop, MainLoop
    from sm_drake.run.result import Watch

    short = copy.deepcopy(scenario)
    short.simulation.duration_max = at
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, short, offline=True)
    loop = MainLoop(short, builder.Build(), handles, Watch(handles))
    loop.Run()
    short.simulation.duration_max = scenario.simulation.duration_max  # the ticks after ``at`` are in the run
    ticks = CompiledMainLoop(handles, loop.x)
    if ticks is None:
        raise ValueError("the compiled Main Loop needs every block's kernel (SM_DRAKE_KERNELS=compiled)")
    k = len(loop.Rows()[0])  # the next tick
    saved = {name: x.copy() for name, x in loop.x.items()}
    rows = {name: np.empty((1, size)) for name, size in loop.sizes.items()}
    out = ticks.Rows(np.empty(1), rows, 0)

    def tick():
        ticks(k, out, 1)

    if ticks(k, out, 1) != (1, 0):
        raise RuntimeError(f"the compiled Main Loop did not take tick {k}")

    def setup():
        for name, x in loop.x.items():
            x[:] = saved[name]

    def new():
        setup()
        ticks.Forget()

    return {"tick": tick, "setup": setup, "new": new, "slow": []}
