"""Near-singular configurations: damped least squares keeps the joint speeds bounded."""

from __future__ import annotations

import numpy as np
import pytest

from sm_drake.load import LoadScenario
from sm_drake.robot.null_space import (
    damped_pseudo_inverse_and_projector,
    null_space_projector,
    right_pseudo_inverse,
)
from sm_drake.run.simulate import simulate
from sm_drake.scenario import ScenarioWarning

# The 4-joint arm reaches 0.85 m from its shoulder; a flower in the plane x = 0.846 m brushes the
# edge of its workspace at every petal tip (1.9 mm past it, which the run warns of), where the arm is
# stretched straight: J loses rank.
NEAR_SINGULAR = [
    "path.centre=[0.846, 0.0, 0.30]",
    "path.radius=0.1",
    "simulation.duration_max=10.0",
    "path_conditioning.constraints.0.y_a=0.5",
    "path_conditioning.constraints.0.y_b=-0.5",
    "path_conditioning.constraints.0.z_c=0.8",
    "path_conditioning.constraints.0.z_d=-0.2",
]


def test_damping_only_below_the_threshold():
    rng = np.random.default_rng(4)
    for _ in range(20):
        J = rng.normal(size=(3, 5))
        J_pinv, N, sigma_min = damped_pseudo_inverse_and_projector(J, threshold=1e-3, max_damping=0.05)
        assert sigma_min > 1e-3
        np.testing.assert_allclose(J_pinv, right_pseudo_inverse(J), atol=1e-10)
        np.testing.assert_allclose(N, null_space_projector(J), atol=1e-10)


def test_at_a_singular_jacobian_the_inverse_stays_bounded():
    J = np.array([[1.0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0], [1.0, 1e-9, 0, 0, 0]])  # two rows nearly equal
    J_pinv, N, sigma_min = damped_pseudo_inverse_and_projector(J, threshold=0.02, max_damping=0.05)
    assert sigma_min < 1e-8
    assert np.isfinite(J_pinv).all()
    assert np.linalg.norm(J_pinv, 2) <= 1 / (2 * 0.05) + 1e-9  # max of s / (s^2 + l^2) is 1 / (2 l)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-8)


@pytest.mark.slow
def test_a_path_that_passes_near_a_singularity():
    with pytest.warns(ScenarioWarning, match=r"beyond its reach of 0.850 m \(by up to 1.9 mm\)"):
        damped = simulate(LoadScenario("arm4r_flower", overrides=NEAR_SINGULAR))
    rrs = damped.signals["redundancy_resolution"]
    after = damped.t > 1.0
    assert rrs["sigma_min"][after].min() < 0.02  # it did pass near the singularity, damped
    assert damped.completed
    assert np.isfinite(rrs["qdot_d"]).all()
    assert np.abs(rrs["qdot_d"][after]).max() < 3.0
    assert np.linalg.norm(damped.signals["kinematic_controller"]["e_p"][after], axis=1).max() < 0.01
    # The same path with the exact pseudo-inverse: joint speeds explode and the task fails (lambda
    # stands still; trap detection off so that the run goes on to duration_max).
    exact_overrides = [*NEAR_SINGULAR, "redundancy_resolution.singular_threshold=0", "simulation.trap_time=0"]
    with pytest.warns(ScenarioWarning, match="beyond its reach"):
        exact = simulate(LoadScenario("arm4r_flower", overrides=exact_overrides))
    assert np.abs(exact.signals["redundancy_resolution"]["qdot_d"][exact.t > 1.0]).max() > 50.0
    assert not exact.completed


@pytest.mark.parametrize(
    "override", ["redundancy_resolution.max_damping=0", "redundancy_resolution.singular_threshold=-1"]
)
def test_bad_damping_values_are_refused(override):
    from sm_drake.diagram import ValidateScenario
    from sm_drake.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="redundancy_resolution"):
        ValidateScenario(LoadScenario(overrides=[override]))
