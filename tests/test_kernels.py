"""The compiled kernels held against their references: each block's numpy tick, Drake's kinematics.

Every block is built twice from one scenario, once on the compiled kernels and
once on the numpy reference (``SM_DRAKE_KERNELS=numpy``), and both compute the
same ticks from the same inputs and state: at t = 1.5 s of the paper's run
(constraints acting) and at random inputs and states that switch constraints
on and off. The compiled kinematics is held to Drake's on the three robots the
project runs, at random configurations and joint speeds.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from sm_drake import kernels
from sm_drake.blocks.speed_auto_regulation import SaaKernelParams
from sm_drake.load import LoadScenario
from sm_drake.robot.plant import MakeKinematics, MakeRobotModel
from sm_drake.run.simulate import MakeTrackingDiagram, RunToLambdaEnd
from sm_drake.scenario import BasePose
from sm_drake.studies.timing import StandaloneContext

BLOCKS = ("speed_auto_regulation", "path_conditioning", "redundancy_resolution")
ROBOTS = ("puma560_spray_painting", "arm4r_flower", "panda_wall_painting")
QUANTITIES = (
    "tcp_position",
    "tcp_jacobian",
    "tcp_velocity",
    "point_positions",
    "point_jacobians",
    "point_bias_accelerations",
    "tool_axis",
    "beta",
    "beta_gradient",
    "beta_curvature",
)


def test_the_compiled_kernels_are_built_and_chosen_by_default(monkeypatch):
    monkeypatch.delenv(kernels.ENVIRONMENT, raising=False)
    assert kernels.Selected() == "compiled", "the extension is not built: pip install -e . (or make)"
    monkeypatch.setenv(kernels.ENVIRONMENT, "numpy")
    assert kernels.Compiled() is None
    monkeypatch.setenv(kernels.ENVIRONMENT, "fortran")
    with pytest.raises(ValueError, match="SM_DRAKE_KERNELS must be compiled or numpy"):
        kernels.Selected()


def _made(monkeypatch, choice, build):
    monkeypatch.setenv(kernels.ENVIRONMENT, choice)
    try:
        return build()
    finally:
        monkeypatch.delenv(kernels.ENVIRONMENT)


@pytest.mark.parametrize("name", [*ROBOTS, "moved"])
def test_the_compiled_kinematics_is_drake_s(monkeypatch, name):
    if name == "moved":  # the PUMA-560 standing elsewhere: its base welded at a turned pose
        robot = LoadScenario().robot
        robot.base_pose = BasePose(translation=[0.3, -0.2, 0.5], rpy=[0.4, -0.7, 2.0])
    else:
        robot = LoadScenario(name).robot
    plant, instance = MakeRobotModel(robot)
    compiled = _made(monkeypatch, "compiled", lambda: MakeKinematics(robot, plant, instance))
    drake = _made(monkeypatch, "numpy", lambda: MakeKinematics(robot, plant, instance))
    assert compiled._kernel is not None and drake._kernel is None
    rng = np.random.default_rng(25)
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    low, high = np.maximum(low, -np.pi), np.minimum(high, np.pi)
    for _ in range(40):
        q = rng.uniform(low, high)
        v = rng.uniform(-2.0, 2.0, plant.num_velocities(instance))
        for kinematics in (compiled, drake):
            kinematics.set_state(q, v)
        for quantity in QUANTITIES:
            ours, theirs = getattr(compiled, quantity)(), getattr(drake, quantity)()
            np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12, err_msg=f"{name}: {quantity}")


@pytest.fixture(scope="module")
def pairs():
    """(compiled block, numpy block, the standalone contexts of each at t = 1.5 s) per block name."""
    scenario = LoadScenario()
    short = copy.deepcopy(scenario)
    short.simulation.duration_max = 1.5
    built = {}
    mp = pytest.MonkeyPatch()
    for choice in kernels.CHOICES:
        mp.setenv(kernels.ENVIRONMENT, choice)
        diagram, handles, _ = MakeTrackingDiagram(scenario)
        mp.delenv(kernels.ENVIRONMENT)
        context, _ = RunToLambdaEnd(diagram, handles, short)
        built[choice] = (diagram, handles, context)
    out = {}
    for name in BLOCKS:
        blocks = [built[choice][1].blocks()[name] for choice in kernels.CHOICES]
        assert blocks[0]._kernel is not None and blocks[1]._kernel is None
        runs = [built[choice][2] for choice in kernels.CHOICES]
        contexts = [StandaloneContext(block, run) for block, run in zip(blocks, runs, strict=True)]
        out[name] = (blocks, contexts)
    return out


def _ticks(blocks, contexts):
    out = []
    for block, context in zip(blocks, contexts, strict=True):
        s = np.full(block.signal_layout.size, np.nan)
        block._CalcSignals(context, s)
        out.append(s)
    return out


def _same(compiled, reference, what):
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=1e-14, err_msg=what)
    assert np.array_equal(np.isinf(compiled), np.isinf(reference)), what


@pytest.mark.parametrize("name", BLOCKS)
def test_each_block_s_compiled_tick_is_its_numpy_tick_in_the_paper_s_run(pairs, name):
    blocks, contexts = pairs[name]
    if name == "redundancy_resolution":  # each recomputes its sample from the inputs
        blocks[0]._kinematics.forget()
        blocks[1]._kinematics.forget()
    compiled, reference = _ticks(blocks, contexts)
    _same(compiled, reference, name)


def _randomize(rng, blocks, contexts, scale):
    """The same random inputs and state in both contexts."""
    block = blocks[0]
    state = contexts[0].get_discrete_state().get_vector().CopyToVector()
    state = state + scale * rng.normal(size=state.shape)
    inputs = []
    for i in range(block.num_input_ports()):
        port = block.get_input_port(i)
        value = port.Eval(contexts[0])
        inputs.append(value + scale * rng.normal(size=value.shape))
    for b, c in zip(blocks, contexts, strict=True):
        c.SetDiscreteState(state)
        for i, value in enumerate(inputs):
            b.get_input_port(i).FixValue(c, value)


@pytest.mark.parametrize("name", BLOCKS)
def test_each_block_s_compiled_tick_is_its_numpy_tick_at_random_inputs(pairs, name):
    blocks, base = pairs[name]
    rng = np.random.default_rng(2013)
    active = set()
    for trial in range(200):
        contexts = [c.Clone() for c in base]
        _randomize(rng, blocks, contexts, scale=(0.002, 0.02, 0.2)[trial % 3])
        compiled, reference = _ticks(blocks, contexts)
        _same(compiled, reference, f"{name}, trial {trial}")
        if "active" in blocks[0].signal_layout:
            active.add(int(compiled[blocks[0].signal_layout.slices["active"]].sum()))
    if "active" in blocks[0].signal_layout:
        assert len(active) >= 3, f"the trials switched too few constraint sets: {sorted(active)}"


@pytest.mark.parametrize("factor", [2.0])
def test_the_amplitude_following_its_bound_compiles_too(monkeypatch, factor):
    scenario = LoadScenario(
        overrides=[
            f"path_conditioning.amplitude_bound_factor={factor}",
            f"redundancy_resolution.amplitude_bound_factor={factor}",
            "redundancy_resolution.phi_velocity=measured",
        ]
    )
    short = copy.deepcopy(scenario)
    short.simulation.duration_max = 1.5
    runs = {}
    for choice in kernels.CHOICES:
        diagram, handles, _ = _made(monkeypatch, choice, lambda: MakeTrackingDiagram(scenario))
        context, _ = RunToLambdaEnd(diagram, handles, short)
        runs[choice] = (handles, context)
    for name in ("path_conditioning", "redundancy_resolution"):
        blocks = [runs[choice][0].blocks()[name] for choice in kernels.CHOICES]
        contexts = [StandaloneContext(b, runs[c][1]) for b, c in zip(blocks, kernels.CHOICES, strict=True)]
        _randomize(np.random.default_rng(7), blocks, contexts, scale=0.0)
        compiled, reference = _ticks(blocks, contexts)
        _same(compiled, reference, name)


def test_a_kernel_refuses_wrong_buffers():
    module = kernels._kernels
    params = SaaKernelParams([], a=0.5, lambda_dot_d=1.0, num_velocities=0)
    with pytest.raises(ValueError, match="need float64"):
        module.saa(params, np.zeros(3, dtype=np.float32), np.zeros(0), np.zeros(0), np.zeros(1))
    with pytest.raises(ValueError, match="signals: need 1 values, got 0"):
        module.saa(params, np.zeros(3), np.zeros(0), np.zeros(0), np.zeros(0))
    with pytest.raises(TypeError):
        module.saa(params, np.zeros(3))


def test_more_active_constraints_than_the_rrs_kernel_takes_fall_back_to_numpy(monkeypatch):
    from sm_drake.blocks.redundancy_resolution import RedundancyResolution
    from sm_drake.constraints import PointPlanes
    from sm_drake.robot.kinematics import RobotKinematics

    rng = np.random.default_rng(3)
    normals = rng.normal(size=(50, 3))
    q = np.array(LoadScenario().robot.q0)

    def build():
        kinematics = RobotKinematics.Puma560()
        kinematics.set_positions(q)
        P = kinematics.point_positions()
        # 50 planes x 6 points = 300 constraints, about half of them violated (active).
        offsets = np.median(normals @ P.T, axis=1)
        block = RedundancyResolution(
            kinematics, [PointPlanes([f"w{i}" for i in range(50)], normals, offsets, range(6), 0.1)]
        )
        context = block.CreateDefaultContext()
        for port, value in (("p_dot_d", [0.1, -0.2, 0.05]), ("q", q), ("qdot", np.full(6, 0.2))):
            block.GetInputPort(port).FixValue(context, value)
        return block, context

    blocks, contexts = zip(*(_made(monkeypatch, choice, build) for choice in kernels.CHOICES), strict=True)
    assert blocks[0]._kernel is not None
    compiled, reference = _ticks(blocks, contexts)
    assert compiled[blocks[0].signal_layout.slices["active"]].sum() > 128
    _same(compiled, reference, "300 plane constraints")
    # The next sample, q moved a little (the same planes active, their gradients a little different):
    # what the numpy fallback derived from the first sample must not carry over to it.
    active = compiled[blocks[0].signal_layout.slices["active"]]
    for block, context in zip(blocks, contexts, strict=True):
        block.GetInputPort("q").FixValue(context, q + 1e-4)
    compiled, reference = _ticks(blocks, contexts)
    assert np.array_equal(compiled[blocks[0].signal_layout.slices["active"]], active)
    assert compiled[blocks[0].signal_layout.slices["active"]].sum() > 128
    _same(compiled, reference, "300 plane constraints, the next sample")
