"""Property tests: random and hostile values give a clear error or a correct result, never a crash."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import cli
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from sm_drake.constraints import (
    JointLimits,
    JointSpeed,
    PointPlanes,
    ToolCone,
    WorkspacePlanes,
    WorkspaceSpeed,
)
from sm_drake.diagram import ValidateScenario
from sm_drake.load import LoadScenario
from sm_drake.robot.kinematics import RobotKinematics
from sm_drake.scenario import ScenarioError

HOSTILE_SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-320, "", "abc", "[]", "{}", "null", "[1, 2]", "true"]),
    st.integers(min_value=-(10**30), max_value=10**30),
)
SCALAR_FIELDS = [
    "simulation.algorithm_period",
    "simulation.duration_max",
    "simulation.integrator_accuracy",
    "simulation.trap_time",
    "joint_controller.period",
    "joint_controller.K_dj",
    "kinematic_controller.K_p",
    "speed_auto_regulation.alpha",
    "speed_auto_regulation.lambda_dot_d",
    "limits.p_dot_max",
    "speed_auto_regulation.f_initial",
    "path.radius",
    "path.lambda_end",
    "path_conditioning.amplitude",
    "path_conditioning.constraints.0.y_a",
    "path_conditioning.constraints.0.K",
    "redundancy_resolution.amplitude",
    "redundancy_resolution.max_damping",
    "redundancy_resolution.constraints.0.y_f",
    "redundancy_resolution.constraints.2.beta_max",
    "spray_gun.error_threshold",
]
VECTOR_FIELDS = ["path.centre", "robot.q0", "robot.tool_axis", "limits.qdot_max"]


def _yaml(value) -> str:
    if isinstance(value, float):
        return (
            ".nan"
            if math.isnan(value)
            else (".inf" if value == math.inf else ("-.inf" if value == -math.inf else repr(value)))
        )
    return str(value)


# Validation is a dry build: it warns as a run would (a path beyond reach); the errors are the point here.
NO_WARNINGS = pytest.mark.filterwarnings("ignore::sm_drake.scenario.config.ScenarioWarning")


@pytest.mark.slow
@NO_WARNINGS
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(SCALAR_FIELDS), value=HOSTILE_SCALARS)
def test_loader_and_validation_on_hostile_scalars(field, value):
    try:
        scenario = LoadScenario(overrides=[f"{field}={_yaml(value)}"])
        ValidateScenario(scenario)
    except ScenarioError as error:
        text = str(error)
        assert "\n" not in text and text  # one clear line
        assert field.split(".")[-1] in text or "override" in text


@pytest.mark.slow
@NO_WARNINGS
@settings(max_examples=200, deadline=None)
@given(
    field=st.sampled_from(VECTOR_FIELDS),
    values=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
)
# A subnormal axis: its norm underflows.
@example(field="robot.tool_axis", values=[0.0, 0.0, 4.69545380131383e-309])
def test_loader_and_validation_on_hostile_vectors(field, values):
    text = "[" + ", ".join(_yaml(v) for v in values) + "]"
    try:
        ValidateScenario(LoadScenario(overrides=[f"{field}={text}"]))
    except ScenarioError as error:
        assert "\n" not in str(error)


FINITE = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
# Numbers of every kind, and the wrong types a YAML file or a caller may hand over.
ANY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["abc", "", None, [], {}, [1.0, 2.0], "1.0"]),
)


@settings(max_examples=300, deadline=None)
@given(
    normal=st.lists(ANY, min_size=0, max_size=4),
    offset=ANY,
    K=ANY,
    p=st.lists(FINITE, min_size=3, max_size=3),
)
def test_workspace_planes_refuse_or_compute(normal, offset, K, p):
    try:
        planes = WorkspacePlanes(["x"], [normal], [offset], K)
    except ValueError as error:
        assert str(error).startswith("WorkspacePlanes:")
        return
    sigma, gradient, _hessian = planes.evaluate(np.array(p))
    assert np.isfinite(sigma).all() and np.isfinite(gradient).all()
    np.testing.assert_allclose(np.linalg.norm(gradient, axis=1), 1.0)  # normalised: sigma is a distance


@settings(max_examples=200, deadline=None)
@given(y_e=ANY, y_f=ANY, K=ANY, points=st.lists(st.integers(-3, 8), max_size=8))
def test_walls_refuse_or_compute(y_e, y_f, K, points):
    try:
        walls = PointPlanes.Walls(y_e, y_f, points, K)
    except ValueError as error:
        assert str(error)
        return
    kinematics = _kinematics()
    if max(points) >= kinematics.k:
        return  # an index past the robot's points is the scenario validation's job (tested there)
    sigma, gradient, _curvature = walls.evaluate(kinematics)
    assert sigma.shape == (2 * len(points),) and np.isfinite(gradient).all()


@settings(max_examples=200, deadline=None)
@given(q_mid=st.lists(ANY, min_size=0, max_size=6), dq=st.lists(ANY, min_size=0, max_size=6), K=ANY)
def test_joint_limits_refuse_or_compute(q_mid, dq, K):
    try:
        limits = JointLimits(q_mid, dq, K)
    except ValueError as error:
        assert str(error).startswith("JointLimits:")
        return
    if len(q_mid) != 5:
        return
    sigma, gradient, _ = limits.evaluate(_kinematics())
    assert np.isfinite(sigma).all() and np.isfinite(gradient).all()


@settings(max_examples=200, deadline=None)
@given(beta_max=ANY, K=ANY, p_max=ANY, qdot_max=st.lists(ANY, max_size=7))
def test_cone_and_speed_limits_refuse_or_compute(beta_max, K, p_max, qdot_max):
    for make in (
        lambda: ToolCone(beta_max, K),
        lambda: WorkspaceSpeed(p_max),
        lambda: JointSpeed(qdot_max),
    ):
        try:
            constraint = make()
        except ValueError as error:
            assert str(error)
            continue
        if isinstance(constraint, ToolCone):
            sigma, _gradient, _curvature = constraint.evaluate(_kinematics())
            assert np.isfinite(sigma).all()
        else:
            sigma = constraint.sigma(np.ones(3), np.ones(len(getattr(constraint, "qdot_max", [0]))))
            assert np.isfinite(sigma).all()


_KINEMATICS = []


def _kinematics() -> RobotKinematics:
    if not _KINEMATICS:
        kinematics = RobotKinematics.Puma560()
        kinematics.set_positions(np.array([-0.316, 1.368, -3.821, -0.401, 0.923, 0.0]))
        _KINEMATICS.append(kinematics)
    return _KINEMATICS[0]


def _synthetic_plan(folder):
    """A small valid plan (made from arrays, not a run: the loaders are what is tested)."""
    from sm_drake.plan.plan import Plan
    from sm_drake.run.checks import PlanCheck

    t = np.arange(5) * 0.005
    q = np.linspace(0.0, 0.1, 30).reshape(5, 6)
    plan = Plan(
        scenario=LoadScenario(),
        t=t,
        lam=t * 0.5,
        q=q,
        qdot_d=np.ones((5, 6)),
        p=np.zeros((5, 3)),
        period=0.005,
        joints=tuple(f"joint{i + 1}" for i in range(6)),
        task_time=None,
        checks=[PlanCheck("task completed", 1.0, 0.0, "flag")],
    )
    return plan


def _synthetic_plan_csv(folder):
    from sm_drake.plan.file import WritePlanCsv

    path = folder / "plan.csv"
    WritePlanCsv(_synthetic_plan(folder), path)
    return path


def _synthetic_plan_mcap(folder):
    import foxglove

    from sm_drake.log.mcap_log import OpenMcapLog, WriteRunMetadata
    from sm_drake.plan.file import WritePlanChannel
    from sm_drake.scenario import DumpScenario

    plan, path, context = _synthetic_plan(folder), folder / "plan.mcap", foxglove.Context()
    writer = OpenMcapLog(path, context, overwrite=True)  # hypothesis reuses the folder
    WriteRunMetadata(writer, {}, DumpScenario(plan.scenario))
    WritePlanChannel(plan, context, writer, role="plan")
    writer.close()
    return path


@pytest.mark.slow
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=100_000), flip=st.one_of(st.none(), st.integers(0, 100_000)))
def test_a_torn_or_corrupted_plan_mcap_is_refused_in_one_line(tmp_path, cut, flip):
    from sm_drake.plan.file import LoadPlan
    from sm_drake.plan.plan import PlanError

    path = _synthetic_plan_mcap(tmp_path)
    data = bytearray(path.read_bytes())
    whole = len(data)
    if flip is not None:
        data[flip % whole] ^= 0xFF
    path.write_bytes(bytes(data[: cut % (whole + 1)]))
    try:
        plan = LoadPlan(path)
    except PlanError as error:
        assert "\n" not in str(error)
    else:  # only an intact file loads (or a flip the CRCs do not cover, in padding)
        assert plan.q.shape == (5, 6)


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    line=st.integers(min_value=0, max_value=200),
    replacement=st.one_of(
        st.text(max_size=60),
        st.sampled_from(["# format: 1", "# joints: null", "t,lambda", "nan,nan", '# checks: "[]"', ""]),
    ),
    cut=st.one_of(st.none(), st.integers(min_value=0, max_value=20000)),
)
def test_a_damaged_plan_csv_loads_or_is_refused_in_one_line(tmp_path, line, replacement, cut):
    from sm_drake.plan.file import LoadPlan
    from sm_drake.plan.plan import PlanError

    path = _synthetic_plan_csv(tmp_path)
    lines = path.read_text().splitlines(keepends=True)
    lines[line % len(lines)] = replacement + "\n"
    text = "".join(lines)
    path.write_text(text if cut is None else text[:cut])
    try:
        plan = LoadPlan(path)
    except PlanError as error:
        assert "\n" not in str(error)
    else:  # what loads is a whole plan
        assert plan.q.shape == plan.qdot_d.shape == (len(plan.t), len(plan.joints))
        assert np.isfinite(plan.q).all()


@pytest.mark.slow
def test_aliases_of_aliases_are_looked_at_once(tmp_path):
    """A 477-byte "billion laughs" (nine levels of nine aliases: 4e8 nodes expanded) is refused at once
    for its unknown fields; walked as a tree, the duplicate-key check took hours (ninefold per level)."""
    lines = ["name: laughs", "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    scenario = tmp_path / "laughs.yaml"
    scenario.write_text("\n".join(lines) + "\n")
    done = cli("run", "--scenario", str(scenario), "--no-log", timeout=120)
    assert done.returncode == 2
    assert "were unknown to the schema" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_an_override_is_one_line_and_a_scenario_is_read_to_its_bound(tmp_path):
    with pytest.raises(
        ScenarioError, match=r"override 'path\.radius': a value of several lines; expected one"
    ):
        LoadScenario(overrides=["path.radius=0.2\nname: other"])  # would set a second field
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(50_000_000)  # sparse: 50 MB that take no disk
    with pytest.raises(ScenarioError, match="over 1000000 bytes; a scenario has at most 1000000"):
        LoadScenario(str(big))
