"""Paths of every kind: the flower, waypoints, a raster, a Drake Trajectory, a path of one's own."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from conftest import cli
from pydrake.math import BsplineBasis
from pydrake.systems.framework import DiagramBuilder
from pydrake.trajectories import BsplineTrajectory, PiecewisePolynomial

from sm_drake.blocks.path_source import MakePath
from sm_drake.diagram import AddTrackingControl, ValidateScenario
from sm_drake.load import LoadScenario
from sm_drake.paths import (
    AsPath,
    CheckPath,
    FlowerPath,
    RasterTrajectory,
    TrajectoryPath,
    WaypointsTrajectory,
)
from sm_drake.run.simulate import simulate
from sm_drake.run.summary import summarize
from sm_drake.scenario import Raster, ScenarioError, ScenarioWarning, Waypoints

FLOWER = FlowerPath()


def _flower_samples(count: int):
    lams = np.linspace(0.0, 2 * math.pi, count)
    return lams, np.array([FLOWER.evaluate(lam)[0] for lam in lams])


def _jumps(pp: PiecewisePolynomial, order: int) -> float:
    """The largest jump of the order-th derivative across the breaks, from values just either side."""
    d = pp.MakeDerivative(order) if order else pp
    times = pp.get_segment_times()[1:-1]
    eps = 1e-9
    return max((np.linalg.norm(d.value(t + eps) - d.value(t - eps)) for t in times), default=0.0)


def test_waypoints_reproduce_the_flower_with_its_own_lambda():
    lams, points = _flower_samples(1001)
    path = TrajectoryPath(WaypointsTrajectory(points, lams))
    for lam in np.linspace(0.01, 2 * math.pi - 0.01, 97):
        for k, (ours, exact) in enumerate(zip(path.evaluate(lam), FLOWER.evaluate(lam), strict=True)):
            scale = (1e-8, 1e-5, 1e-2)[k]  # the spline's error grows with each derivative
            assert np.linalg.norm(ours - exact) < scale, (lam, k)


def test_waypoints_lambda_is_the_chord_length_by_default():
    _, points = _flower_samples(2001)
    path = TrajectoryPath(WaypointsTrajectory(points))
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert path.lambda_start == 0.0 and path.lambda_end == pytest.approx(chords)
    speeds = [np.linalg.norm(path.evaluate(lam)[1]) for lam in np.linspace(0.0, path.lambda_end, 301)]
    assert min(speeds) > 0.98 and max(speeds) < 1.02  # |v'| about 1: lambda_dot_d is a speed, m/s


def test_a_spline_is_c2_and_a_polyline_is_refused_with_the_remedy():
    _, points = _flower_samples(50)
    spline = WaypointsTrajectory(points)
    assert _jumps(spline, 2) < 1e-4
    TrajectoryPath(spline)  # accepted
    polyline = PiecewisePolynomial.FirstOrderHold(np.arange(len(points), dtype=float), points.T)
    with pytest.raises(ScenarioError, match=r"path: v' jumps at lambda = 1; expected a C2 curve .*Waypoints"):
        AsPath(polyline)
    hermite = PiecewisePolynomial.CubicShapePreserving(np.arange(len(points), dtype=float), points.T)
    with pytest.raises(ScenarioError, match=r"v'' jumps"):  # C1 only
        AsPath(hermite)


def test_b_splines_are_judged_by_order_and_knots():
    control = [np.array([[x], [0.1 * x * x], [0.5]]) for x in np.linspace(0.3, 0.6, 8)]
    cubic = BsplineTrajectory(BsplineBasis(4, len(control)), control)
    path = AsPath(cubic)
    assert path.lambda_start == cubic.start_time() and path.lambda_end == cubic.end_time()
    quadratic = BsplineTrajectory(BsplineBasis(3, len(control)), control)
    with pytest.raises(ScenarioError, match="B-spline of order 3 is not C2"):
        AsPath(quadratic)


def test_a_trajectory_must_be_a_3_vector_within_its_range():
    flat = PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.ones((2, 2)))
    with pytest.raises(ScenarioError, match="2 x 1 values; expected a 3-vector"):
        AsPath(flat)
    line = WaypointsTrajectory([[0.5, 0.0, 0.3], [0.5, 0.1, 0.3]])
    with pytest.raises(ScenarioError, match=r"expected a range inside the trajectory's \[0, 0.1\]"):
        TrajectoryPath(line, lambda_end=0.2)
    with pytest.raises(TypeError, match="not a path"):
        AsPath([0.5, 0.0, 0.3])


class _WrongDerivative:
    lambda_start, lambda_end = 0.0, 1.0

    def evaluate(self, lam):
        return np.array([lam, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]), np.zeros(3)  # v' should be [1, 0, 0]


class _NotFinite(_WrongDerivative):
    def evaluate(self, lam):
        return np.array([lam, math.nan, 0.0]), np.array([1.0, 0.0, 0.0]), np.zeros(3)


def test_a_path_of_ones_own_is_held_to_its_derivatives():
    with pytest.raises(ScenarioError, match="v' at lambda = 0 is not the derivative of v"):
        CheckPath(_WrongDerivative())
    with pytest.raises(ScenarioError, match="a non-finite value at lambda = 0"):
        CheckPath(_NotFinite())
    CheckPath(FLOWER)


def test_the_raster_is_c2_on_its_panel_with_a_length_like_lambda():
    corner, U = np.array([0.58, 0.15, 0.33]), np.array([0.0, -0.3, 0.0])
    V = 0.25 * np.array([math.sin(0.35), 0.0, math.cos(0.35)])
    raster = RasterTrajectory(corner, U, V, 0.05)
    strokes = 6  # 0.2500 m / 0.05 m + 1
    assert raster.get_number_of_segments() == 2 * strokes - 1
    assert raster.end_time() == pytest.approx(strokes * 0.3 + (strokes - 1) * 1.6 * 0.05)
    for order, tolerance in ((0, 1e-8), (1, 1e-6), (2, 1e-4)):  # v'' is up to about 40 1/m
        assert _jumps(raster, order) < tolerance
    path = TrajectoryPath(raster)
    lams = np.linspace(0.0, raster.end_time(), 2001)
    values = [path.evaluate(lam) for lam in lams]
    normal = np.cross(U, V) / np.linalg.norm(np.cross(U, V))
    assert max(abs(normal @ (v - corner)) for v, _, _ in values) < 1e-12  # in the panel's plane
    speeds = [np.linalg.norm(dv) for _, dv, _ in values]
    assert min(speeds) > 0.92 and max(speeds) < 1.18
    assert max((v - corner) @ U / 0.3 for v, _, _ in values) == pytest.approx(0.3 + 0.025, abs=1e-4)
    np.testing.assert_allclose(values[0][0], corner, atol=1e-15)
    np.testing.assert_allclose(values[-1][0], corner + V, atol=1e-12)  # the sixth stroke runs back
    with pytest.raises(ScenarioError, match="edge_v: expected it perpendicular to edge_u"):
        RasterTrajectory(corner, U, U + V, 0.05)
    with pytest.raises(ScenarioError, match=r"spacing = 0.5: expected a number in \(0, \|edge_v\|"):
        RasterTrajectory(corner, U, V, 0.5)


@pytest.mark.slow
def test_the_flower_given_as_waypoints_runs_as_the_flower(default_run):
    """Sampled finely, with the flower's own lambda: the same task time and error within 1 %."""
    lams, points = _flower_samples(1001)
    scenario = copy.deepcopy(default_run.scenario)
    scenario.path = Waypoints(points=points.tolist(), lambdas=lams.tolist())
    ours, flower = summarize(simulate(scenario)), summarize(default_run)
    assert ours.completed
    assert ours.task_time == pytest.approx(flower.task_time, rel=0.01)
    assert ours.error_max == pytest.approx(flower.error_max, rel=0.01)
    assert ours.error_rms == pytest.approx(flower.error_rms, rel=0.01)
    for a, b in zip(ours.constraints, flower.constraints, strict=True):
        assert a.largest_sigma == pytest.approx(b.largest_sigma, abs=1e-5)
        if a.block != "speed_auto_regulation":
            assert a.largest_sigma <= 1e-3  # the case study's tolerance (run's exit 6)


def test_a_waypoints_file_is_read_against_the_scenario_file(tmp_path):
    lams, points = _flower_samples(301)
    folder = tmp_path / "cell"
    folder.mkdir()
    rows = "\n".join(",".join(repr(float(x)) for x in (lam, *p)) for lam, p in zip(lams, points, strict=True))
    (folder / "flower.csv").write_text("lambda,x,y,z\n" + rows + "\n")
    (folder / "cell.yaml").write_text("name: cell\npath: !Waypoints {file: flower.csv}\n")
    scenario = LoadScenario(str(folder / "cell.yaml"))  # from anywhere: the file is beside the scenario
    assert scenario.path.file == "" and len(scenario.path.points) == 301
    assert scenario.path.lambdas[-1] == pytest.approx(2 * math.pi)
    path = MakePath(scenario.path)
    np.testing.assert_allclose(path.evaluate(1.0)[0], FLOWER.evaluate(1.0)[0], atol=1e-6)
    ValidateScenario(scenario)


def test_the_path_can_be_set_on_the_command_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "line.csv").write_text("x,y,z\n0.78,-0.05,0.03\n0.78,-0.10,0.05\n0.78,-0.20,0.02\n")
    scenario = LoadScenario(overrides=["path=!Waypoints {file: line.csv}"])
    assert isinstance(scenario.path, Waypoints) and len(scenario.path.points) == 3
    raster = LoadScenario(overrides=["path=!Raster {spacing: 0.1}"])
    assert isinstance(raster.path, Raster) and raster.path.spacing == 0.1


def test_a_python_trajectory_drives_the_scheme():
    """AddTrackingControl(path=): the path source follows the trajectory, lambda its time."""
    scenario = LoadScenario(overrides=["simulation.duration_max=0.1"])
    line = WaypointsTrajectory([[0.78, -0.05, 0.03], [0.78, -0.15, 0.03], [0.78, -0.25, 0.0]])
    builder = DiagramBuilder()
    handles = AddTrackingControl(builder, scenario, path=line)
    source = handles.path_source
    assert source.lambda_end == pytest.approx(line.end_time())
    context = builder.Build().CreateDefaultContext()
    p_ref = source.GetOutputPort("p_ref").Eval(source.GetMyContextFromRoot(context))
    np.testing.assert_allclose(p_ref, [0.78, -0.05, 0.03])


def test_a_start_out_of_reach_is_refused_and_a_later_point_warned_of():
    scenario = LoadScenario(overrides=["path.centre=[2.5, 0, 0.5]"])
    with pytest.raises(ScenarioError, match=r"from the robot's first joint .* expected the start within its"):
        AddTrackingControl(DiagramBuilder(), scenario)
    later = LoadScenario(overrides=["path.radius=1.2", "path_conditioning.constraints=[]"])
    with pytest.warns(
        ScenarioWarning,
        match=r"lambda = 1.1\d+ is 1.4\d+ m .* beyond its reach of 1.465 m \(by up to 95.3 mm\): the tcp",
    ):
        AddTrackingControl(DiagramBuilder(), later)


BAD_PATHS = [
    ("path=!Waypoint {points: [[0.7, 0, 0], [0.7, 0.1, 0]]}", "'Waypoint' did not match any of the allowed"),
    ("path=!Waypoints {points: [[0.7, 0, 0]]}", "path.points: 1 points; expected 2 to 10000 points"),
    ("path=!Waypoints {points: [[0.7, 0, 0], [0.7, 0, 0]]}", "path.points[1] repeats points[0]"),
    ("path=!Waypoints {points: [[0.7, 0, .nan], [0.7, 0.1, 0]]}", "path.points[0] = [0.7, 0.0, nan]"),
    ("path=!Waypoints {points: [[0.7, 0, 0], [0.7, 0.1, 0]], lambdas: [0, 0]}", "strictly increasing"),
    ("path=!Waypoints {}", "path.points = []: expected points or path.file"),
    ("path=!Waypoints {points: [[3, 0, 0], [3, 0.1, 0]]}", "expected the start within its reach of 1.465 m"),
    ("path=!Waypoints {file: /dev/zero}", "path.file = '/dev/zero': not a file; expected a CSV"),
    ("path=!Waypoints {file: none.csv}", "none.csv': no such file; expected a CSV of points"),
    ("path=!Raster {spacing: 0}", "path.spacing = 0.0: expected a finite number > 0 (m)"),
    ("path=!Raster {edge_u: [0, 0, 0]}", "path.edge_u: expected a non-zero edge"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("override", "message"), BAD_PATHS, ids=[m for _, m in BAD_PATHS])
def test_a_bad_path_is_one_line_and_exit_2_with_nothing_written(tmp_path, override, message):
    out = tmp_path / "run.mcap"
    result = cli("run", "--set", override, "--out", str(out), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_nan_in_the_waypoints_file_names_the_line(tmp_path):
    (tmp_path / "p.csv").write_text("x,y,z\n0.78,-0.05,0.03\n0.78,nan,0.05\n")
    (tmp_path / "s.yaml").write_text("name: s\npath: !Waypoints {file: p.csv}\n")
    result = cli("run", "--scenario", str(tmp_path / "s.yaml"), "--no-log")
    assert result.returncode == 2
    assert (
        "path.file = " in result.stderr
        and "line 3: ['0.78', 'nan', '0.05']; expected 3 finite" in result.stderr
    )
    assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_raster_scenario_runs_within_its_limits_and_draws_its_figures(tmp_path):
    """The packaged raster (the Panda painting a tilted panel): exit 0 is completed within every limit."""
    log = tmp_path / "raster.mcap"
    run = cli("run", "--scenario", "panda_panel_raster", "--out", str(log))
    assert run.returncode == 0, run.stderr
    assert "task completed" in run.stdout
    figures = cli("figures", str(log), "--out", str(tmp_path / "figures"))
    assert figures.returncode == 0, figures.stderr
    assert len(list((tmp_path / "figures").glob("fig*.png"))) == 8


def test_a_panel_bounds_its_rectangle_in_any_orientation():
    """!Panel: four planes square to a tilted rectangle; a raster over it reaches 0.5 spacing past the
    sides along edge_u (its turns) and stays on it along edge_v."""
    from sm_drake.constraints import WorkspacePlanes

    corner, U = np.array([0.58, 0.15, 0.33]), np.array([0.0, -0.3, 0.0])
    V = 0.25 * np.array([math.sin(0.35), 0.0, math.cos(0.35)])
    panel = WorkspacePlanes.Panel(corner, U, V, margin=0.0, K=0.03)
    assert panel.names == ("panel_u0", "panel_u1", "panel_v0", "panel_v1")
    raster = TrajectoryPath(RasterTrajectory(corner, U, V, 0.05))
    sigma = np.array(
        [panel.evaluate(raster.evaluate(lam)[0])[0] for lam in np.linspace(0, raster.lambda_end, 4001)]
    )
    np.testing.assert_allclose(sigma.max(axis=0), [0.025, 0.025, 0.0, 0.0], atol=1e-4)
    assert sigma[0] == pytest.approx([0.0, -0.3, 0.0, -0.25], abs=1e-12)  # the corner: on planes u0 and v0
    scenario = LoadScenario(
        "panda_panel_raster", overrides=["path_conditioning.constraints.0.edge_v=[0, 0.1, 0.2]"]
    )
    with pytest.raises(
        ScenarioError, match=r"constraints\[0\].edge_v = .*: expected perpendicular to edge_u"
    ):
        ValidateScenario(scenario)
